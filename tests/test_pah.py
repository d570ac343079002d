"""Model 2 (PAH with a Potts shunt): components, conservation, accuracy, patient, trends."""

from __future__ import annotations

import numba
import numpy as np
import pandas as pd
import pytest
from metacirc.filtering import runs_by_status
from metacirc.models import load_model, pah
from metacirc.models.base import NOT_CONVERGED, OK, STATUSES, TOO_STIFF
from metacirc.models.components import fibre
from metacirc.models.solver import PeriodicOptions, solve_periodic
from oracles import pah_reference_solution
from scipy.optimize import least_squares
from scipy.stats import qmc

#: The patient of the paper (Table patdata) and the measurement errors (relative).
PATIENT = {
    "aortic_diastolic_pressure": (53.0, 0.025),
    "mean_aortic_pressure": (69.0, 0.025),
    "aortic_systolic_pressure": (94.0, 0.025),
    "pa_diastolic_pressure": (67.0, 0.025),
    "mean_pa_pressure": (85.0, 0.025),
    "pa_systolic_pressure": (112.0, 0.025),
    "lv_stroke_volume": (51.0, 0.08),
    "rv_stroke_volume": (51.0, 0.08),
}

#: A stiff sample (strong, thin-walled ventricles, low valve resistance, slow heart): its
#: rate times step is above the limit at 600 steps per beat, below it at 1200.
STIFF = dict(ventricular_max_active_stress=250.0, outflow_valve_resistance=0.02,
             heart_rate=70.0, lv_wall_volume=50.0, lv_unloaded_volume=20.0)

#: Shared sarcomere constants of the yaml defaults, for the component tests.
SARCOMERE = dict(l_s0_um=1.9, e_a_per_um=20.0, a_l_per_um=2.0, l_c0_um=1.5, tau_r_s=0.075,
                 tau_d_s=0.15, l_d_um=-0.5)


@pytest.fixture(scope="module")
def post() -> pah.PahModel:
    return load_model("pah")


@pytest.fixture(scope="module")
def pre() -> pah.PahModel:
    return load_model("pah", variant="pre")


def design(model: pah.PahModel, n: int, seed: int, full: bool = False) -> pd.DataFrame:
    """``n`` Latin-hypercube points over the sampled inputs (or all inputs if ``full``)."""
    chosen = model.inputs if full else model.sampled_inputs
    low = np.array([p.low for p in chosen])
    high = np.array([p.high for p in chosen])
    unit = qmc.LatinHypercube(len(chosen), seed=seed).random(n)
    return pd.DataFrame(low + (high - low) * unit, columns=[p.name for p in chosen])


def full_values(model: pah.PahModel, table: pd.DataFrame) -> dict[str, np.ndarray]:
    values = {p.name: np.full(len(table), p.default) for p in model.inputs}
    values.update({c: table[c].to_numpy() for c in table.columns})
    return values


# ----------------------------------------------------------------------------- components


def test_fibre_stretch_is_one_at_unloaded_volume_and_grows_with_volume():
    assert fibre.fibre_stretch(28.0, 70.0, 28.0) == pytest.approx(1.0, abs=1e-15)
    assert fibre.fibre_stretch(60.0, 70.0, 28.0) > fibre.fibre_stretch(40.0, 70.0, 28.0) > 1.0


def test_passive_stress_is_smooth_through_unit_stretch():
    c1, c2, h = 0.3, 12.0, 1e-7
    assert fibre.passive_fibre_stress_kpa(1.0, c1, c2) == 0.0
    slope_above = (fibre.passive_fibre_stress_kpa(1.0 + h, c1, c2)) / h
    slope_below = -(fibre.passive_fibre_stress_kpa(1.0 - h, c1, c2)) / h
    assert slope_above == pytest.approx(c1 * c2, rel=1e-5)
    assert slope_below == pytest.approx(c1 * c2, rel=1e-8)
    assert fibre.passive_fibre_stress_kpa(1.2, c1, c2) == pytest.approx(c1 * (np.exp(2.4) - 1))


