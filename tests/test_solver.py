"""The shared periodic solver, the cycle outputs and the components.

Solver: blood volume is conserved to round-off (plain and accelerated, and with a volume
calibration it changes by exactly the volume reported as added); a slow linear mode with a
known periodic solution is reached within the tolerance where a plain cycle-to-cycle test
stops far away; a volume calibration reaches its target mean; failing samples (non-finite,
cycle cap) are reported and not raised; results do not depend on the batch or threads; a
tabulated drive (the liver model's chamber elastances) gives the solution of the right-hand
side that computes it itself.

Components: the valve law's fast evaluation equals it to round-off; the distensible
conductance is the reciprocal of the distensible resistance.
"""

from __future__ import annotations

import math

import numba
import numpy as np
import pytest
from metacirc.models import cycle_outputs as co
from metacirc.models import liver
from metacirc.models.components.elastance import activation, chamber_pressure
from metacirc.models.components.valves import (
    VALVE_R_MAX,
    VALVE_R_MIN,
    valve_constants,
    valve_constants_at,
    valve_flow,
    valve_flow_from_constants,
)
from metacirc.models.components.vessels import (
    compliance_pressure,
    distensible_conductance,
    distensible_resistance,
    quadratic_resistance_flow,
    resistance_flow,
)
from metacirc.models.solver import (
    BalanceContinuation,
    Drive,
    MeanCalibration,
    PeriodicOptions,
    StepRefinement,
    model_function,
    solve_periodic,
    steps_for_time_constant,
)

# Toy model: two compartments of volume y0, y1 (mL) exchanging through a resistance
# R = p[0], driven by a volume-conserving sinusoidal pump of amplitude p[1] (mL/s), period
# p[2] (s). Compliances 1 mL/mmHg. The difference d = y0 - y1 obeys
# d' = -2 d / R + 2 A sin(ωt): a single mode of time constant R/2.


@model_function
def toy_rhs(t, y, p, dydt):
    exchange = (y[0] - y[1]) / p[0]
    pump = p[1] * math.sin(2.0 * math.pi * t / p[2])
    dydt[0] = -exchange + pump
    dydt[1] = exchange - pump


@model_function
def toy_observe(t, y, p, out):
    out[0] = y[0]
    out[1] = (y[0] - y[1]) / p[0]


@model_function
def exploding_rhs(t, y, p, dydt):
    dydt[0] = y[0] * y[0]
    dydt[1] = -y[0] * y[0]


def toy_periodic_difference(t: float, resistance: float, amplitude: float, period: float):
    """Exact periodic d(t) = y0 - y1 of the toy model."""
    k = 2.0 / resistance
    w = 2.0 * math.pi / period
    return 2.0 * amplitude * (k * math.sin(w * t) - w * math.cos(w * t)) / (k * k + w * w)


def toy_batch(resistances):
    resistances = np.asarray(resistances, dtype=float)
    n = len(resistances)
    y0 = np.column_stack([np.full(n, 30.0), np.full(n, 10.0)])
    params = np.column_stack([resistances, np.full(n, 5.0), np.ones(n)])
    return y0, params, np.ones(n)


def liver_batch(n: int, seed: int):
    """Valid random liver samples: values, parameter rows, initial states."""
    model = _liver_model()
    rng = np.random.default_rng(seed)
    values = {p.name: rng.uniform(p.low, p.high, 4 * n) for p in model.inputs}
    keep = np.flatnonzero(liver.constraint_reasons(values, 0.05) == "")[:n]
    values = {k: v[keep] for k, v in values.items()}
    res = liver.target_resistances(values, 0.05)
    params = liver.build_parameters(values, model.settings, res["liver"], res)
    return values, params, liver.initial_state(values, params), model


_MODEL = {}


def _liver_model():
    if "liver" not in _MODEL:
        from metacirc.models import load_model

        _MODEL["liver"] = load_model("liver")
    return _MODEL["liver"]


def test_blood_volume_is_conserved_to_round_off():
    _, params, y0, _ = liver_batch(6, seed=11)
    for window in (0, 6):
        options = PeriodicOptions(max_cycles=12, tolerance=1e-12, acceleration_window=window,
                                  steps_per_cycle=400)
        sol = solve_periodic(liver.liver_rhs, liver.liver_observe, liver.N_OBSERVED, y0, params,
                             params[:, liver.P_PERIOD], options)
        assert sol.finite.all() and (sol.cycles >= 8).all()
        np.testing.assert_allclose(sol.state.sum(axis=1), y0.sum(axis=1), rtol=1e-9, atol=0)


