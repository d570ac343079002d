"""Design schemes (saltelli, sobol, lhs) and the independent test set, without Snakemake."""

from __future__ import annotations

import copy

import numpy as np
import pandas as pd
import pytest
import yaml
from metacirc.parameters import parse_parameter_space
from metacirc.sampling import (
    design_metadata,
    design_runs,
    point_set_design,
    saltelli_design,
    study_design,
)
from metacirc.splitting import independent_test_rows
from metacirc.study.checks import check_models
from metacirc.study.entries import model_settings
from metacirc.study.schema import ConfigError, validate_config
from scipy.stats import qmc


def _space(d: int = 3):
    return parse_parameter_space({
        "name": "box",
        "inputs": [{"name": f"x{k}", "unit": "1", "low": float(k), "high": float(k) + 2.0,
                    "default": float(k) + 1.0, "description": "an input"} for k in range(d)],
        "outputs": [{"name": "y", "unit": "1", "description": "an output"}],
    })  # fmt: skip


def _square():
    """Two inputs on [0, 1], one scalar output y."""
    return parse_parameter_space({
        "name": "square",
        "inputs": [{"name": f"x{k}", "unit": "1", "low": 0.0, "high": 1.0, "default": 0.5,
                    "description": "an input"} for k in (1, 2)],
        "outputs": [{"name": "y", "unit": "1", "description": "an output"}],
    })  # fmt: skip


@pytest.fixture
def default_config(repo):
    with (repo / "config" / "config.yaml").open() as handle:
        return yaml.safe_load(handle)


@pytest.mark.parametrize("scheme", ["sobol", "lhs"])
def test_a_point_set_design_fills_the_box_and_is_the_same_bit_for_bit(scheme):
    space = _space()
    design = point_set_design(space, scheme, 100, seed=7)
    assert list(design.columns) == ["sample_id", "x0", "x1", "x2"]
    assert list(design["sample_id"]) == list(range(100))
    for k in range(3):
        assert design[f"x{k}"].between(k, k + 2.0).all()
    again = point_set_design(space, scheme, 100, seed=7)
    assert design.equals(again)  # same seed, same design, bit for bit
    assert not design.equals(point_set_design(space, scheme, 100, seed=8))


def test_a_latin_hypercube_puts_one_point_in_every_stratum_of_every_input():
    design = point_set_design(_space(), "lhs", 50, seed=1)
    for k in range(3):
        strata = np.floor((design[f"x{k}"].to_numpy() - k) / 2.0 * 50).astype(int)
        assert sorted(strata) == list(range(50))


def test_sobol_points_cover_the_box_better_than_random_rows_of_a_saltelli_design():
    """The reason for the point-set schemes: rows of a Saltelli block share all coordinates
    but one, so n random rows of it are less space-filling than n Sobol' points."""
    space = _space(6)
    n = 256
    saltelli = saltelli_design(space, 256, second_order=True, seed=3)
    rows = saltelli.sample(n=n, random_state=0)
    sobol = point_set_design(space, "sobol", n, seed=3)

    def discrepancy(table: pd.DataFrame) -> float:
        bounds = np.array(space.salib_problem()["bounds"])
        unit = (table[[f"x{k}" for k in range(6)]].to_numpy() - bounds[:, 0]) / 2.0
        return float(qmc.discrepancy(unit, method="CD"))

    assert discrepancy(sobol) < 0.5 * discrepancy(rows)


def test_design_runs_and_the_scheme_dispatch():
    assert design_runs("saltelli", 3, 8, True, None) == 64
    assert design_runs("saltelli", 3, 8, False, None) == 40
    assert design_runs("lhs", 3, 8, True, 33) == 33
    with pytest.raises(ValueError, match="needs its number of runs"):
        design_runs("sobol", 3, 8, True, None)
    assert design_runs("adaptive", 3, 8, True, 70) == 70  # the runs it made
    with pytest.raises(ValueError, match=r"unknown design scheme 'halton'.*'saltelli'"):
        design_runs("halton", 3, 8, True, 10)
    with pytest.raises(ValueError, match="at least 2 runs"):
        point_set_design(_space(), "sobol", 1, seed=0)
    assert len(study_design(_space(), "saltelli", 8, False, None, 1)) == 40
    assert len(study_design(_space(), "lhs", 8, False, 21, 1)) == 21
    info = design_metadata(_space(), 8, False, 1, None, "sobol", 48)
    assert info["scheme_name"] == "sobol" and info["runs"] == 48 and info["balanced"] is False
    assert design_metadata(_space(), 8, False, 1, None, "sobol", 64)["balanced"] is True


