"""The adaptive batch design (waves of runs chosen by a GP's spread), without Snakemake."""

from __future__ import annotations

import copy
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import yaml
from metacirc.adaptive import (
    WAVE_COLUMNS,
    AdaptiveSettings,
    assemble_waves,
    fit_wave_emulator,
    propose_wave,
    ranked_batch,
)
from metacirc.parameters import parse_parameter_space
from metacirc.study.entries import model_settings
from metacirc.study.schema import ConfigError, validate_config
from workflow_copy import copy_workflow


def _space(ranged: bool = False):
    """Two inputs on [0, 1] and two outputs; ``ranged``: y must stay below 1.5."""
    y = {"name": "y", "unit": "1", "description": "a smooth output"}
    if ranged:
        y["range"] = [None, 1.5]
    return parse_parameter_space({
        "name": "toy",
        "inputs": [{"name": f"x{k}", "unit": "1", "low": 0.0, "high": 1.0, "default": 0.5,
                    "description": "an input"} for k in (1, 2)],
        "outputs": [y, {"name": "z", "unit": "1", "description": "a bumpy output"}],
    })  # fmt: skip


def _simulate(design: pd.DataFrame, fail_right: bool = False) -> pd.DataFrame:
    """The toy model: y = 1 + x1 + x2², z = 2 + sin(6 x1) x2; with ``fail_right`` every run
    with x1 > 0.5 fails."""
    x1, x2 = design["x1"].to_numpy(), design["x2"].to_numpy()
    table = design.assign(y=1.0 + x1 + x2**2, z=2.0 + np.sin(6 * x1) * x2, status="ok",
                          reason="")
    if fail_right:
        bad = x1 > 0.5
        table.loc[bad, ["y", "z"]] = np.nan
        table.loc[bad, "status"] = "not_converged"
    return table


@pytest.fixture
def default_config(repo):
    with (repo / "config" / "config.yaml").open() as handle:
        return yaml.safe_load(handle)


def test_the_settings_give_the_waves_and_name_every_bad_field():
    settings = AdaptiveSettings(initial=100, batch=40, budget=250)
    assert settings.waves == 5  # 100, then 40, 40, 40 and the last 30
    assert [settings.wave_runs(k) for k in range(5)] == [100, 40, 40, 40, 30]
    assert AdaptiveSettings(initial=100, batch=40, budget=100).waves == 1
    with pytest.raises(ValueError, match=r"design\.budget: 50 runs is below design\.initial"):
        AdaptiveSettings(initial=100, batch=40, budget=50)
    with pytest.raises(ValueError, match=r"design\.batch: 0 runs per wave"):
        AdaptiveSettings(initial=10, batch=0, budget=50)
    with pytest.raises(ValueError, match=r"design\.candidates: 5 candidates cannot give"):
        AdaptiveSettings(initial=10, batch=20, budget=50, candidates=5)
    with pytest.raises(ValueError, match=r"design\.target: -0\.1"):
        AdaptiveSettings(initial=10, batch=5, budget=50, target=-0.1)


def test_a_batch_of_zero_is_rejected_by_the_schema_naming_the_field(default_config):
    config = copy.deepcopy(default_config)
    config["models"]["pah"]["design"] = {"scheme": "adaptive", "initial": 10, "batch": 0,
                                         "budget": 20}
    with pytest.raises(ConfigError, match=r"config field models\.pah\.design\.batch: 0 is less"):
        validate_config(config)


def test_the_success_weight_is_a_design_setting_checked_before_any_job(default_config):
    config = copy.deepcopy(default_config)
    design = {"scheme": "adaptive", "initial": 10, "batch": 5, "budget": 20}
    config["models"]["pah"]["design"] = {**design, "success_power": 0.5}
    settings = model_settings(validate_config(config), "pah")
    assert AdaptiveSettings.from_config(settings.adaptive).success_power == 0.5
    config["models"]["pah"]["design"] = {**design, "success_power": -0.5}
    with pytest.raises(ConfigError, match=r"models\.pah\.design\.success_power: -0\.5 is less "
                                          r"than the minimum of 0"):
        validate_config(config)
    config["models"]["pah"].pop("design")
    config["efficiency"] = {"success_power": -1}
    with pytest.raises(ConfigError, match=r"efficiency\.success_power: -1 is less than"):
        validate_config(config)


def test_an_adaptive_entry_spends_its_budget(default_config):
    config = copy.deepcopy(default_config)
    config["models"]["pah"]["design"] = {"scheme": "adaptive", "initial": 100, "batch": 50,
                                         "budget": 300, "target": 0.01}
    settings = model_settings(validate_config(config), "pah")
    assert settings.is_adaptive and not settings.is_saltelli
    assert settings.runs(10) == 300
    assert AdaptiveSettings.from_config(settings.adaptive) == AdaptiveSettings(
        initial=100, batch=50, budget=300, target=0.01)


