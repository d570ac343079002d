"""The Snakemake workflow itself: dry run and lint on the default config, and a tiny real run."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest
import yaml
from workflow_copy import copy_workflow

SNAKEMAKE = str(Path(sys.executable).with_name("snakemake"))

#: Study sections that keep a test study to the data stages.
DATA_ONLY = {"surrogates": {"enabled": False}, "uq": {"enabled": False}}

#: A tiny study through every stage: three entries, every metamodel method, fast settings.
TINY_FULL = {
    "seed": 5,
    "models": {
        "perfusion": {"base_samples": 16, "second_order": False},
        "pah": {"base_samples": 8, "second_order": False, "methods": ["nn", "pce", "gp"]},
        "pah_pre": {"model": "pah", "variant": "pre", "base_samples": 8,
                    "second_order": False, "methods": ["nn", "nn_ensemble"]},
    },
    "simulation": {"shards": 2, "batch_size": 64},
    "split": {"training_sizes": [30]},
    "surrogates": {
        "methods": ["nn", "nn_paper", "pce", "gp", "lstm", "nn_signal"],
        "settings": {
            "nn": {"epochs": 20, "max_steps": 100},
            "nn_paper": {"epochs": 20, "max_steps": 100},
            "nn_signal": {"epochs": 20, "max_steps": 100},
            "lstm": {"epochs": 10, "max_steps": 40, "steps": 10},
            "pce": {"max_degree": 2},
            "gp": {"max_train": 30},
            "nn_ensemble": {"members": 2, "epochs": 20, "max_steps": 100},
        },
    },
    "sensitivity": {"nn_base_samples": 128, "bootstrap_resamples": 20},
    "inverse": {"test_cases": 5, "iterations": 100, "starts": 2},
    "uq": {"samples": 32, "reference_problems": 2},
    "posterior": {"steps": 300, "burn_in": 100, "walkers": 16, "predictive_draws": 8},
    "history_matching": {"initial_runs": 40, "runs_per_wave": 30, "max_waves": 3,
                         "candidates": 64, "pool_size": 1024, "fit_points": 40,
                         "posterior": {"walkers": 16, "steps": 400, "burn_in": 100, "thin": 2,
                                       "predictive_draws": 8}},
    "identifiability": {"profile_cases": 1, "profile_points": 3, "profile_iterations": 20,
                        "clinical": {"profile_cases_per_band": 1}},
    "morris": {"enabled": False},
}


_copy_workflow = copy_workflow


def _run(args: list[str], cwd: Path) -> subprocess.CompletedProcess:
    result = subprocess.run(
        [SNAKEMAKE, *args], cwd=cwd, capture_output=True, text=True, timeout=1800
    )
    assert result.returncode == 0, result.stdout[-4000:] + result.stderr[-4000:]
    return result


# The default study is planned and linted in a copy of the workflow: what a `make run` of
# this checkout left (results/, logs/, .snakemake/, a lock of a run still going) and what
# a test would leave there stay out of each other's way.


def test_dry_run_of_the_default_study_is_clean(repo, tmp_path):
    workdir = _copy_workflow(repo, tmp_path)
    result = _run(["-n", "--quiet", "rules"], workdir)
    assert "simulate_shard" in result.stdout + result.stderr


def test_lint_is_clean(repo, tmp_path):
    workdir = _copy_workflow(repo, tmp_path)
    result = subprocess.run(
        [SNAKEMAKE, "--lint"], cwd=workdir, capture_output=True, text=True, timeout=300
    )
    assert result.returncode == 0, result.stdout + result.stderr
    assert "Congratulations" in result.stdout + result.stderr


def test_bad_config_fails_before_any_job(repo, tmp_path):
    workdir = _copy_workflow(repo, tmp_path)
    (workdir / "config" / "config.yaml").write_text("models: {perfusion: {base_samples: 100}}\n")
    result = subprocess.run(
        [SNAKEMAKE, "-n"], cwd=workdir, capture_output=True, text=True, timeout=300
    )
    assert result.returncode != 0
    assert "base_samples" in result.stdout + result.stderr
    assert not (workdir / "results").exists()


def test_every_config_error_is_shown_naming_its_field(repo, tmp_path):
    workdir = _copy_workflow(repo, tmp_path)
    (workdir / "config" / "config.yaml").write_text(
        "seed: -1\nmodels: {perfusion: {base_sample: 16}}\nsplit: {test_fraction: 2}\n"
    )
    result = subprocess.run(
        [SNAKEMAKE, "-n"], cwd=workdir, capture_output=True, text=True, timeout=300
    )
    output = result.stdout + result.stderr
    assert result.returncode != 0
    for field in ("config field seed:", "config field models.perfusion:",
                  "config field split.test_fraction:"):
        assert field in output, output[-3000:]
    assert "base_sample" in output


@pytest.mark.slow
def test_tiny_study_runs_end_to_end_and_shards_or_threads_do_not_change_the_data(repo, tmp_path):
    tiny = {
        "seed": 3,
        "models": {
            "perfusion": {"base_samples": 16, "second_order": False},
            "liver": {"base_samples": 4, "second_order": False},
        },
        "simulation": {"shards": 2, "batch_size": 50},
        "split": {"training_sizes": [20, 50]},
        "morris": {"enabled": False},
        **DATA_ONLY,
    }
    runs = (
        ("two_shards", [], 1),
        ("three_shards_two_threads", ["--set-scatter", "simulate=3"], 2),
    )
    datasets = []
    for name, extra, threads in runs:
        workdir = _copy_workflow(repo, tmp_path / name)
        study = {**tiny, "simulation": {**tiny["simulation"], "threads": threads}}
        (workdir / "config" / "config.yaml").write_text(yaml.safe_dump(study))
        _run(["--cores", "2", *extra], workdir)
        for model in ("perfusion", "liver"):
            results = workdir / "results" / model
            for path in (
                "design.json", "simulations.parquet", "filter/removed.csv",
                "filter/removed.png", "split/split.parquet", "split/train.parquet",
                "split/test.parquet", "split/training_sizes.json",
            ):  # fmt: skip
                assert (results / path).stat().st_size > 0, path
            datasets.append((results / "dataset.parquet").read_bytes())
            assert (workdir / "logs" / "simulate_shard" / model).is_dir()
            assert (workdir / "benchmarks" / "rules" / "simulate_shard" / model).is_dir()
    shard_dir = tmp_path / "three_shards_two_threads/results/perfusion/shards"
    shards = sorted(p.name for p in shard_dir.glob("*-of-*.parquet") if ".design" not in p.name)
    assert shards == ["1-of-3.parquet", "2-of-3.parquet", "3-of-3.parquet"]
    assert datasets[0] == datasets[2]  # perfusion
    assert datasets[1] == datasets[3]  # liver


@pytest.mark.slow
def test_morris_runs_and_a_filter_change_does_not_rerun_the_simulations(repo, tmp_path):
    workdir = _copy_workflow(repo, tmp_path)
    study = {
        "models": {"perfusion": {"base_samples": 4, "second_order": False}},
        "simulation": {"shards": 1},
        "morris": {"model": "pah", "variants": ["pre"], "trajectories": 4, "threads": 1},
        **DATA_ONLY,
    }
    config = workdir / "config" / "config.yaml"
    config.write_text(yaml.safe_dump(study))
    _run(["--cores", "2"], workdir)
    ranking = workdir / "results" / "pah" / "morris" / "pre" / "ranking.csv"
    assert "pulmonary_vascular_resistance" in ranking.read_text()
    assert (workdir / "logs" / "morris_screening" / "pah" / "pre.log").stat().st_size > 0
    study["models"]["perfusion"]["filter_ranges"] = {"peak_time": [0, 60]}
    config.write_text(yaml.safe_dump(study))
    planned = _run(["-n", "--quiet", "rules"], workdir).stdout
    assert "filter_physiological" in planned and "split_dataset" in planned
    assert "simulate_shard" not in planned and "sample_design" not in planned
    assert "morris_screening" not in planned


@pytest.mark.slow
def test_tiny_study_runs_every_stage_and_the_metamodels_do_not_depend_on_cores(repo, tmp_path):
    import pandas as pd

    workdir = _copy_workflow(repo, tmp_path / "full")
    (workdir / "config" / "config.yaml").write_text(yaml.safe_dump(TINY_FULL))
    _run(["--cores", "2"], workdir)
    results = workdir / "results"
    metrics = pd.read_csv(results / "perfusion" / "assessment" / "metrics.csv")
    assert set(metrics["method"]) == {"nn", "nn_paper", "pce", "gp", "lstm", "nn_signal"}
    for column in ("q2", "max_rel_error", "p99_rel_error", "max_abs_error", "max_range_error",
                   "rmse", "signal_rel_l2"):
        assert column in metrics.columns
    # timings live in a file of their own, so that metrics.csv is the same for the same config
    assert not {"fit_seconds", "predict_seconds"} & set(metrics.columns)
    timings = pd.read_csv(results / "perfusion" / "assessment" / "timings.csv")
    assert {"fit_seconds", "predict_seconds"} <= set(timings.columns)
    signal = metrics[metrics["output"] == "concentration"]
    assert set(signal["method"]) == {"lstm", "nn_signal"} and signal["signal_rel_l2"].gt(0).all()
    # the LSTM's scalar features come from its predicted signal
    assert {"peak_time", "area_under_curve"} <= set(metrics.loc[metrics.method == "lstm", "output"])
    for path in ("perfusion/figures/q2.png", "perfusion/figures/max_error.pdf",
                 "perfusion/figures/rnn_examples.png", "perfusion/figures/signal_error.png",
                 "pah/assessment/metrics.tex", "pah/sensitivity/heatmap.png",
                 "perfusion/sensitivity/signal_indices.png", "pah/inverse/errors.tex",
                 "pah/inverse/history.png", "perfusion/inverse/recovered.png",
                 "pah/uq/UQ_inputs.png", "pah/uq/UQ_predictions.pdf", "pah/uq/summary.tex",
                 "pah/uq/reference_0d.csv", "pah/assessment/coverage.csv",
                 "pah_pre/assessment/coverage.csv", "pah_pre/figures/coverage.png",
                 "pah_pre/sensitivity/ensemble.csv", "pah/uq/posterior_diagnostics.csv",
                 "pah/uq/posterior_comparison.csv", "pah/uq/posterior_pairs.png",
                 "pah/inverse/identifiability.csv", "perfusion/inverse/clinical_bands.csv",
                 "perfusion/inverse/stenosis_identifiability.csv",
                 ):  # fmt: skip
        assert (results / path).stat().st_size > 0, path
    sobol = pd.read_csv(results / "pah" / "sensitivity" / "sobol.csv")
    assert set(sobol["source"]) == {"0d", "nn", "pce"}
    resimulated = pd.read_csv(results / "pah" / "inverse" / "resimulated.csv")
    assert len(resimulated) == 5 and "qp_qs_ratio_rel_misfit" in resimulated.columns
    # history matching: waves of 0D runs, then the posterior beside the full design's
    waves = pd.read_csv(results / "pah" / "history_matching" / "waves.csv")
    assert list(waves["wave"])[:2] == [0, 1] and waves["runs"].iloc[0] == 40
    assert waves["nroy_share"].iloc[-1] < 1.0
    matched = pd.read_csv(results / "pah" / "history_matching" / "comparison.csv")
    assert {"history matching posterior (0D)"} < set(matched["method"])
    assert set(matched["zero_d_runs"]) == {int(waves["runs"].sum()), 96}  # (10 + 2) x 8 runs
    comparison = pd.read_csv(results / "pah" / "uq" / "comparison.csv")
    assert set(comparison["quantity"]) == {"qp_qs_ratio", "lv_output_change_percent",
                                           "rv_output_change_percent"}
    assert (workdir / "benchmarks" / "rules" / "fit_surrogates" / "pah" / "nn.tsv").exists()
    costs = pd.read_csv(results / "costs" / "cost_models.csv")
    assert set(costs["model"]) == {"perfusion", "pah", "pah_pre"} and costs["seconds"].gt(0).all()
    # the report gathers every stage, each figure under its own category
    _run(["--report", "report.html"], workdir)
    report = (workdir / "report.html").read_text()
    assert "openturns" in (results / "study" / "software.csv").read_text()
    assert yaml.safe_load((results / "study" / "config.yaml").read_text())["seed"] == 5
    for category in ("Datasets", "Metamodels", "Sensitivity", "Inverse problems", "Patient UQ",
                     "Costs", "Study", "Emulator uncertainty", "Identifiability",
                     "History matching"):
        assert f'"{category}"' in report, category
    assert (workdir / "logs" / "fit_surrogates" / "perfusion" / "lstm.log").stat().st_size > 0
    # the same fits with one core: bit-identical predictions. Only the fits compared are
    # rerun (their outputs as targets, before --forcerun, which would take them as its own)
    compared = ("nn", "lstm", "pce", "gp")
    first = {m: (results / "perfusion" / "surrogates" / m / "30" / "test_predictions.parquet")
             .read_bytes() for m in compared}
    refit = _run(["--cores", "1",
                  *(f"results/perfusion/assessment/methods/{m}.csv" for m in compared),
                  "--forcerun", "fit_surrogates"], workdir)
    jobs = re.findall(r"^(\w+)\s+(\d+)$", refit.stdout + refit.stderr, re.MULTILINE)
    assert ("fit_surrogates", "4") in jobs and ("total", "4") in jobs, refit.stderr[-3000:]
    for method, content in first.items():
        again = results / "perfusion" / "surrogates" / method / "30" / "test_predictions.parquet"
        assert again.read_bytes() == content, method
