"""History matching of any study entry (``history_matching.entry``), a user model's included:
the stage on a toy user model whose non-implausible space is known in closed form, the
section's target and its defaults (the PAH patient), the checks that name the field before
any job, and the workflow planning (and, slow, running) the stage on a user entry.

The toy (tests/user_models/hm_toy.yaml, hm_toy.py): ya = a, yb = b c, with c held at 1 and
ya, yb measured with sd 0.03, the NROY space by the largest implausibility is the box
|a − 0.5| < 0.09, |b − 0.4| < 0.09 (share 0.18² of the prior box), and the posterior of
(a, b) is N((0.5, 0.4), 0.03²) per input.
"""

from __future__ import annotations

import copy
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import yaml
from metacirc.models.user.model import UserModel
from metacirc.models.user.spec import parse_simulator
from metacirc.parameters import load_parameter_space
from metacirc.stages.history_matching import match_entry
from metacirc.study.checks import check_applications, history_matching_problems
from metacirc.study.entries import NOT_WAVE_KEYS, matching_target
from metacirc.study.schema import ConfigError, validate_config
from workflow_copy import copy_workflow

REPO = Path(__file__).resolve().parents[1]
HERE = "tests/user_models"
SPACE_FILE = f"{HERE}/hm_toy.yaml"
SNAKEMAKE = str(Path(sys.executable).with_name("snakemake"))

#: ya = a and yb = b (c held at 1) measured at 0.5 and 0.4, each with sd 0.03.
MEASUREMENTS = {"ya": {"value": 0.5, "relative_error": 0.06},
                "yb": {"value": 0.4, "relative_error": 0.075}}
#: Waves small enough for a few seconds: 16 + 20 + 20 runs, the largest implausibility.
WAVES = {"initial_runs": 16, "runs_per_wave": 20, "max_waves": 3, "rule": "max",
         "threshold": 3.0, "stop_ratio": 0.0, "min_shrink": 0.0, "pool_size": 4096,
         "candidates": 400, "fit_points": 60}
POSTERIOR = {"walkers": 16, "steps": 1500, "burn_in": 300, "thin": 5, "predictive_draws": 32}


class _Recording:
    """A model that passes each call on to ``model`` and records the sample ids it saw."""

    def __init__(self, model: UserModel):
        self.model, self.space, self.ids = model, model.space, []

    def simulate(self, inputs: pd.DataFrame) -> pd.DataFrame:
        self.ids += inputs.index.tolist()
        return self.model.simulate(inputs)


def _toy_model(tmp_path: Path) -> UserModel:
    spec = parse_simulator({"callable": f"{HERE}/hm_toy.py:simulate"},
                           "config field models.hm_toy.simulator")
    return UserModel(load_parameter_space(REPO / SPACE_FILE), spec, "hm_toy",
                     tmp_path / "build", None, tmp_path / "work", 1, REPO)


def _match(tmp_path: Path, seed: int = 0):
    model = _Recording(_toy_model(tmp_path))
    target = {"entry": "hm_toy", "measurements": MEASUREMENTS, "fixed_inputs": {"c": 1.0}}
    try:
        return match_entry(model, target, WAVES, POSTERIOR, seed), model
    finally:
        model.model.close()


# ----------------------------------------------------------------------------- the stage