def test_calibration_adds_exactly_the_reported_volume_and_meets_its_target():
    values, params, y0, model = liver_batch(6, seed=12)
    calibration = liver.calibration_for(values, params, model.settings)
    sol = solve_periodic(liver.liver_rhs, liver.liver_observe, liver.N_OBSERVED, y0, params,
                         params[:, liver.P_PERIOD], model.solver_options, calibration,
                         state_floor=liver.state_floor())
    assert sol.converged.all() and sol.calibrated.all()
    volumes = liver.VOLUME_STATES
    np.testing.assert_allclose(sol.state[:, volumes].sum(axis=1) - y0[:, volumes].sum(axis=1),
                               sol.added_volume_ml, rtol=1e-9,
                               atol=1e-9 * y0[:, volumes].sum(axis=1).max())
    # Two channels: the cardiac output (blood volume) and the vena cava pressure (the
    # intrathoracic pressure, moved by exactly the accumulated second step).
    assert calibration.channel == (liver.O_Q_ARTERIAL, liver.O_P_VC)
    for k, channel in enumerate(calibration.channel):
        achieved = co.cycle_mean(sol.observed, channel)
        np.testing.assert_allclose(achieved, calibration.target[:, k], rtol=calibration.tolerance)
    np.testing.assert_allclose(sol.state[:, liver.TH] - y0[:, liver.TH],
                               sol.calibration_steps[:, 1], rtol=1e-9, atol=1e-12)


def test_slow_mode_reaches_the_exact_periodic_state_where_a_plain_test_stops_early():
    # Time constant R/2 = 25 beats: contraction 0.96 per beat.
    y0, params, period = toy_batch([50.0])
    exact = toy_periodic_difference(0.0, 50.0, 5.0, 1.0)
    tol = 1e-3
    accelerated = solve_periodic(toy_rhs, toy_observe, 2, y0, params, period,
                                 PeriodicOptions(tolerance=tol, max_cycles=60))
    plain = solve_periodic(toy_rhs, toy_observe, 2, y0, params, period,
                           PeriodicOptions(tolerance=tol, max_cycles=400, acceleration_window=0))
    assert accelerated.converged[0] and plain.converged[0]
    scale = abs(accelerated.state[0, 0])
    error_accelerated = abs(accelerated.state[0, 0] - accelerated.state[0, 1] - exact) / scale
    error_plain = abs(plain.state[0, 0] - plain.state[0, 1] - exact) / scale
    assert error_accelerated < tol
    assert error_plain > 10 * tol  # the last change is small, the distance is not
    assert accelerated.cycles[0] < 15


def test_calibration_of_a_mean_on_the_toy_model():
    # Mean of y0 over the beat equals half the total volume: calibrate it to 42 mL.
    y0, params, period = toy_batch([0.5, 3.0])
    calibration = MeanCalibration(channel=0, target=np.array([42.0, 42.0]),
                                  direction=np.full((2, 2), 0.5), slope=np.array([0.3, 0.3]),
                                  tolerance=1e-6)
    sol = solve_periodic(toy_rhs, toy_observe, 2, y0, params, period,
                         PeriodicOptions(tolerance=1e-8), calibration)
    assert sol.converged.all()
    np.testing.assert_allclose(co.cycle_mean(sol.observed, 0), 42.0, rtol=1e-6)
    np.testing.assert_allclose(sol.added_volume_ml, 84.0 - 40.0, rtol=1e-6)


def test_failures_are_reported_not_raised():
    y0, params, period = toy_batch([1.0, 1.0])
    y0[1] = [1e3, 0.0]
    sol = solve_periodic(exploding_rhs, toy_observe, 2, y0, params, period)
    assert not sol.finite[1] and not sol.converged[1]
    capped = solve_periodic(toy_rhs, toy_observe, 2, *toy_batch([200.0]),
                            PeriodicOptions(max_cycles=3, acceleration_window=0))
    assert capped.cycles[0] == 3 and not capped.converged[0] and capped.finite[0]


