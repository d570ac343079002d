"""History matching (metacirc.analysis.history_matching) on toy models whose non-implausible
space is known in closed form, its settings, determinism and stopping rules; and the
posterior on its emulator (metacirc.analysis.history_matching_posterior)."""

import math

import numpy as np
import pandas as pd
import pytest
from metacirc.analysis.history_matching import (
    RULES,
    HistoryMatchingSettings,
    MatchingProblem,
    emulator_implausibility,
    fit_emulator,
    history_match,
    implausibility,
    nroy_mask,
    propose_wave,
    record_wave,
    rule_implausibility,
    select_spread,
    zero_d_shares,
)
from metacirc.analysis.history_matching_posterior import (
    emulator_posterior,
    half_widths,
    patient_problem,
    shunt_predictive,
)

#: small pools keep every test at a few seconds
FAST = {"pool_size": 4096, "candidates": 400}


def identity_problem(observed=(0.5, 0.5), sd=(0.05, 0.05)) -> MatchingProblem:
    return MatchingProblem(("a", "b"), np.zeros(2), np.ones(2), ("ya", "yb"),
                           np.array(observed), np.array(sd))


def identity_model(design: pd.DataFrame) -> pd.DataFrame:
    """f(x) = x: the NROY set of each output is an interval of its input."""
    return pd.DataFrame({"ya": design["a"].to_numpy(), "yb": design["b"].to_numpy(),
                         "status": "ok"})


def radius_problem() -> MatchingProblem:
    # f(x) = |x − c|², z = 0.04, σ = 0.005: NROY is the annulus 0.025 < f < 0.055
    return MatchingProblem(("a", "b"), np.zeros(2), np.ones(2), ("r2",), np.array([0.04]),
                           np.array([0.005]))


def radius_model(design: pd.DataFrame) -> pd.DataFrame:
    x = design[["a", "b"]].to_numpy()
    return pd.DataFrame({"r2": np.sum((x - 0.5) ** 2, axis=1), "status": "ok"})


# ----------------------------------------------------------------------------- formula, rules


def test_implausibility_is_the_standardised_distance():
    observed = np.array([10.0, 20.0])
    mean = np.array([[13.0, 20.0], [10.0, 12.0]])
    emulator_sd = np.array([[4.0, 0.0], [0.0, 1.0]])
    observation_sd = np.array([0.0 + 1.0, 2.0])
    discrepancy_sd = np.array([math.sqrt(11.0), 1.0])
    values = implausibility(observed, mean, emulator_sd, observation_sd, discrepancy_sd)
    # |z − μ| / sqrt(σ_obs² + σ_emu² + σ_disc²)
    expected = np.array([[3.0 / math.sqrt(1 + 16 + 11), 0.0],
                         [0.0, 8.0 / math.sqrt(4 + 1 + 1)]])
    np.testing.assert_allclose(values, expected)
    assert implausibility(observed, np.array([[np.nan, 20.0]]), 0.0, observation_sd)[0, 0] \
        == np.inf  # a failed run is implausible


def test_rules_take_the_largest_second_and_third_largest():
    values = np.array([[0.5, 4.0, 2.0, 3.5], [1.0, 1.0, 1.0, 1.0], [9.0, 0.1, 0.2, 2.9]])
    np.testing.assert_array_equal(rule_implausibility(values, "max"), [4.0, 1.0, 9.0])
    np.testing.assert_array_equal(rule_implausibility(values, "second_max"), [3.5, 1.0, 2.9])
    np.testing.assert_array_equal(rule_implausibility(values, "third_max"), [2.0, 1.0, 0.2])
    np.testing.assert_array_equal(nroy_mask(values, 3.0, "max"), [False, True, False])
    np.testing.assert_array_equal(nroy_mask(values, 3.0, "second_max"), [False, True, True])
    np.testing.assert_array_equal(nroy_mask(values, 3.0, "third_max"), [True, True, True])
    with pytest.raises(ValueError, match=r"history_matching\.rule.*needs at least 3"):
        rule_implausibility(values[:, :2], "third_max")
    with pytest.raises(ValueError, match=r"history_matching\.rule"):
        rule_implausibility(values, "median")


# ----------------------------------------------------------------------------- settings