def test_a_user_model_is_matched_to_its_analytic_nroy_and_posterior(tmp_path):
    found, model = _match(tmp_path)
    assert found.stop_reason == "max_waves" and len(found.runs) == 16 + 20 + 20
    # every run reached the simulator once, with ids that go on from wave to wave and on
    # to the 32 runs of the predictive
    assert model.ids == list(range(56 + 32))
    final = found.waves.iloc[-1]
    assert final["nroy_share"] == pytest.approx(0.18 * 0.18, abs=0.003)
    points = found.nroy[["a", "b"]].to_numpy()
    assert np.all(np.abs(points - [0.5, 0.4]) < 0.09 + 1e-3)
    # c was held at 1: yb = b c is b on every successful run
    ok = found.runs[found.runs["status"] == "ok"]
    np.testing.assert_allclose(ok["yb"], ok["b"], rtol=0, atol=1e-15)
    assert set(found.draws.columns) == {"a", "b"}
    assert found.waves.loc[1:2, "nonimplausible_all_0d"].tolist() == [1.0, 1.0]
    # the posterior on the last wave's emulator is N(z, h²) per input, h = 0.03
    np.testing.assert_allclose(found.draws.mean().to_numpy(), [0.5, 0.4], atol=0.01)
    np.testing.assert_allclose(found.draws.std().to_numpy(), [0.03, 0.03], rtol=0.15)
    # its predictive on the 0D model: the matched outputs, beside the measurements
    summary = found.summary.set_index("output")
    assert list(summary.index) == ["ya", "yb"] and (summary["samples"] == 32).all()
    np.testing.assert_allclose(summary["median"], [0.5, 0.4], atol=0.015)
    np.testing.assert_allclose(summary["observation_sd"], [0.03, 0.03])
    assert summary["covered"].all()
    assert found.predictive_nonimplausible >= 0.95
    assert set(found.predictive.columns) >= {"a", "b", "ya", "yb", "status", "nonimplausible"}
    np.testing.assert_allclose(found.measurements["observation_sd"], [0.03, 0.03])


def test_the_same_target_and_seed_give_the_same_runs_and_draws_bit_for_bit(tmp_path):
    first, _ = _match(tmp_path / "one")
    second, _ = _match(tmp_path / "two")
    pd.testing.assert_frame_equal(first.runs, second.runs, check_exact=True)
    assert first.draws.to_numpy().tobytes() == second.draws.to_numpy().tobytes()
    pd.testing.assert_frame_equal(first.predictive, second.predictive, check_exact=True)


def test_the_nroy_figure_of_a_single_estimated_input_is_one_panel(tmp_path):
    from metacirc.plots.history_matching import plot_nroy_pairs

    runs = pd.DataFrame({"wave": np.repeat([0, 1], 10), "a": np.linspace(0.0, 1.0, 20)})
    plot_nroy_pairs(runs, ["a"], {"a": (0.0, 1.0)}, tmp_path / "pairs.png")
    assert (tmp_path / "pairs.png").stat().st_size > 0
    assert (tmp_path / "pairs.pdf").stat().st_size > 0


# ----------------------------------------------------------------------------- the target


def _user_study(**history_matching) -> dict:
    """A study of the toy user entry with history matching on it (uq disabled)."""
    return {
        "seed": 3,
        "models": {"hm_toy": {"space_file": str(REPO / SPACE_FILE), "base_samples": 8,
                              "second_order": False,
                              "simulator": {"callable": f"{HERE}/hm_toy.py:simulate"}}},
        "surrogates": {"enabled": False},
        "sensitivity": {"enabled": False},
        "inverse": {"enabled": False},
        "uq": {"enabled": False},
        "morris": {"enabled": False},
        "history_matching": {"entry": "hm_toy", "measurements": MEASUREMENTS,
                             "fixed_inputs": {"c": 1.0}, **WAVES,
                             "posterior": {"walkers": 8, "steps": 200, "burn_in": 50,
                                           "thin": 2, "predictive_draws": 8},
                             **history_matching},
    }


def test_the_default_target_is_the_pah_patient_of_the_uq_section():
    with (REPO / "config" / "config.yaml").open() as handle:
        config = validate_config(yaml.safe_load(handle))
    target = matching_target(config)
    assert target.patient and target.runs and target.entry == config["uq"]["pre_model"]
    assert target.folder == "results/pah/history_matching" and target.label == "patient"
    assert target.measurements == config["uq"]["measurements"]
    assert target.fixed_inputs == config["uq"]["fixed_inputs"]
    assert (target.measurements_field, target.fixed_field) == ("uq.measurements",
                                                              "uq.fixed_inputs")
    # the default study's section names no target: its rule params stay as they were
    assert not set(config["history_matching"]) & {"entry", "measurements", "fixed_inputs"}
    off = copy.deepcopy(config)
    off["uq"]["enabled"] = False
    assert not matching_target(off).runs  # without an entry it runs with the uq section