def test_a_tabulated_drive_gives_the_solution_of_the_direct_right_hand_side():
    values, params, y0, model = liver_batch(5, seed=14)
    calibration = liver.calibration_for(values, params, model.settings)
    steps = model.steps_per_cycle(params)
    common = (liver.N_OBSERVED, y0, params, params[:, liver.P_PERIOD], model.solver_options,
              calibration, steps, liver.state_floor())
    direct = solve_periodic(liver.liver_rhs, liver.liver_observe, *common)
    driven = solve_periodic(liver.liver_rhs_driven, liver.liver_observe_driven, *common,
                            drive=liver.DRIVE)
    assert direct.converged.all() and driven.converged.all()
    np.testing.assert_array_equal(driven.cycles, direct.cycles)
    np.testing.assert_allclose(driven.state, direct.state, rtol=1e-10)
    scale = np.abs(direct.observed).max(axis=1, keepdims=True)
    np.testing.assert_allclose(driven.observed, direct.observed, rtol=0, atol=1e-10 * scale.max())
    # The drive is written into each sample's own copy of its row, not into the caller's.
    assert np.isnan(params[:, liver.P_ELASTANCE:]).all()


def test_results_do_not_depend_on_batch_position_or_threads():
    _, params, y0, model = liver_batch(7, seed=13)
    options = model.solver_options
    for functions, drive in (((liver.liver_rhs, liver.liver_observe), None),
                             ((liver.liver_rhs_driven, liver.liver_observe_driven), liver.DRIVE)):
        _check_independence(functions, drive, params, y0, options)


def _check_independence(functions, drive, params, y0, options):
    """Batch order, batch size and thread count leave every result bit for bit alone."""

    def run(rows):
        return solve_periodic(*functions, liver.N_OBSERVED, y0[rows], params[rows],
                              params[rows, liver.P_PERIOD], options, drive=drive)

    rows = np.arange(len(y0))
    full = run(rows)
    flipped = run(rows[::-1])
    threads = numba.get_num_threads()
    numba.set_num_threads(1)
    try:
        single = [run(np.array([k])) for k in (0, 3, 6)]
    finally:
        numba.set_num_threads(threads)
    for field in ("state", "observed", "cycles", "residual"):
        np.testing.assert_array_equal(getattr(flipped, field)[::-1], getattr(full, field))
        for k, alone in zip((0, 3, 6), single, strict=True):
            np.testing.assert_array_equal(getattr(alone, field)[0], getattr(full, field)[k])


def test_bad_arguments_are_errors():
    y0, params, period = toy_batch([1.0])
    with pytest.raises(TypeError, match="model_function"):
        solve_periodic(lambda t, y, p, d: None, toy_observe, 2, y0, params, period)
    with pytest.raises(ValueError, match="multiple"):
        PeriodicOptions(steps_per_cycle=300, samples_per_cycle=200)
    with pytest.raises(ValueError, match=r"StepRefinement: solver\.stiffness_limit = 0\.0"):
        StepRefinement(0, 0.0, 600)
    with pytest.raises(ValueError, match=r"BalanceContinuation: solver\.flow_balance_tolerance"):
        BalanceContinuation(lambda observed, period: period, -1e-4)
    with pytest.raises(ValueError, match="batch sizes"):
        solve_periodic(toy_rhs, toy_observe, 2, y0, params, np.ones(2))
    with pytest.raises(ValueError, match="multiples"):
        solve_periodic(toy_rhs, toy_observe, 2, y0, params, period,
                       steps_per_cycle=np.array([250]))
    with pytest.raises(ValueError, match="drive's slots"):
        solve_periodic(toy_rhs, toy_observe, 2, y0, params, period,
                       drive=Drive(liver.liver_drive, 2, 4))
    with pytest.raises(TypeError, match="drive_function"):
        solve_periodic(toy_rhs, toy_observe, 2, y0, params, period,
                       drive=Drive(lambda t, p, out: None, 0, 1))


def test_steps_follow_the_fastest_time_constant():
    options = PeriodicOptions(steps_per_cycle=400, samples_per_cycle=200)
    steps = steps_for_time_constant(np.array([1.0, 1.0, 1.0]), np.array([0.1, 1e-4, 0.0]),
                                    options, max_steps=20_000)
    assert list(steps) == [400, 5000, 20_000]