@pytest.mark.parametrize("field, value, allowed", [
    ("runs_per_wave", 0, ">= 1"),
    ("runs_per_wave", 2.5, ">= 1"),
    ("initial_runs", 1, ">= 2"),
    ("max_waves", 0, ">= 1"),
    ("threshold", -1.0, "positive number"),
    ("threshold", [3.0, 0.0], "positive number"),
    ("threshold", [], "positive number"),
    ("rule", "median", "'max', 'second_max', 'third_max'"),
    ("rule", ["second_max", "mean"], "'max', 'second_max', 'third_max'"),
    ("discrepancy", -0.1, r"\[0, inf\)"),
    ("observation_sd_scale", 0, r"\(0, inf\)"),
    ("pool_size", 10, ">= 64"),
    ("candidates", 5, "runs_per_wave"),
    ("cloud_scale", 0.0, r"\(0, inf\)"),
    ("stop_ratio", -0.5, r"\[0, inf\)"),
    ("min_shrink", 1.0, r"\[0, 1\)"),
    ("selection", "lhs", "'kmeans', 'maximin', 'random'"),
    ("kernel", "rbf", "'shared', 'per_output'"),
    ("fit_points", 2, ">= 8"),
    ("seed", -1, ">= 0"),
    ("seed", True, ">= 0"),
])  # fmt: skip
def test_bad_settings_name_their_field_and_what_is_allowed(field, value, allowed):
    with pytest.raises(ValueError, match=rf"config field history_matching\.{field}: .*{allowed}"):
        HistoryMatchingSettings(**{field: value})


def test_settings_from_a_config_section():
    settings = HistoryMatchingSettings.from_dict({"runs_per_wave": 50, "rule": ["second_max",
                                                                                "max"],
                                                  "threshold": [3.5, 3]})
    assert settings.rule == ("second_max", "max") and settings.threshold == (3.5, 3.0)
    assert [settings.rule_of(w) for w in range(4)] == ["second_max", "second_max", "max", "max"]
    assert [settings.threshold_of(w) for w in range(4)] == [3.5, 3.5, 3.0, 3.0]
    assert settings.wave0_runs == 50
    assert HistoryMatchingSettings().threshold == 3.0
    with pytest.raises(ValueError, match=r"history_matching\.waves: unknown setting"):
        HistoryMatchingSettings.from_dict({"waves": 3})


def test_a_problem_checks_its_arrays():
    with pytest.raises(ValueError, match="observation_sd must be positive"):
        MatchingProblem(("a",), [0.0], [1.0], ("y",), [1.0], [0.0])
    with pytest.raises(ValueError, match="lower must be 2"):
        MatchingProblem(("a", "b"), [0.0], [1.0, 1.0], ("y",), [1.0], [1.0])
    with pytest.raises(ValueError, match="below its upper"):
        MatchingProblem(("a",), [1.0], [1.0], ("y",), [1.0], [1.0])
    problem = MatchingProblem.from_relative_errors(
        ["a"], [0.0], [2.0], {"y": {"value": -40.0, "relative_error": 0.05}}, scale=0.5)
    np.testing.assert_allclose(problem.observation_sd, [1.0])


# ----------------------------------------------------------------------------- analytic NROY


def test_linear_model_nroy_is_the_box_of_intervals():
    # f(x) = x, z = (0.5, 0.4), σ = 0.03: max rule NROY is [0.41, 0.59] x [0.31, 0.49]
    problem = identity_problem((0.5, 0.4), (0.03, 0.03))
    settings = HistoryMatchingSettings(runs_per_wave=20, initial_runs=16, max_waves=3,
                                       rule="max", stop_ratio=0.0, min_shrink=0.0, **FAST)
    result = history_match(identity_model, problem, settings)
    final = result.waves.iloc[-1]
    assert result.stop_reason == "max_waves" and len(result.runs) == 16 + 20 + 20
    assert final["nroy_share"] == pytest.approx(0.18 * 0.18, abs=0.003)
    points = result.final.nroy[["a", "b"]].to_numpy()
    half = 3 * 0.03 + 1e-3  # the emulator's tiny sd widens the interval a hair
    assert np.all(np.abs(points - [0.5, 0.4]) < half)
    # every run of the NROY waves is itself non-implausible on its outputs
    assert result.waves.loc[1:2, "nonimplausible_all_0d"].tolist() == [1.0, 1.0]
    assert final["sd_ratio"] < 0.05