def test_another_entry_is_its_own_target_under_its_own_folder():
    config = validate_config(_user_study())
    target = matching_target(config)
    assert target.entry == "hm_toy" and not target.patient and target.runs
    assert target.folder == "results/hm_toy/history_matching" and target.label == "hm_toy"
    assert target.measurements == MEASUREMENTS and target.fixed_inputs == {"c": 1.0}
    assert target.measurements_field == "history_matching.measurements"
    assert history_matching_problems(config) == []
    assert check_applications(config) == []
    assert set(NOT_WAVE_KEYS) >= {"entry", "measurements", "fixed_inputs"}
    free = _user_study()
    del free["history_matching"]["fixed_inputs"]
    assert matching_target(validate_config(free)).fixed_inputs == {}


OUTPUTS = "its outputs are ['ya', 'yb', 'sum']"


@pytest.mark.parametrize(("change", "field", "words"), [
    ({"entry": "nope"}, "history_matching.entry", "'nope' is not a study entry; the entries "
                                                  "are ['hm_toy']"),
    ({"measurements": None}, "history_matching.measurements", "missing; history matching of "
                                                              "study entry hm_toy"),
    ({"measurements": {"pressure": {"value": 1.0, "relative_error": 0.1}}},
     "history_matching.measurements.pressure", OUTPUTS),
    ({"measurements": {"trace": {"value": 1.0, "relative_error": 0.1}}},
     "history_matching.measurements.trace", OUTPUTS),
    ({"measurements": {"ya": {"value": 0.0, "relative_error": 0.1}}},
     "history_matching.measurements.ya", "an observation sd of 0"),
    ({"fixed_inputs": {"c": 5.0}}, "history_matching.fixed_inputs.c",
     "5 is outside the bounds [0.5, 2]"),
    ({"fixed_inputs": {"d": 0.5}}, "history_matching.fixed_inputs.d", "is not sampled"),
    ({"fixed_inputs": {"x": 0.5}}, "history_matching.fixed_inputs.x", "not an input"),
    ({"fixed_inputs": {"a": 0.5, "b": 0.5, "c": 1.0}}, "history_matching.fixed_inputs",
     "holds every sampled input"),
    ({"rule": ["max", "third_max"]}, "history_matching.rule",
     "third_max needs at least 3 measurements"),
    ({"posterior": {"walkers": 3}}, "history_matching.posterior.walkers",
     "below twice the 2 inputs"),
    ({"posterior": {"steps": 100, "burn_in": 100}}, "history_matching.posterior.burn_in",
     "must be below"),
    ({"candidates": 5}, "history_matching.candidates", "runs_per_wave"),
])  # fmt: skip
def test_bad_target_settings_are_rejected_naming_the_field(change, field, words):
    raw = _user_study()
    section = raw["history_matching"]
    for key, value in change.items():
        if value is None:
            section.pop(key)
        elif key == "posterior":
            section["posterior"] = {**section["posterior"], **value}
        else:
            section[key] = value
    config = validate_config(raw)
    problems = [p for p in history_matching_problems(config) if f"config field {field}" in p]
    assert len(problems) == 1, history_matching_problems(config)
    assert words in problems[0], problems[0]
    with pytest.raises(ConfigError, match=f"config field {field}"):
        check_applications(config)


def test_a_disabled_entry_and_the_patients_own_measurements_are_checked():
    raw = _user_study()
    raw["models"]["hm_toy"]["enabled"] = False
    raw["models"]["perfusion"] = {}
    problems = history_matching_problems(validate_config(raw))
    assert problems == ["config field history_matching.entry: 'hm_toy' is a study entry with "
                        "enabled: false; enable it or match an enabled entry (['perfusion'])"]
    with (REPO / "config" / "config.yaml").open() as handle:
        default = yaml.safe_load(handle)
    default["history_matching"] = {"measurements": {
        "no_such": {"value": 1.0, "relative_error": 0.1},
        "mean_pa_pressure": {"value": 85.0, "relative_error": 0.025}}}
    problems = history_matching_problems(validate_config(default))
    assert len(problems) == 1 and problems[0].startswith(
        "config field history_matching.measurements.no_such: not an output of study entry "
        "pah_pre"), problems