def test_a_gp_spread_grows_away_from_the_runs_it_saw():
    """What the batch relies on: far from the data the emulator says it does not know."""
    rng = np.random.default_rng(0)
    unit = rng.uniform(0.0, 1.0, (80, 2)) * [0.5, 1.0]  # runs only where x1 < 0.5
    values = pd.DataFrame({"y": np.sin(4 * unit[:, 0]) + unit[:, 1]})
    emulator = fit_wave_emulator(unit, values, seed=1)
    _, near = emulator.predict(rng.uniform(0.0, 1.0, (200, 2)) * [0.45, 1.0])
    _, far = emulator.predict(np.column_stack([rng.uniform(0.9, 1.0, 200),
                                               rng.uniform(0.0, 1.0, 200)]))
    assert np.median(far) > 10 * np.median(near)


def test_wave_0_is_a_sobol_design_and_a_wave_is_the_same_bit_for_bit():
    space = _space()
    settings = AdaptiveSettings(initial=32, batch=16, budget=64, candidates=512)
    design, summary = propose_wave(space, settings, 0, pd.DataFrame({"sample_id": []}), False, 1)
    assert len(design) == 32 and list(design["sample_id"]) == list(range(32))
    assert summary["runs"] == 32 and summary["stopped"] is False
    runs = _simulate(design)
    first, row = propose_wave(space, settings, 1, runs, False, 2)
    again, _ = propose_wave(space, settings, 1, runs, False, 2)
    assert first.equals(again)
    assert len(first) == 16 and list(first["sample_id"]) == list(range(16))
    assert set(row) == set(WAVE_COLUMNS) and row["pool_runs"] == 32
    assert row["estimated_p99_rel_error"] > 0 and row["worst_output"] in {"y", "z"}
    # no pick repeats a run or another pick
    unit = np.vstack([runs[["x1", "x2"]].to_numpy(), first[["x1", "x2"]].to_numpy()])
    distances = np.sqrt(((unit[:, None] - unit[None]) ** 2).sum(axis=2))
    assert distances[np.triu_indices(len(unit), 1)].min() > 1e-3


def test_a_wave_keeps_away_from_where_runs_fail():
    """The classifier of every status lowers the score where runs fail: a failed run costs
    as much as a good one."""
    space = _space()
    settings = AdaptiveSettings(initial=64, batch=24, budget=200, candidates=1024)
    wave0, _ = propose_wave(space, settings, 0, pd.DataFrame({"sample_id": []}), False, 3)
    runs = _simulate(wave0, fail_right=True)
    assert 0 < (runs["status"] != "ok").sum() < len(runs)
    design, row = propose_wave(space, settings, 1, runs, False, 4)
    assert (design["x1"] <= 0.5).mean() >= 0.8
    assert row["pool_runs"] == int((runs["status"] == "ok").sum())
    assert row["mean_success_probability"] < 0.8
    # the ablation of bench_success_weighting.py: without the classifier the same wave
    # spends most of its runs where they fail (ALC points to the box the GP has not seen)
    blind, blind_row = propose_wave(space, replace(settings, success_power=0.0), 1, runs,
                                    False, 4)
    assert (blind["x1"] > 0.5).mean() >= 0.5  # 1.0 here, where the GP knows nothing
    assert blind_row["mean_success_probability"] == 1.0
    # a tempered weight (the probability to the power 0.25) lies between the two
    tempered, tempered_row = propose_wave(space, replace(settings, success_power=0.25), 1,
                                          runs, False, 4)
    share = {name: float((wave["x1"] > 0.5).mean())
             for name, wave in (("weighted", design), ("tempered", tempered), ("blind", blind))}
    assert share["weighted"] < share["tempered"] < share["blind"], share  # 0, 0.29, 1
    assert row["mean_success_probability"] < tempered_row["mean_success_probability"] < 1.0
    with pytest.raises(ValueError, match=r"design\.success_power: -1\.0; give a number >= 0"):
        replace(settings, success_power=-1.0)
    # a study's design section sets it (config: models.<entry>.design.success_power)
    assert AdaptiveSettings.from_config({"scheme": "adaptive", "initial": 64, "batch": 24,
                                         "budget": 200, "success_power": 0.25}
                                        ).success_power == 0.25


def test_the_physiological_ranges_count_as_failures_when_training_on_them():
    space = _space(ranged=True)  # y < 1.5: about half of the box
    settings = AdaptiveSettings(initial=64, batch=24, budget=200, candidates=1024)
    wave0, _ = propose_wave(space, settings, 0, pd.DataFrame({"sample_id": []}), False, 3)
    runs = _simulate(wave0)
    _, physiological = propose_wave(space, settings, 1, runs, False, 4, "physiological")
    _, converged = propose_wave(space, settings, 1, runs, False, 4, "converged")
    assert physiological["pool_runs"] < converged["pool_runs"] == 64