def test_second_max_nroy_is_the_union_of_strips():
    # two outputs: the second-largest I is the smaller one, so NROY is either interval
    problem = identity_problem((0.5, 0.5), (0.05, 0.05))
    settings = HistoryMatchingSettings(runs_per_wave=20, initial_runs=16, max_waves=2,
                                       rule="second_max", stop_ratio=0.0, min_shrink=0.0,
                                       **FAST)
    result = history_match(identity_model, problem, settings)
    final = result.waves.iloc[-1]
    assert final["nroy_share"] == pytest.approx(0.3 + 0.3 - 0.09, abs=0.01)
    assert final["nroy_share_max"] == pytest.approx(0.09, abs=0.006)
    points = result.final.nroy[["a", "b"]].to_numpy()
    assert np.all(np.min(np.abs(points - 0.5), axis=1) < 0.15 + 1e-3)


def test_quadratic_model_nroy_is_the_annulus():
    # f = |x − c|² in 2-D: NROY {0.025 < f < 0.055} has area π(0.055 − 0.025)
    settings = HistoryMatchingSettings(runs_per_wave=20, initial_runs=20, max_waves=4,
                                       rule="max", stop_ratio=0.0, min_shrink=0.0, seed=3,
                                       **FAST)
    result = history_match(radius_model, radius_problem(), settings)
    final = result.waves.iloc[-1]
    assert final["nroy_share"] == pytest.approx(math.pi * 0.03, rel=0.05)
    points = result.final.nroy[["a", "b"]].to_numpy()
    radius2 = np.sum((points - 0.5) ** 2, axis=1)
    inside = (radius2 > 0.025 - 5e-4) & (radius2 < 0.055 + 5e-4)
    assert inside.mean() >= 0.99
    assert result.waves["nonimplausible_all_0d"].iloc[-2] >= 0.9
    # the design of each later wave lies inside the annulus, spread around it
    last = result.runs[result.runs["wave"] == 3][["a", "b"]].to_numpy()
    angle = np.arctan2(last[:, 1] - 0.5, last[:, 0] - 0.5)
    assert np.histogram(angle, bins=4, range=(-np.pi, np.pi))[0].min() >= 2


def test_cloud_sampling_fills_a_small_nroy():
    # NROY is 0.0324 of the box: 4096 reference points hold about 130 of the 400 candidates
    problem = identity_problem((0.5, 0.4), (0.03, 0.03))
    settings = HistoryMatchingSettings(runs_per_wave=10, initial_runs=16, max_waves=2,
                                       rule="max", **FAST)
    runs, _ = record_wave(None, proposal := propose_wave(None, problem, settings),
                          identity_model(proposal.design), problem, settings)
    wave1 = propose_wave(runs, problem, settings)
    assert wave1.summary["candidates"] == 400 and wave1.summary["cloud_points"] > 200
    cloud = wave1.nroy[wave1.nroy["source"] == "cloud"][["a", "b"]].to_numpy()
    assert np.all(np.abs(cloud - [0.5, 0.4]) < 0.09 + 1e-3)
    assert len(wave1.design) == 10


# ----------------------------------------------------------------------------- determinism


def test_the_same_runs_and_seed_give_the_same_design_bit_for_bit():
    problem = radius_problem()
    settings = HistoryMatchingSettings(runs_per_wave=15, initial_runs=20, max_waves=2,
                                       rule="max", **FAST)
    first = history_match(radius_model, problem, settings)
    second = history_match(radius_model, problem, settings)
    pd.testing.assert_frame_equal(first.runs, second.runs, check_exact=True)
    wave1 = first.runs[first.runs["wave"] == 1][["a", "b"]].to_numpy()
    assert wave1.tobytes() == second.runs[second.runs["wave"] == 1][["a", "b"]].to_numpy(
        ).tobytes()
    again = propose_wave(first.runs[first.runs["wave"] == 0], problem, settings)
    assert again.design[["a", "b"]].to_numpy().tobytes() == wave1.tobytes()
    other = propose_wave(first.runs[first.runs["wave"] == 0], problem,
                         HistoryMatchingSettings(**{**settings.__dict__, "seed": 1}))
    assert not np.array_equal(other.design[["a", "b"]].to_numpy(), wave1)