def test_active_stress_vanishes_outside_the_twitch_and_below_l_c0():
    args = dict(t0_kpa=160.0, e_a_per_um=20.0, a_l_per_um=2.0, l_c0_um=1.5, tau_r_s=0.075,
                tau_d_s=0.15, b_s_per_um=0.16, l_d_um=-0.5)
    assert fibre.active_fibre_stress_kpa(2.1, 2.05, 0.5, **args) == 0.0  # after t_max
    assert fibre.active_fibre_stress_kpa(2.1, 1.45, 0.1, **args) == 0.0  # l_c < l_c0
    peak = fibre.active_fibre_stress_kpa(2.1, 2.05, 0.15, **args)
    # Isometric (E_a (l_s - l_c) = 1): T0 tanh²(a_l (l_c - l_c0)) times the twitch.
    expected = 160.0 * np.tanh(2.0 * 0.55) ** 2 * fibre.twitch(0.15, 2.1, 0.075, 0.15, 0.16, -0.5)
    assert peak == pytest.approx(expected, rel=1e-12)
    assert 0.0 < fibre.twitch(0.15, 2.1, 0.075, 0.15, 0.16, -0.5) < 1.0


def test_cavity_pressure_follows_the_arts_relation():
    p = fibre.cavity_pressure_mmhg(50.0, 70.0, 30.0)
    assert p == pytest.approx(30.0 / 3.0 * np.log(1.0 + 70.0 / 50.0) * 7.50062, rel=1e-14)


def test_contractile_length_relaxes_to_isometric_offset():
    assert fibre.contractile_length_rate_um_per_s(2.0, 2.0 - 1.0 / 20.0, 20.0, 7.5) == (
        pytest.approx(0.0, abs=1e-12)
    )
    assert fibre.contractile_length_rate_um_per_s(2.0, 1.9, 20.0, 7.5) > 0.0


@pytest.mark.parametrize("t_act", [0.5, 0.12, 0.25])
def test_chamber_elastance_matches_finite_difference(t_act):
    """∂p/∂V analytic vs central difference: diastole, rise and decay of the twitch."""
    chamber = dict(v_wall_ml=70.0, v0_ml=28.0, t0_kpa=160.0, c1_kpa=0.3, c2=12.0,
                   b_s_per_um=0.14, **SARCOMERE)
    v, l_c, h = 55.0, 2.05, 1e-4

    def pressure(volume: float) -> float:
        return fibre.fibre_chamber(volume, l_c, t_act, **chamber, v0_um_per_s=7.5)[0]

    numeric = (pressure(v + h) - pressure(v - h)) / (2 * h)
    analytic = fibre.fibre_chamber_elastance(v, l_c, t_act, **chamber)
    assert analytic > 0.0
    assert analytic == pytest.approx(numeric, rel=1e-6)


# ----------------------------------------------------------------------------- the model


def test_parameter_set_is_full_and_marks_the_ten_metamodel_inputs(post):
    assert len(post.inputs) > 40
    sampled = [p.symbol for p in post.sampled_inputs]
    assert sampled == ["PVR", "SVR", "d_shunt", "k_shunt", "T_c", "V_RV0", "V_wRV", "V_wRA",
                       "r", "t_RV"]
    assert [o.name for o in post.outputs] == list(pah.OUTPUT_NAMES)
    assert all(o.physiological_range is not None for o in post.outputs)


def test_variants_and_unknown_variant():
    assert load_model("pah").variant == "post"
    assert load_model("pah", variant="pre").variant == "pre"
    with pytest.raises(ValueError, match="allowed variants"):
        load_model("pah", variant="during")


def test_blood_volume_is_conserved(post):
    values = full_values(post, design(post, 6, seed=11))
    solution = post.solve(values)
    start = solution.y0[:, pah.VOLUME_STATES].sum(axis=1)
    end = solution.state[:, pah.VOLUME_STATES].sum(axis=1)
    assert solution.converged.all()
    np.testing.assert_allclose(start, values["blood_volume"], rtol=1e-14)
    np.testing.assert_allclose(end, start, rtol=1e-12)
    # And within the final beat: the volume sum is the same at every step.
    one = PeriodicOptions(max_cycles=1, steps_per_cycle=800, acceleration_window=0)
    again = solve_periodic(pah.pah_rhs, pah.pah_observe, pah.N_OBSERVED, solution.state,
                           solution.params, solution.params[:, pah.PERIOD], one)
    np.testing.assert_allclose(again.state[:, pah.VOLUME_STATES].sum(axis=1), start,
                               rtol=1e-12)