@pytest.mark.parametrize(
    ("design", "field", "allowed"),
    [
        ({"scheme": "halton"}, "models.pah.design.scheme",
         "'saltelli', 'sobol', 'lhs', 'adaptive'"),
        ({"scheme": "sobol", "runs": 1}, "models.pah.design.runs", "minimum"),
        ({"scheme": "sobol", "size": 10}, "models.pah.design", "size"),
    ],
)
def test_a_bad_design_block_is_rejected_naming_its_field(default_config, design, field, allowed):
    config = copy.deepcopy(default_config)
    config["models"]["pah"]["design"] = design
    with pytest.raises(ConfigError) as error:
        validate_config(config)
    assert f"config field {field}:" in str(error.value) and allowed in str(error.value)


@pytest.mark.parametrize(
    ("design", "expected"),
    [
        ({"scheme": "lhs"}, r"models\.pah\.design\.runs: a 'lhs' design needs its number"),
        ({"scheme": "saltelli", "runs": 100}, r"models\.pah\.design\.runs: a 'saltelli' design"),
        ({"scheme": "adaptive", "initial": 100, "batch": 50},
         r"models\.pah\.design\.budget: an 'adaptive' design needs budget"),
        ({"scheme": "adaptive", "initial": 100, "batch": 50, "budget": 60},
         r"models\.pah\.design\.budget: 60 runs is below models\.pah\.design\.initial"),
        ({"scheme": "adaptive", "initial": 100, "batch": 50, "budget": 200, "runs": 9},
         r"models\.pah\.design\.runs: an 'adaptive' design spends budget"),
        ({"scheme": "sobol", "runs": 100, "batch": 50},
         r"models\.pah\.design\.batch: only an 'adaptive' design takes batch"),
        ({"scheme": "sobol", "runs": 100, "success_power": 0.5},
         r"models\.pah\.design\.success_power: only an 'adaptive' design takes success_power"),
    ],
)
def test_runs_must_fit_the_scheme_before_any_job(default_config, design, expected):
    config = copy.deepcopy(default_config)
    config["models"]["pah"]["design"] = design
    with pytest.raises(ConfigError, match=expected):
        check_models(validate_config(config))


def test_a_bad_test_design_is_rejected_naming_its_field(default_config):
    config = copy.deepcopy(default_config)
    config["test_design"] = {"scheme": "saltelli"}
    with pytest.raises(ConfigError, match=r"config field test_design\.scheme: .*'sobol', 'lhs'"):
        validate_config(config)
    config = copy.deepcopy(default_config)
    config["models"]["liver"]["test_design"] = {"runs": 0}
    with pytest.raises(ConfigError, match=r"config field models\.liver\.test_design"):
        validate_config(config)


def test_the_settings_of_an_entry_carry_its_design_and_test_set(default_config):
    config = copy.deepcopy(default_config)
    config["models"]["pah"]["design"] = {"scheme": "sobol", "runs": 400}
    config["models"]["liver"]["test_design"] = {"runs": 500, "scheme": "lhs"}
    config["models"]["pah_pre"]["test_design"] = False
    default_runs = config["test_design"]["runs"]  # the default study's test sets
    config.pop("test_design")
    config = validate_config(config)
    pah = model_settings(config, "pah")
    assert (pah.design_scheme, pah.design_runs, pah.is_saltelli) == ("sobol", 400, False)
    assert pah.runs(10) == 400
    # built-in entries get the study's test set, by default as large as the held-out rows
    assert pah.test_design == {"scheme": "sobol", "runs": None}
    assert pah.test_runs(10, 0.2) == 80
    assert default_runs == 2048
    perfusion = model_settings(config, "perfusion")
    assert perfusion.is_saltelli and perfusion.test_runs(9, 0.2) == round(0.2 * 20 * 1024)
    assert model_settings(config, "liver").test_design == {"scheme": "lhs", "runs": 500}
    assert model_settings(config, "liver").test_runs(18, 0.2) == 500
    assert model_settings(config, "pah_pre").test_design is None
    assert model_settings(config, "pah_pre").test_runs(10, 0.2) == 0
    # the test set's seed is its own, apart from the design's and the entry's other seeds
    seeds = {pah.sampling_seed, pah.split_seed, pah.test_seed, perfusion.test_seed}
    assert len(seeds) == 4
    small = validate_config({"models": {"pah": {"base_samples": 2, "second_order": False}}})
    assert model_settings(small, "pah").test_runs(10, 0.2) == 64  # never fewer than 64


