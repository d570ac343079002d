"""Runs against accuracy (issue 20, item 4): the comparison without Snakemake on a toy model,
its settings and the study's checks, and the workflow stage planned by a dry run."""

from __future__ import annotations

import copy
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import yaml
from metacirc.design_efficiency import (
    PER_SEED_COLUMNS,
    SCHEMES,
    EfficiencySettings,
    design_efficiency,
    efficiency_entries,
    plot_efficiency,
)
from metacirc.parameters import parse_parameter_space
from metacirc.sampling import saltelli_design
from metacirc.study.checks import check_applications, design_efficiency_problems
from metacirc.study.schema import ConfigError, validate_config
from workflow_copy import copy_workflow

SNAKEMAKE = str(Path(sys.executable).with_name("snakemake"))
#: A network small enough for a test (the comparison's logic, not its accuracy).
TINY_NN = {"epochs": 5, "max_steps": 30}


def _space():
    """Two inputs on [0, 1]; y must stay below 2.6 to be physiological."""
    return parse_parameter_space({
        "name": "toy",
        "inputs": [{"name": f"x{k}", "unit": "1", "low": 0.0, "high": 1.0, "default": 0.5,
                    "description": "an input"} for k in (1, 2)],
        "outputs": [{"name": "y", "unit": "1", "description": "a smooth output",
                     "range": [None, 2.6]},
                    {"name": "z", "unit": "1", "description": "a bumpy output"}],
    })  # fmt: skip


class Toy:
    """y = 1 + x1 + x2², z = 2 + sin(6 x1) x2; a run with x1 > 0.9 fails. Counts its runs."""

    def __init__(self) -> None:
        self.runs = 0

    def __call__(self, design: pd.DataFrame) -> pd.DataFrame:
        self.runs += len(design)
        x1, x2 = design["x1"].to_numpy(), design["x2"].to_numpy()
        table = design.assign(y=1.0 + x1 + x2**2, z=2.0 + np.sin(6 * x1) * x2, status="ok",
                              reason="")
        bad = x1 > 0.9
        table.loc[bad, ["y", "z"]] = np.nan
        table.loc[bad, "status"] = "not_converged"
        return table


SETTINGS = EfficiencySettings(sizes=(24, 12), seeds=2, sobol_sizes=(48,), initial=12,
                              batch=6, candidates=64)


def _compare(saltelli: pd.DataFrame, toy: Toy):
    space = _space()
    test_runs = toy(pd.DataFrame({"sample_id": np.arange(200),
                                  "x1": np.random.default_rng(1).uniform(0, 0.9, 200),
                                  "x2": np.random.default_rng(2).uniform(0, 1, 200)}))
    test = test_runs.loc[test_runs["y"] < 2.6].reset_index(drop=True)
    toy.runs = 0
    return design_efficiency(space, toy, test, SETTINGS, seed=7, labels=("test",),
                             saltelli=saltelli, overrides=TINY_NN)


@pytest.fixture(scope="module")
def compared():
    """The comparison twice: the Saltelli rows simulated, then taken from their runs."""
    space = _space()
    design = saltelli_design(space, 16, False, seed=3)  # 64 rows
    first_toy, second_toy = Toy(), Toy()
    first = _compare(design, first_toy)
    second = _compare(Toy()(design), second_toy)
    return first, second, first_toy, second_toy


def test_every_scheme_seed_and_size_is_scored_on_runs_that_all_count(compared):
    first, _, toy, _ = compared
    per_seed = first.per_seed
    assert list(per_seed.columns[:len(PER_SEED_COLUMNS)]) == PER_SEED_COLUMNS
    expected = {(s, k, n) for s in ("saltelli", "adaptive") for k in (0, 1) for n in (12, 24)}
    expected |= {("sobol", k, n) for k in (0, 1) for n in (12, 24, 48)}
    assert set(zip(per_seed["scheme"], per_seed["seed"], per_seed["runs"], strict=True)) == expected
    # failed and unphysiological runs count as runs, and are not trained on
    assert (per_seed["pool"] <= per_seed["runs"]).all()
    assert (per_seed["pool"] < per_seed["runs"]).any()
    assert per_seed["lowest_q2"].between(-np.inf, 1).all()
    assert (per_seed["worst_p99"] > 0).all()
    # one Sobol' design of the largest size and one adaptive design per seed, the drawn rows
    saltelli_rows = len(first.runs[("saltelli", -1)])
    assert 24 <= saltelli_rows <= 48
    assert first.simulated_runs == toy.runs == 2 * 48 + 2 * 24 + saltelli_rows
    assert [len(first.runs[("adaptive", k)]) for k in (0, 1)] == [24, 24]
    assert list(first.waves[0]["runs"]) == [12, 6, 6]
    table = first.table
    assert list(table["scheme"].unique()) == list(SCHEMES)
    assert (table["seeds"] == 2).all()
    assert (table["lowest_q2_min"] <= table["lowest_q2_median"]).all()
    assert (table["lowest_q2_median"] <= table["lowest_q2_max"]).all()