def test_periodic_state_is_reached(post):
    """One more beat after the final one changes no output by more than the tolerance."""
    values = full_values(post, design(post, 6, seed=12))
    solution = post.solve(values)
    assert solution.converged.all()
    tolerance = post.solver_options.tolerance
    for steps in np.unique(solution.steps_per_cycle):
        rows = np.flatnonzero(solution.steps_per_cycle == steps)
        # From the start of the final beat: beat 1 repeats it, beat 2 is the next one (a
        # tolerance no beat meets makes the solver integrate both).
        two = PeriodicOptions(max_cycles=2, tolerance=1e-300, steps_per_cycle=int(steps),
                              acceleration_window=0)
        again = solve_periodic(pah.pah_rhs, pah.pah_observe, pah.N_OBSERVED,
                               solution.state[rows], solution.params[rows],
                               solution.params[rows, pah.PERIOD], two)
        assert (again.cycles == 2).all()
        before = pah.cycle_outputs(solution.observed[rows])
        after = pah.cycle_outputs(again.observed)
        for name in pah.OUTPUT_NAMES:
            scale = np.maximum(np.abs(before[name]), 1.0)
            assert np.all(np.abs(after[name] - before[name]) / scale < tolerance), name


@pytest.mark.parametrize("variant", ["post", "pre"])
def test_agrees_with_scipy_lsoda(variant):
    """Batched RK4 + extrapolation vs plain beat-by-beat LSODA (rtol 1e-8) to 1e-7.

    Within 0.5 % of each output; the mean shunt gradient, a difference of two pressures,
    within 0.5 % of the mean aortic pressure.
    """
    model = load_model("pah", variant=variant)
    table = design(model, 4, seed=21 if variant == "post" else 22)
    solution = model.solve(full_values(model, table))
    ours = pah.cycle_outputs(solution.observed)
    for i in range(len(table)):
        observed, _ = pah_reference_solution(solution.params[i], solution.y0[i])
        reference = pah.cycle_outputs(observed[None])
        for name in pah.OUTPUT_NAMES:
            ref = reference[name][0]
            scale = max(abs(ref), 1.0)
            if name == "mean_shunt_gradient":
                scale = reference["mean_aortic_pressure"][0]
            assert abs(ours[name][i] - ref) / scale < 5e-3, (i, name, ours[name][i], ref)


def test_batch_composition_does_not_change_results(post):
    """Same outputs bit for bit alone, in another order, in another batch, on one thread."""
    table = design(post, 8, seed=31, full=True)
    # A stiff sample (strong, thin-walled ventricles, low valve resistance, slow heart)
    # so that the per-sample step refinement is exercised too.
    stiff = {p.name: p.default for p in post.inputs} | STIFF
    table = pd.concat([table, pd.DataFrame([stiff])], ignore_index=True)
    whole = post.simulate(table)
    assert (whole["steps_per_cycle"] > 600).any()
    columns = [*pah.OUTPUT_NAMES, "steps_per_cycle", "cycles"]
    order = np.random.default_rng(0).permutation(len(table))
    shuffled = post.simulate(table.iloc[order].reset_index(drop=True))
    np.testing.assert_array_equal(shuffled[columns].to_numpy(),
                                  whole[columns].to_numpy()[order])
    for i in (0, 5, len(table) - 1):
        alone = post.simulate(table.iloc[[i]])
        np.testing.assert_array_equal(alone[columns].to_numpy()[0], whole[columns].to_numpy()[i])
    assert list(whole["status"]) == list(shuffled["status"].to_numpy()[np.argsort(order)])
    threads = numba.get_num_threads()
    numba.set_num_threads(1)
    try:
        one_thread = post.simulate(table)
    finally:
        numba.set_num_threads(threads)
    np.testing.assert_array_equal(one_thread[columns].to_numpy(), whole[columns].to_numpy())


def test_failed_samples_get_a_status_and_reason():
    model = load_model("pah", options={"solver": {"max_cycles": 2, "max_steps_per_cycle": 600}})
    result = model.simulate(design(model, 3, seed=41))
    assert (result["status"] == NOT_CONVERGED).all()
    assert result["reason"].str.contains("no periodic state after 2 beats").all()
    assert result[list(pah.OUTPUT_NAMES)].isna().all().all()


def test_a_sample_still_too_stiff_at_the_step_cap_gets_its_own_status(post):
    """Above the stiffness limit at max_steps_per_cycle: ``too_stiff``, not ``ok``, with
    the fastest time constant and the steps per beat it would need."""
    capped = load_model("pah", options={"solver": {"max_steps_per_cycle": 600}})
    defaults = {p.name: p.default for p in post.inputs}
    table = pd.DataFrame([defaults | STIFF, defaults])
    result = capped.simulate(table)
    assert list(result["status"]) == [TOO_STIFF, OK], result["reason"].tolist()
    assert result.loc[0, list(pah.OUTPUT_NAMES)].isna().all()
    step_s = 60.0 / STIFF["heart_rate"] / 600
    tau_ms = 1e3 * step_s / result.loc[0, "stiffness_step"]
    assert result.loc[0, "stiffness_step"] > capped.settings["solver"]["stiffness_limit"]
    assert f"time constant {tau_ms:.3g} ms" in result.loc[0, "reason"]
    assert "1200 steps per beat" in result.loc[0, "reason"]
    # With the shipped cap the same sample is refined and ok.
    refined = post.simulate(table.iloc[[0]])
    assert refined.loc[0, "status"] == OK and refined.loc[0, "steps_per_cycle"] == 1200
    assert TOO_STIFF in STATUSES