@pytest.mark.parametrize(("section", "field"), [
    ({"entri": "hm_toy"}, "history_matching"),
    ({"measurements": {"ya": {"value": 0.5, "relative_error": 0.0}}},
     "history_matching.measurements.ya.relative_error"),
    ({"measurements": {"ya": {"value": 0.5}}}, "history_matching.measurements.ya"),
    ({"fixed_inputs": {"c": "one"}}, "history_matching.fixed_inputs.c"),
])  # fmt: skip
def test_the_schema_rejects_a_malformed_target_naming_the_field(section, field):
    raw = _user_study()
    raw["history_matching"].update(section)
    with pytest.raises(ConfigError, match=f"config field {field}"):
        validate_config(raw)


# ----------------------------------------------------------------------------- the workflow


def _study_folder(tmp_path: Path, study: dict) -> Path:
    workdir = copy_workflow(REPO, tmp_path / "study")
    (workdir / "tests").mkdir()
    subprocess.run(["cp", "-r", str(REPO / HERE), str(workdir / "tests")], check=True)
    study = copy.deepcopy(study)
    study["models"]["hm_toy"]["space_file"] = SPACE_FILE
    (workdir / "config" / "config.yaml").write_text(yaml.safe_dump(study))
    return workdir


def test_a_dry_run_plans_history_matching_of_a_user_entry(tmp_path):
    workdir = _study_folder(tmp_path, _user_study())
    result = subprocess.run([SNAKEMAKE, "-n"], cwd=workdir, capture_output=True, text=True,
                            timeout=300)
    output = result.stdout + result.stderr
    assert result.returncode == 0, output[-4000:]
    assert "rule history_matching:" in output
    for name in ("waves.csv", "predictive_summary.csv", "nroy_pairs.png"):
        assert f"results/hm_toy/history_matching/{name}" in output, output[-3000:]
    assert "compare_history_matching" not in output and "results/pah" not in output
    assert "logs/history_matching/hm_toy.log" in output
    assert not (workdir / "results").exists()


def test_a_bad_target_stops_snakemake_before_any_job(tmp_path):
    study = _user_study(measurements={"pressure": {"value": 90.0, "relative_error": 0.05}})
    workdir = _study_folder(tmp_path, study)
    result = subprocess.run([SNAKEMAKE, "-n"], cwd=workdir, capture_output=True, text=True,
                            timeout=300)
    output = result.stdout + result.stderr
    assert result.returncode != 0
    assert "config field history_matching.measurements.pressure: not an output of study " \
           "entry hm_toy" in output, output[-3000:]
    assert not (workdir / "results").exists()


@pytest.mark.slow
def test_the_stage_runs_on_a_user_entry_through_the_workflow(tmp_path):
    workdir = _study_folder(tmp_path, _user_study())
    folder = "results/hm_toy/history_matching"
    result = subprocess.run([SNAKEMAKE, "--cores", "2", f"{folder}/predictive_summary.csv"],
                            cwd=workdir, capture_output=True, text=True, timeout=1200)
    assert result.returncode == 0, result.stdout[-4000:] + result.stderr[-4000:]
    waves = pd.read_csv(workdir / folder / "waves.csv")
    assert waves["runs"].sum() == 56 and waves["nroy_share"].iloc[-1] == pytest.approx(
        0.0324, abs=0.003)
    summary = pd.read_csv(workdir / folder / "predictive_summary.csv").set_index("output")
    np.testing.assert_allclose(summary["median"], [0.5, 0.4], atol=0.02)
    timing = json.loads((workdir / folder / "timing.json").read_text())
    assert timing["runs"] == 56 and timing["stop_reason"] == "max_waves"
    for name in ("nroy_pairs.png", "outputs_by_wave.png", "posterior_draws.csv"):
        assert (workdir / folder / name).stat().st_size > 0
    # the stage needs no design of the entry: only the history matching ran
    assert not (workdir / "results/hm_toy/design.parquet").exists()
