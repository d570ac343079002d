"""The Snakemake workflow itself: dry run and lint on the default config, and a tiny real run."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

SNAKEMAKE = str(Path(sys.executable).with_name("snakemake"))


def _copy_workflow(repo: Path, target: Path) -> Path:
    target.mkdir(parents=True, exist_ok=True)
    for part in ("Snakefile", "config", "workflow", "envs"):
        source = repo / part
        if source.is_dir():
            shutil.copytree(source, target / part, ignore=shutil.ignore_patterns("__pycache__"))
        else:
            shutil.copy(source, target / part)
    return target


def _run(args: list[str], cwd: Path) -> subprocess.CompletedProcess:
    result = subprocess.run(
        [SNAKEMAKE, *args], cwd=cwd, capture_output=True, text=True, timeout=1800
    )
    assert result.returncode == 0, result.stdout[-4000:] + result.stderr[-4000:]
    return result


def test_dry_run_of_the_default_study_is_clean(repo):
    result = _run(["-n", "--quiet", "rules"], repo)
    assert "simulate_shard" in result.stdout + result.stderr


def test_lint_is_clean(repo):
    result = subprocess.run(
        [SNAKEMAKE, "--lint"], cwd=repo, capture_output=True, text=True, timeout=300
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