def test_filter_report_counts_every_status():
    counts = pd.DataFrame({"status": ["ok", "too_stiff", "odd"], "count": [7, 2, 1],
                           "fraction": [0.7, 0.2, 0.1]})
    table = runs_by_status(counts)
    assert list(table["status"]) == [*STATUSES, "odd"]
    by_status = table.set_index("status")
    assert by_status.loc["too_stiff", "count"] == 2 and by_status.loc[NOT_CONVERGED, "count"] == 0
    assert by_status["fraction"].sum() == pytest.approx(1.0)


# ----------------------------------------------------------------------------- flow balance


def test_no_shunt_balances_flows_to_1e4_on_random_samples(pre, post):
    """Qp:Qs is 1 within 1e-4 without a shunt, on samples over the whole design, and the
    final beat's mean flows balance within 1e-4 with one."""
    result = pre.simulate(design(pre, 40, seed=51))
    assert (result["status"] == OK).all()
    assert np.abs(result["qp_qs_ratio"] - 1.0).max() <= 1e-4
    # Without a shunt the volume-based imbalance is Qp:Qs - 1 (to the trapezoid's error).
    np.testing.assert_allclose(result["flow_imbalance"], result["qp_qs_ratio"] - 1.0,
                               rtol=0, atol=2e-6)
    shunted = post.simulate(design(post, 40, seed=52))
    assert (shunted["status"] == OK).all()
    assert np.abs(shunted["flow_imbalance"]).max() <= 1e-4


def test_flow_imbalance_is_the_beats_mean_flow_balance(post):
    """One beat far from the periodic state, finely sampled: the volume-based imbalance is
    (Q_p + Q_shunt - Q_s)/Q_s of the beat's mean flows."""
    params, y0 = pah.prepare_batch(full_values(post, design(post, 3, seed=53)))
    one = PeriodicOptions(max_cycles=1, steps_per_cycle=2400, samples_per_cycle=2400,
                          acceleration_window=0)
    beat = solve_periodic(pah.pah_rhs, pah.pah_observe, pah.N_OBSERVED, y0, params,
                          params[:, pah.PERIOD], one)
    imbalance = pah.flow_imbalance(beat.observed, params[:, pah.PERIOD])
    flows = pah.cycle_outputs(beat.observed)
    q_s = flows["systemic_flow_ml_s"]
    by_flows = (flows["pulmonary_flow_ml_s"] + flows["mean_shunt_flow_ml_s"] - q_s) / q_s
    assert np.all(np.abs(imbalance) > 1e-2)
    np.testing.assert_allclose(imbalance, by_flows, rtol=1e-3)


def test_flow_balance_continues_what_the_state_test_let_through():
    """At the old state tolerance (1e-3) some samples pass the state test with Qp:Qs off 1
    by more than 1e-4; the balance test continues those (and only those) to 1e-4."""
    loose = load_model("pah", variant="pre", options={"solver": {"tolerance": 1e-3}})
    values = full_values(loose, design(loose, 30, seed=54))
    no_test = {"solver": {"tolerance": 1e-3, "flow_balance_tolerance": None}}
    unchecked = load_model("pah", variant="pre", options=no_test).solve(values)
    checked = loose.solve(values)
    missed = np.abs(unchecked.imbalance) > 1e-4
    assert missed.any() and not missed.all()
    assert checked.balanced.all() and np.abs(checked.imbalance).max() <= 1e-4
    assert (checked.state_tolerance[missed] < 1e-3).all()
    assert (checked.state_tolerance[~missed] == 1e-3).all()
    assert (checked.cycles[missed] > unchecked.cycles[missed]).all()
    np.testing.assert_array_equal(checked.observed[~missed], unchecked.observed[~missed])
    # A continued sample's result does not depend on its batch either.
    rows = np.flatnonzero(missed)[::-1]
    alone = loose.solve({name: column[rows] for name, column in values.items()})
    np.testing.assert_array_equal(alone.observed, checked.observed[rows])
    np.testing.assert_array_equal(alone.cycles, checked.cycles[rows])