@pytest.mark.parametrize("selection", ["kmeans", "maximin", "random"])
def test_selection_picks_distinct_spread_rows(selection):
    rng = np.random.default_rng(0)
    points = rng.random((500, 2))
    picked = select_spread(points, 25, selection, np.random.default_rng(1),
                           existing=np.array([[0.5, 0.5]]))
    assert len(set(picked.tolist())) == 25
    chosen = points[picked]
    distance = np.sqrt(np.sum((chosen[:, None] - chosen[None]) ** 2, axis=2))
    nearest = np.min(distance + np.eye(25) * 9, axis=1)
    assert np.median(nearest) > (0.05 if selection == "random" else 0.1)
    np.testing.assert_array_equal(picked, select_spread(points, 25, selection,
                                                        np.random.default_rng(1),
                                                        existing=np.array([[0.5, 0.5]])))


# ----------------------------------------------------------------------------- stopping rules


def test_stops_when_the_emulator_spread_is_below_the_observation_error():
    # f(x) = x is emulated exactly: the first check after a wave inside NROY stops
    settings = HistoryMatchingSettings(runs_per_wave=10, initial_runs=16, max_waves=6,
                                       rule="max", stop_ratio=0.2, **FAST)
    result = history_match(identity_model, identity_problem(), settings)
    assert result.stop_reason == "emulator_converged"
    assert result.waves["wave"].tolist() == [0, 1, 2]
    assert result.waves.iloc[-1]["runs"] == 0
    assert result.waves.iloc[-1]["sd_ratio"] <= 0.2


def test_a_rule_schedule_runs_to_its_end_before_a_convergence_stop():
    settings = HistoryMatchingSettings(runs_per_wave=10, initial_runs=16, max_waves=6,
                                       rule=["second_max", "second_max", "max"],
                                       stop_ratio=0.2, **FAST)
    result = history_match(identity_model, identity_problem(), settings)
    assert result.stop_reason == "emulator_converged"
    assert result.waves["rule"].tolist() == ["second_max", "second_max", "second_max", "max",
                                             "max"]


def test_stops_when_nroy_stops_shrinking():
    settings = HistoryMatchingSettings(runs_per_wave=10, initial_runs=16, max_waves=6,
                                       rule="max", stop_ratio=0.0, min_shrink=0.2, **FAST)
    result = history_match(identity_model, identity_problem(), settings)
    assert result.stop_reason == "nroy_stable"
    shares = result.waves["nroy_share"].to_numpy()
    assert shares[-1] >= 0.8 * shares[-2]


def test_stops_at_max_waves_and_when_nothing_is_plausible():
    settings = HistoryMatchingSettings(runs_per_wave=5, initial_runs=8, max_waves=2,
                                       stop_ratio=0.0, min_shrink=0.0, rule="max", **FAST)
    result = history_match(identity_model, identity_problem(), settings)
    assert result.stop_reason == "max_waves" and len(result.runs) == 13
    assert result.waves["runs"].tolist() == [8, 5, 0]
    far = identity_problem((5.0, 5.0), (0.01, 0.01))  # outside what f can reach
    result = history_match(identity_model, far, settings)
    assert result.stop_reason == "nroy_empty" and len(result.runs) == 8
    assert result.waves.iloc[-1]["nroy_share"] == 0.0


# ----------------------------------------------------------------------------- failed runs


def test_failed_runs_count_as_runs_but_not_as_training_data():
    def flaky(design: pd.DataFrame) -> pd.DataFrame:
        table = identity_model(design)
        failed = design["a"].to_numpy() > 0.8
        table.loc[failed, ["ya", "yb"]] = np.nan
        table.loc[failed, "status"] = "not_converged"
        return table

    problem = identity_problem()
    settings = HistoryMatchingSettings(runs_per_wave=10, initial_runs=32, max_waves=2,
                                       rule="max", **FAST)
    result = history_match(flaky, problem, settings)
    wave0 = result.runs[result.runs["wave"] == 0]
    failed = int((wave0["status"] != "ok").sum())
    assert failed > 0 and result.waves.loc[0, "failed_runs"] == failed
    assert result.waves.loc[1, "runs_before"] == 32
    assert result.waves.loc[1, "training_runs"] == 32 - failed
    shares = zero_d_shares(np.array([[0.5, 0.5], [np.nan, np.nan]]), ["ok", "not_converged"],
                           problem, 3.0, "max")
    assert shares == {"nonimplausible_all": 0.5, "nonimplausible_rule": 0.5, "failed": 0.5}