def test_a_target_met_stops_the_design_and_later_waves_run_nothing():
    space = _space()
    loose = AdaptiveSettings(initial=32, batch=16, budget=96, candidates=256, target=10.0)
    wave0, _ = propose_wave(space, loose, 0, pd.DataFrame({"sample_id": []}), False, 1)
    design, row = propose_wave(space, loose, 1, _simulate(wave0), False, 2)
    assert design.empty and row["stopped"] is True and row["runs"] == 0
    later, row = propose_wave(space, loose, 2, _simulate(wave0), True, 3)
    assert later.empty and row["stopped"] is True and list(later.columns) == ["sample_id",
                                                                              "x1", "x2"]


def test_the_test_set_measures_each_waves_emulator():
    space = _space()
    settings = AdaptiveSettings(initial=48, batch=16, budget=96, candidates=256)
    wave0, _ = propose_wave(space, settings, 0, pd.DataFrame({"sample_id": []}), False, 1)
    test = _simulate(pd.DataFrame({"sample_id": range(50),
                                   "x1": np.linspace(0.05, 0.95, 50),
                                   "x2": np.linspace(0.95, 0.05, 50)}))
    _, row = propose_wave(space, settings, 1, _simulate(wave0), False, 2, test=test)
    assert 0 < row["test_p99_rel_error"] < 0.2


def test_ranked_batch_spreads_the_picks_even_where_the_score_is_one_peak():
    rng = np.random.default_rng(0)
    pool = rng.uniform(0.0, 1.0, (400, 2))
    score = np.exp(-((pool - 0.8) ** 2).sum(axis=1) / 0.01)  # one narrow peak
    picks = ranked_batch(pool, score, np.ones(400), rng.uniform(0.0, 0.3, (5, 2)), 10)
    assert len(set(picks.tolist())) == 10
    chosen = pool[picks]
    spread = np.sqrt(((chosen[:, None] - chosen[None]) ** 2).sum(axis=2))
    assert spread[np.triu_indices(10, 1)].min() > 0.05


def test_the_waves_assemble_into_one_design_numbered_on():
    space = _space()
    settings = AdaptiveSettings(initial=20, batch=10, budget=40, candidates=128)
    wave0, row0 = propose_wave(space, settings, 0, pd.DataFrame({"sample_id": []}), False, 1)
    runs0 = _simulate(wave0)
    wave1, row1 = propose_wave(space, settings, 1, runs0, False, 2)
    design, simulations, waves = assemble_waves([wave0, wave1], [runs0, _simulate(wave1)],
                                                [row0, row1])
    assert list(design["sample_id"]) == list(range(30))
    assert list(design["wave"]) == [0] * 20 + [1] * 10
    assert simulations["sample_id"].equals(design["sample_id"])
    assert list(waves.columns) == WAVE_COLUMNS and list(waves["wave"]) == [0, 1]
    with pytest.raises(ValueError, match="wave 1: 9 simulated runs for a design of 10"):
        assemble_waves([wave0, wave1], [runs0, _simulate(wave1).iloc[:9]], [row0, row1])


def test_wave_0_starts_before_the_test_set_and_later_waves_wait_for_it(repo, tmp_path,
                                                                        default_config):
    """Wave 0 is a space-filling design with no emulator, so its job does not wait for the
    independent test set's simulations; every later wave measures its emulator on them."""
    config = copy.deepcopy(default_config)
    config["models"] = {"pah": {"design": {"scheme": "adaptive", "initial": 16, "batch": 8,
                                           "budget": 32}, "test_design": {"runs": 64}}}
    for section in ("uq", "morris", "sensitivity", "inverse"):
        config[section]["enabled"] = False
    workdir = copy_workflow(repo, tmp_path)
    (workdir / "config" / "config.yaml").write_text(yaml.safe_dump(config))
    snakemake = str(Path(sys.executable).with_name("snakemake"))
    plans = {}
    for wave in (0, 1):
        planned = subprocess.run([snakemake, "-n", f"results/pah/waves/{wave}/design.parquet"],
                                 cwd=workdir, capture_output=True, text=True, timeout=300)
        assert planned.returncode == 0, planned.stdout[-3000:] + planned.stderr[-3000:]
        plans[wave] = planned.stdout
    assert "rule propose_wave" in plans[0]
    assert "test_design/dataset.parquet" not in plans[0]
    assert "results/pah/test_design/dataset.parquet" in plans[1]