def test_unbalanced_flows_after_the_continuation_are_not_converged():
    strict = load_model("pah", variant="pre",
                        options={"solver": {"flow_balance_tolerance": 1e-14}})
    result = strict.simulate(design(strict, 2, seed=55))
    assert (result["status"] == NOT_CONVERGED).all(), result["reason"].tolist()
    assert result["reason"].str.contains("mean flows of the final beat do not balance").all()
    assert result["reason"].str.contains("flow_balance_tolerance 1e-14").all()
    assert result[list(pah.OUTPUT_NAMES)].isna().all().all()


# ----------------------------------------------------------------------------- shunt


def test_no_shunt_balances_flows_and_a_shunt_unloads_the_right_heart(pre, post):
    diameters = np.array([5.0, 6.5, 8.0, 10.0])
    table = pd.DataFrame({"shunt_diameter": diameters, "shunt_loss_coefficient": 3.0})
    before = pre.simulate(table.iloc[[0]])
    after = post.simulate(table)
    assert (before["status"] == OK).all() and (after["status"] == OK).all()
    assert before["qp_qs_ratio"].iloc[0] == pytest.approx(1.0, abs=1e-4)
    assert before["mean_shunt_flow_ml_s"].iloc[0] == 0.0
    assert (after["qp_qs_ratio"] < 0.95).all()
    assert (after["mean_shunt_flow_ml_s"] > 0).all()
    # A wider shunt: smaller PA-aorta gradient, less LV output, more RV output.
    assert np.all(np.diff(after["mean_shunt_gradient"]) < 0)
    assert np.all(np.diff(after["lv_stroke_volume"]) < 0)
    assert np.all(np.diff(after["rv_stroke_volume"]) > 0)
    assert np.all(np.diff(after["qp_qs_ratio"]) < 0)
    assert (after["lv_stroke_volume"] < before["lv_stroke_volume"].iloc[0]).all()
    assert (after["rv_stroke_volume"] > before["rv_stroke_volume"].iloc[0]).all()
    # PA and aortic pressures come close together (Pant et al. 2022).
    gap_before = before["mean_pa_pressure"].iloc[0] - before["mean_aortic_pressure"].iloc[0]
    gap_after = after["mean_pa_pressure"] - after["mean_aortic_pressure"]
    assert (gap_after < 0.4 * gap_before).all()


def test_shunt_origin_option(post):
    left = load_model("pah", options={"shunt_origin": "left_pa"})
    table = pd.DataFrame({"shunt_diameter": [8.0]})
    from_main = post.simulate(table)["mean_shunt_flow_ml_s"].iloc[0]
    from_left = left.simulate(table)["mean_shunt_flow_ml_s"].iloc[0]
    assert 0.0 < from_left < from_main  # downstream of Rp the PA end sees a lower pressure
    with pytest.raises(ValueError, match="shunt_origin"):
        load_model("pah", options={"shunt_origin": "aorta"})


def test_pre_intervention_model_reaches_the_patient():
    """Bounded least squares of the ten inputs brings the 0D model within the errors."""
    strict = load_model("pah", variant="pre",
                        options={"solver": {"tolerance": 1e-6, "max_cycles": 200}})
    inputs = strict.sampled_inputs
    low = np.array([p.low for p in inputs])
    high = np.array([p.high for p in inputs])
    names = [p.name for p in inputs]
    keys = list(PATIENT)
    target = np.array([PATIENT[k][0] for k in keys])
    error = np.array([PATIENT[k][1] for k in keys]) * target

    def residuals(unit: np.ndarray) -> np.ndarray:
        table = pd.DataFrame(low + (high - low) * np.atleast_2d(unit), columns=names)
        result = strict.simulate(table)
        assert (result["status"] == OK).all()
        return (result[keys].to_numpy() - target) / error

    def jacobian(unit: np.ndarray) -> np.ndarray:
        h = 1e-3
        sign = np.where(unit + h > 1.0, -1.0, 1.0)
        rows = np.vstack([unit, unit + h * np.diag(sign)])
        r = residuals(rows)
        return ((r[1:] - r[0]) / (h * sign[:, None])).T

    start = (np.array([p.default for p in inputs]) - low) / (high - low)
    fit = least_squares(lambda u: residuals(u)[0], start, jac=jacobian, bounds=(0.0, 1.0),
                        max_nfev=60)
    final = residuals(fit.x)[0]
    assert np.all(np.abs(final) <= 1.0), dict(zip(keys, final.round(3), strict=True))
    assert np.all((fit.x >= 0.0) & (fit.x <= 1.0))