def test_the_same_settings_give_the_same_result_bit_for_bit(compared):
    first, second, _, second_toy = compared
    # the second run re-simulated every design but the Saltelli rows, taken from their runs
    assert second_toy.runs == first.simulated_runs - len(first.runs[("saltelli", -1)])
    pd.testing.assert_frame_equal(first.table, second.table, check_exact=True)
    pd.testing.assert_frame_equal(first.per_seed.drop(columns="fit_seconds"),
                                  second.per_seed.drop(columns="fit_seconds"), check_exact=True)
    for key, runs in first.runs.items():
        pd.testing.assert_frame_equal(runs, second.runs[key], check_exact=True)


def test_the_figure_is_written(compared, tmp_path):
    plot_efficiency(compared[0].table, tmp_path / "efficiency.png", "toy")
    assert (tmp_path / "efficiency.png").stat().st_size > 10_000
    assert [p.name for p in tmp_path.iterdir()] == ["efficiency.png"]  # no temporary left


def test_outputs_that_all_cross_zero_give_no_p99_and_the_figure_says_so(tmp_path):
    """A model whose every output crosses zero (found with the user toy model through the
    workflow): Q² is scored, the relative error is undefined, not a crash."""
    space = _space()
    toy = Toy()

    def centred(design: pd.DataFrame) -> pd.DataFrame:
        table = toy(design)
        return table.assign(y=table["y"] - 2.0, z=table["z"] - 2.0)

    test = centred(pd.DataFrame({"sample_id": np.arange(60),
                                 "x1": np.linspace(0.0, 0.85, 60),
                                 "x2": np.linspace(1.0, 0.0, 60)}))
    settings = EfficiencySettings(sizes=(12,), seeds=1, schemes=("sobol",))
    result = design_efficiency(space, centred, test, settings, seed=3, train_on="converged",
                               overrides=TINY_NN)
    row = result.per_seed.iloc[0]
    assert np.isfinite(row["lowest_q2"]) and row["lowest_q2_output"] in {"y", "z"}
    assert np.isnan(row["worst_p99"]) and row["worst_p99_output"] == ""
    plot_efficiency(result.table, tmp_path / "efficiency.png", "centred toy")
    assert (tmp_path / "efficiency.png").stat().st_size > 10_000


def test_bad_settings_are_rejected_naming_the_field():
    with pytest.raises(ValueError) as error:
        EfficiencySettings(sizes=(), seeds=0, schemes=("lhs",))
    for field in ("efficiency.sizes", "efficiency.seeds", "efficiency.schemes: ['lhs']"):
        assert field in str(error.value)
    with pytest.raises(ValueError, match=r"efficiency\.sizes \(largest, the adaptive budget\): "
                                         r"100 runs is below efficiency\.initial \(250\)"):
        EfficiencySettings(sizes=(50, 100))
    with pytest.raises(ValueError, match=r"efficiency\.batch: 0 runs per wave"):
        EfficiencySettings(sizes=(50, 100), initial=20, batch=0)
    EfficiencySettings(sizes=(50, 100), schemes=("sobol",))  # no adaptive design: no initial


@pytest.fixture
def default_config(repo):
    with (repo / "config" / "config.yaml").open() as handle:
        return yaml.safe_load(handle)


def test_the_default_study_leaves_it_off(default_config):
    config = validate_config(default_config)
    assert config["efficiency"]["enabled"] is False
    assert efficiency_entries(config) == []
    assert design_efficiency_problems(config) == []