def test_record_wave_checks_the_simulated_rows():
    problem = identity_problem()
    settings = HistoryMatchingSettings(runs_per_wave=5, initial_runs=8, **FAST)
    proposal = propose_wave(None, problem, settings)
    with pytest.raises(ValueError, match="8 runs but 7 simulated rows"):
        record_wave(None, proposal, identity_model(proposal.design).iloc[:7], problem, settings)
    with pytest.raises(ValueError, match="lack columns"):
        record_wave(None, proposal, identity_model(proposal.design).drop(columns="yb"),
                    problem, settings)


def test_emulator_spread_grows_away_from_the_runs_and_screening_is_exact():
    problem = radius_problem()
    rng = np.random.default_rng(0)
    x = 0.3 + 0.4 * rng.random((40, 2))  # runs in the middle only
    y = radius_model(pd.DataFrame(x, columns=["a", "b"]))[["r2"]].to_numpy()
    emulator = fit_emulator(x, y, problem)
    mean, sd = emulator.predict(np.array([[0.5, 0.5], [0.02, 0.98]]))
    assert sd[1, 0] > 10 * sd[0, 0]
    assert abs(mean[0, 0]) < 2e-3
    grid = rng.random((3000, 2))
    values, inside, _ = emulator_implausibility(emulator, grid, 3.0, "max")
    full_mean, full_sd = emulator.predict_unit(grid)
    exact = implausibility(problem.observed, full_mean, full_sd, problem.observation_sd)
    np.testing.assert_array_equal(inside, nroy_mask(exact, 3.0, "max"))
    assert np.all(values <= exact + 1e-12)


def test_per_output_kernels_match_the_model_too():
    problem = identity_problem((0.5, 0.4), (0.03, 0.03))
    settings = HistoryMatchingSettings(runs_per_wave=10, initial_runs=16, max_waves=2,
                                       rule="max", kernel="per_output", **FAST)
    result = history_match(identity_model, problem, settings)
    assert result.waves.iloc[-1]["nroy_share"] == pytest.approx(0.0324, abs=0.003)
    assert len(result.final.emulator.hyperparameters()) == 2


# ----------------------------------------------------------------------------- posterior


def test_posterior_on_the_emulator_recovers_the_gaussian():
    # f(x) = x, σ = 0.05: the posterior of each input is N(z, 0.05²) inside the box
    problem = identity_problem((0.5, 0.4), (0.05, 0.05))
    settings = HistoryMatchingSettings(runs_per_wave=10, initial_runs=16, max_waves=2,
                                       rule="max", **FAST)
    result = history_match(identity_model, problem, settings)
    found = emulator_posterior(result.final.emulator, problem.observation_sd,
                               {"walkers": 16, "steps": 1500, "burn_in": 300, "thin": 5},
                               seed=0, nroy=result.final.nroy[["a", "b"]].to_numpy())
    np.testing.assert_allclose(found.draws.mean().to_numpy(), [0.5, 0.4], atol=0.01)
    np.testing.assert_allclose(found.draws.std().to_numpy(), [0.05, 0.05], rtol=0.1)
    assert set(found.diagnostics["parameter"]) == {"a", "b"}
    assert (found.diagnostics["r_hat"] < 1.05).all()
    assert max(found.emulator_sd_ratio.values()) < 0.05


class _Space:
    name = "toy"

    class _P:
        def __init__(self, name, low, high):
            self.name, self.low, self.high = name, low, high

    sampled_inputs = (_P("r", 0.0, 1.0), _P("s", 1.0, 3.0), _P("shunt", 5.0, 10.0))
    outputs = (_P("p", 0, 0), _P("q", 0, 0))