def test_cycle_outputs_on_known_signals():
    s = 200
    t = np.linspace(0.0, 1.0, s + 1)
    volume = 100.0 + 40.0 * np.cos(2 * np.pi * t)  # EDV 140 at t = 0, ESV 60
    atrium = 30.0 + 10.0 * np.sin(2 * np.pi * t)
    flow = 80.0 + 50.0 * np.sin(2 * np.pi * t)
    observed = np.stack([volume, atrium, flow], axis=-1)[None]
    np.testing.assert_allclose(co.cycle_mean(observed, 2), 80.0, rtol=1e-12)
    assert co.cycle_max(observed, 0)[0] == 140.0 and co.cycle_min(observed, 0)[0] == 60.0
    np.testing.assert_allclose(co.stroke_volume(observed, 0), 80.0)
    np.testing.assert_allclose(co.ejection_fraction(observed, 0), 80.0 / 140.0)
    np.testing.assert_allclose(co.cardiac_output_l_min(observed, 2), 4.8)
    np.testing.assert_allclose(co.value_at_maximum_of(observed, 1, 0), 30.0)
    np.testing.assert_allclose(co.value_at_phase(observed, 1, 0.25), 40.0)
    np.testing.assert_allclose(co.value_at_phase(observed, 1, np.array([0.0])), 30.0)
    np.testing.assert_allclose(co.value_at_phase(observed, 0, 1.0 / 400), 100 + 40 * (
        1 + math.cos(2 * math.pi / 200)) / 2)  # halfway between two grid points
    with pytest.raises(ValueError, match="channel"):
        co.cycle_mean(observed, 3)


def test_components():
    # Quadratic resistance: the closed form inverts dP = R Q + K Q|Q|, both directions.
    for dp in (-40.0, -1e-6, 0.0, 3.0, 80.0):
        q = quadratic_resistance_flow(dp, 0.0, 0.2, 0.05)
        assert math.isclose(0.2 * q + 0.05 * q * abs(q), dp, rel_tol=1e-12, abs_tol=1e-15)
    assert quadratic_resistance_flow(10.0, 4.0, 2.0, 0.0) == resistance_flow(10.0, 4.0, 2.0)
    assert compliance_pressure(130.0, 1.5, 10.0) == pytest.approx(80.0)
    assert distensible_resistance(12.0, 0.3, 12.0, 50.0, 4.0) == pytest.approx(0.3)
    assert distensible_resistance(14.0, 0.3, 12.0, 50.0, 4.0) < 0.3
    for pressure in (-20.0, 5.0, 12.0, 14.0, 40.0):  # -20: collapsed to 1 % of V_ref
        assert distensible_conductance(pressure, 1.0 / 0.3, 12.0, 50.0, 4.0) == pytest.approx(
            1.0 / distensible_resistance(pressure, 0.3, 12.0, 50.0, 4.0), rel=1e-14)
    assert distensible_conductance(30.0, 2.5, 12.0, 1.0, 0.0) == 2.5
    # Valve: open forward with r_min, closed backward with r_max.
    lo, hi = math.log10(VALVE_R_MIN), math.log10(VALVE_R_MAX)
    assert valve_flow(10.0, 0.0, lo, hi, 200.0) == pytest.approx(10.0 / VALVE_R_MIN, rel=3e-3)
    assert valve_flow(0.0, 10.0, lo, hi, 200.0) == pytest.approx(-10.0 / VALVE_R_MAX, rel=3e-3)
    # Fast valve evaluation: the same law to round-off, either side of its switch, for the
    # default valve and one with other resistances and steepness.
    pressures = np.concatenate([np.linspace(-100.0, 100.0, 4001),
                                np.geomspace(1e-7, 100.0, 400), -np.geomspace(1e-7, 100.0, 400)])
    for r_min, r_max, steepness in ((VALVE_R_MIN, VALVE_R_MAX, 200.0), (0.003, 1e6, 20.0)):
        lo, hi = math.log10(r_min), math.log10(r_max)
        constants = valve_constants_at(valve_constants(lo, hi, steepness), 0)
        fast = np.array([valve_flow_from_constants(dp, 0.0, constants) for dp in pressures])
        law = np.array([valve_flow(dp, 0.0, lo, hi, steepness) for dp in pressures])
        np.testing.assert_allclose(fast, law, rtol=1e-13, atol=0)
    # Activation: 0 before onset, 1 at the end of contraction, continuous, periodic.
    period, onset, tc, tr = 0.8, 0.64, 0.136, 0.136
    assert activation(0.3, period, onset, tc, tr) == 0.0
    assert activation(onset + tc, period, onset, tc, tr) == pytest.approx(1.0)
    assert activation(onset + tc + 1e-9, period, onset, tc, tr) == pytest.approx(1.0)
    assert activation(0.05 + period, period, onset, tc, tr) == pytest.approx(
        activation(0.05, period, onset, tc, tr))
    assert 0.0 < activation(0.05, period, onset, tc, tr) < 1.0  # relaxation wraps the beat
    assert chamber_pressure(105.0, 2.75, 0.08, 1.0, 5.0) == pytest.approx(283.0)