def test_the_study_checks_name_each_bad_field(default_config):
    raw = copy.deepcopy(default_config)
    raw["efficiency"] = {"enabled": True, "models": ["pah", "nope"], "sizes": [100, 30000],
                         "initial": 50, "batch": 50}
    raw["models"]["pah"]["test_design"] = False
    problems = design_efficiency_problems(validate_config(raw))
    text = "\n".join(problems)
    assert "config field efficiency.models: 'nope' is no enabled study entry" in text
    assert "config field efficiency.models: 'pah' has no independent test set" in text
    assert ("config field efficiency.sizes: the largest, 30000, exceeds the 22528 rows of "
            "the Saltelli design of 'pah'") in text
    with pytest.raises(ConfigError, match=r"efficiency\.models"):
        check_applications(validate_config(raw))
    # the schema names the field of a value out of its type or range
    raw["efficiency"] = {"enabled": True, "schemes": ["lhs"], "seeds": 0}
    with pytest.raises(ConfigError) as error:
        validate_config(raw)
    assert "config field efficiency.schemes.0: 'lhs'" in str(error.value)
    assert "config field efficiency.seeds: 0" in str(error.value)


def _tiny_study(default_config: dict, efficiency: dict) -> dict:
    """The default study cut to Model 2 at a tiny size, data stages only, the stage on."""
    config = copy.deepcopy(default_config)
    config["models"] = {"pah": {"base_samples": 8, "second_order": False,
                                "test_design": {"runs": 64}}}
    config["simulation"]["shards"] = 2
    config["surrogates"]["settings"]["nn"] = TINY_NN
    config["uq"]["enabled"] = False
    config["morris"]["enabled"] = False
    config["sensitivity"]["enabled"] = False
    config["inverse"]["enabled"] = False
    config["efficiency"] = efficiency
    return config


TINY_EFFICIENCY = {"enabled": True, "sizes": [16, 32], "seeds": 2, "initial": 16, "batch": 8,
                   "candidates": 64}


def test_a_dry_run_plans_the_stage_and_a_bad_setting_stops_it(repo, tmp_path, default_config):
    workdir = copy_workflow(repo, tmp_path)
    study = workdir / "config" / "config.yaml"
    study.write_text(yaml.safe_dump(_tiny_study(default_config, TINY_EFFICIENCY)))
    planned = subprocess.run([SNAKEMAKE, "-n", "--quiet", "rules"], cwd=workdir,
                             capture_output=True, text=True, timeout=300)
    assert planned.returncode == 0, planned.stdout[-3000:] + planned.stderr[-3000:]
    assert "design_efficiency" in planned.stdout + planned.stderr
    shown = subprocess.run([SNAKEMAKE, "-n", "results/pah/design/efficiency.csv"], cwd=workdir,
                           capture_output=True, text=True, timeout=300)
    assert shown.returncode == 0, shown.stdout[-3000:] + shown.stderr[-3000:]
    assert "results/pah/test_design/dataset.parquet" in shown.stdout
    assert "results/pah/simulations.parquet" in shown.stdout  # its Saltelli rows are lent
    bad = _tiny_study(default_config, {**TINY_EFFICIENCY, "sizes": [16, 400]})
    study.write_text(yaml.safe_dump(bad))
    refused = subprocess.run([SNAKEMAKE, "-n"], cwd=workdir, capture_output=True, text=True,
                             timeout=300)
    assert refused.returncode != 0
    assert "config field efficiency.sizes: the largest, 400, exceeds" in (refused.stdout
                                                                          + refused.stderr)
    assert not (workdir / "results").exists()


@pytest.mark.slow
def test_the_stage_runs_in_a_tiny_study_and_writes_its_table(repo, tmp_path, default_config):
    workdir = copy_workflow(repo, tmp_path)
    (workdir / "config" / "config.yaml").write_text(
        yaml.safe_dump(_tiny_study(default_config, TINY_EFFICIENCY)))
    result = subprocess.run([SNAKEMAKE, "--cores", "2", "results/pah/design/efficiency.csv"],
                            cwd=workdir, capture_output=True, text=True, timeout=1200)
    assert result.returncode == 0, result.stdout[-3000:] + result.stderr[-3000:]
    table = pd.read_csv(workdir / "results" / "pah" / "design" / "efficiency.csv")
    assert list(table["scheme"].unique()) == list(SCHEMES)
    assert sorted(set(table["runs"])) == [16, 32]
    assert (table["seeds"] == 2).all()
    assert (workdir / "results" / "pah" / "design" / "efficiency.png").is_file()
    seeds = pd.read_csv(workdir / "results" / "pah" / "design" / "efficiency_seeds.csv")
    assert len(seeds) == 3 * 2 * 2