def test_a_user_entry_has_an_independent_test_set_only_when_it_asks(tmp_path):
    own = {"simulator": {"callable": "toy.py:run"}, "space_file": "space.yaml"}
    config = validate_config({"models": {"toy": own}})
    assert model_settings(config, "toy").test_design is None
    config = validate_config({"models": {"toy": {**own, "test_design": {"runs": 40}}},
                              "test_design": {"scheme": "lhs"}})
    assert model_settings(config, "toy").test_design == {"scheme": "lhs", "runs": 40}


def test_the_independent_test_rows_are_its_pool_and_too_few_is_an_error():
    table = pd.DataFrame({
        "sample_id": [3, 1, 0, 2, 4],
        "status": ["ok", "ok", "failed", "ok", "ok"],
        "physiological": [True, False, True, True, True],
        "y": [1.0, 2.0, 3.0, 4.0, 5.0],
    })  # fmt: skip
    rows = independent_test_rows(table, "physiological")
    assert list(rows["sample_id"]) == [2, 3, 4]
    assert list(independent_test_rows(table, "converged")["sample_id"]) == [1, 2, 3, 4]
    with pytest.raises(ValueError, match="only 1 usable samples in the independent test set"):
        independent_test_rows(table.iloc[:2], "physiological")


def test_the_sweep_scores_the_held_out_design_rows_beside_the_test_set(tmp_path):
    from metacirc.stages.assess_surrogates import TEST_SET_COLUMNS, test_set_comparison
    from metacirc.stages.fit_surrogates import SWEEP_COLUMNS, run_sweep

    space = _square()

    def table(n: int, seed: int, low: float = 0.0) -> pd.DataFrame:
        x = np.random.default_rng(seed).uniform(low, 1.0, (n, 2))
        return pd.DataFrame({"sample_id": np.arange(n), "x1": x[:, 0], "x2": x[:, 1],
                             "y": 1.0 + x[:, 0] + np.sin(4 * x[:, 1])})

    result = run_sweep(space, "pce", table(60, 1), table(40, 2), [30, 60], {"max_degree": 2},
                       lambda n: n, tmp_path / "pce", design_test=table(20, 3, low=0.5))
    assert list(result.design_metrics.columns) == SWEEP_COLUMNS
    assert list(result.design_metrics["n_train"]) == [30, 60]
    # a different test set gives different numbers: each set is scored on its own rows
    assert not np.allclose(result.metrics["q2"], result.design_metrics["q2"])
    assert run_sweep(space, "pce", table(60, 1), table(40, 2), [30], {"max_degree": 2},
                     lambda n: n, tmp_path / "pce2").design_metrics is None
    comparison = test_set_comparison({"independent": (result.metrics, 40),
                                      "design_rows": (result.design_metrics, 20)})
    assert list(comparison.columns) == TEST_SET_COLUMNS
    assert list(comparison["test_set"]) == ["design_rows", "independent"]
    assert (comparison["n_train"] == 60).all()
    independent = comparison.set_index("test_set").loc["independent"]
    assert independent["lowest_q2"] == pytest.approx(result.metrics["q2"].iloc[-1])


def test_without_a_saltelli_design_the_0d_sobol_indices_are_skipped_and_the_pce_stands():
    from metacirc.stages.sensitivity_analysis import agreement_table, sensitivity_study
    from metacirc.surrogates.registry import build_surrogate

    space = _square()
    design = point_set_design(space, "sobol", 128, seed=1)
    x = design[["x1", "x2"]].to_numpy()
    simulations = pd.DataFrame({"sample_id": design["sample_id"], "status": "ok",
                                "y": 2 * x[:, 0] + x[:, 1]})
    pce = build_surrogate("pce", space.sampled_inputs, ["y"]).fit(
        design[["x1", "x2"]], simulations[["y"]])
    gp = build_surrogate("gp", space.sampled_inputs, ["y"]).fit(
        design[["x1", "x2"]].iloc[:60], simulations[["y"]].iloc[:60])
    settings = {"nn_base_samples": 64, "bootstrap_resamples": 10, "conf_level": 0.95}
    result = sensitivity_study(space, design, simulations, False, {"gp": gp, "pce": pce}, None,
                               settings, seed=2, scheme="sobol")
    assert list(dict.fromkeys(result.table["source"])) == ["gp", "pce"]
    assert "skipped" in result.blocks["zero_d"] and "0d" not in result.seconds
    agreement = agreement_table(result.table)
    assert list(agreement["source"]) == ["gp"] and list(agreement["reference"]) == ["pce"]
    assert agreement["max_abs_difference"].iloc[0] < 0.1  # ST(x1) = 0.8 for both