def test_patient_problem_estimates_the_inputs_not_held_fixed():
    uq = {"measurements": {"p": {"value": 50.0, "relative_error": 0.1},
                           "q": {"value": -20.0, "relative_error": 0.05}},
          "fixed_inputs": {"shunt": 7.0}}
    problem, fixed = patient_problem(uq, _Space())
    assert problem.input_names == ("r", "s") and fixed == {"shunt": 7.0}
    np.testing.assert_allclose(problem.observation_sd, [5.0, 1.0])
    np.testing.assert_allclose(half_widths(uq, problem), [5.0, 1.0])
    with pytest.raises(ValueError, match=r"uq\.measurements\.x: not an output"):
        patient_problem({**uq, "measurements": {"x": {"value": 1, "relative_error": 0.1}}},
                        _Space())
    with pytest.raises(ValueError, match=r"uq\.fixed_inputs\.t: not a sampled input"):
        patient_problem({**uq, "fixed_inputs": {"t": 1.0}}, _Space())


class _Circulation:
    """Stroke volumes 50 + r (pre) and 40 + r, Qp:Qs 0.8 with a shunt of diameter 10."""

    def __init__(self, shunt: bool):
        self.shunt = shunt

    def simulate(self, inputs: pd.DataFrame) -> pd.DataFrame:
        assert (inputs["shunt"] == (10.0 if self.shunt else 7.0)).all()
        r = inputs["r"].to_numpy()
        status = np.where(r > 0.97, "not_converged", "ok")
        return pd.DataFrame({
            "qp_qs_ratio": np.full(len(r), 0.8 if self.shunt else 1.0),
            "lv_stroke_volume": (40.0 if self.shunt else 50.0) + r,
            "rv_stroke_volume": (60.0 if self.shunt else 50.0) + r,
            "status": status}, index=inputs.index)  # fmt: skip


def test_shunt_predictive_reuses_the_outcome_definitions():
    draws = pd.DataFrame({"r": np.linspace(0.0, 1.0, 101), "s": 2.0})
    found = shunt_predictive(draws, _Circulation(False), _Circulation(True), {"shunt": 7.0},
                             {"shunt": 10.0}, 21)
    assert len(found.samples) == 21 and found.samples["ok"].sum() == 20
    summary = found.summary.set_index("quantity")
    assert summary.loc["qp_qs_ratio", "median"] == pytest.approx(0.8)
    r = np.linspace(0.0, 0.95, 20)
    assert summary.loc["lv_output_change_percent", "median"] == pytest.approx(
        np.median(100 * ((40 + r) / (50 + r) - 1)))
    assert summary.loc["rv_output_change_percent", "samples"] == 20
    assert set(RULES) == {"max", "second_max", "third_max"}


def test_a_resumed_run_gives_the_runs_of_an_uninterrupted_one():
    problem = radius_problem()

    def settings(waves: int) -> HistoryMatchingSettings:
        return HistoryMatchingSettings(runs_per_wave=10, initial_runs=16, max_waves=waves,
                                       rule="max", stop_ratio=0.0, min_shrink=0.0, **FAST)

    first = history_match(radius_model, problem, settings(2))
    done = first.waves[first.waves["runs"] > 0]
    resumed = history_match(radius_model, problem, settings(3), runs=first.runs, history=done)
    fresh = history_match(radius_model, problem, settings(3))
    pd.testing.assert_frame_equal(resumed.runs, fresh.runs, check_exact=True)
    assert resumed.waves["wave"].tolist() == fresh.waves["wave"].tolist() == [0, 1, 2, 3]


def test_the_outputs_by_wave_figure_has_the_same_bytes_for_the_same_runs(tmp_path):
    from metacirc.plots.history_matching import plot_outputs_by_wave

    rng = np.random.default_rng(3)
    runs = pd.DataFrame({"wave": np.repeat([0, 1, 2], 20), "status": "ok",
                         "mean_pa_pressure": rng.normal(50.0, 5.0, 60),
                         "lv_stroke_volume": rng.normal(60.0, 8.0, 60)})  # fmt: skip
    runs.loc[5, "status"] = "failed"
    measurements = pd.DataFrame({"output": ["mean_pa_pressure", "lv_stroke_volume"],
                                 "value": [52.0, 58.0], "observation_sd": [2.0, 4.0]})
    figures = []
    for k in range(2):
        np.random.seed(k)  # noqa: NPY002 (numpy's global state, which seaborn drew from)
        np.random.uniform(size=k + 1)  # noqa: NPY002
        plot_outputs_by_wave(runs, measurements, 3.0, tmp_path / f"waves{k}.png")
        figures.append((tmp_path / f"waves{k}.png").read_bytes())
    assert figures[0] == figures[1]
