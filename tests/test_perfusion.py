"""Model 3 (contrast-agent transport, organ perfusion): physics, numerics and interface."""

from __future__ import annotations

import itertools

import numba
import numpy as np
import pandas as pd
import pytest
from metacirc.models import MODEL_CONFIG_DIR, load_model
from metacirc.models.perfusion import circulation, stenosis_coefficient
from metacirc.models.transport import half_sine_cumulative_flow, pulsatile_compartment
from metacirc.parameters import ParameterSpaceError, load_parameter_space
from scipy import signal, stats
from scipy.integrate import solve_ivp

INPUTS = [
    "stenosis_area_reduction",
    "cardiac_output",
    "mean_arterial_pressure",
    "elimination_rate",
    "organ_flow_fraction",
    "body_weight",
    "specific_blood_volume",
    "heart_rate",
    "recirculation_time",
]


@pytest.fixture(scope="module")
def model():
    return load_model("perfusion")


def random_inputs(model, n: int, seed: int) -> pd.DataFrame:
    rng = np.random.default_rng(seed)
    return pd.DataFrame({p.name: rng.uniform(p.low, p.high, n) for p in model.inputs})


def defaults(model, n: int = 1, **changes: float) -> pd.DataFrame:
    row = {**model.space.defaults(), **changes}
    return pd.DataFrame([row] * n)


def signals(table: pd.DataFrame) -> np.ndarray:
    return table[[f"concentration_{k:03d}" for k in range(200)]].to_numpy()


# --- parameter space -------------------------------------------------------------------


def test_parameter_space_file_loads_with_defaults_inside_bounds():
    space = load_parameter_space(MODEL_CONFIG_DIR / "perfusion.yaml")
    assert space.name == "perfusion"
    assert space.input_names == INPUTS
    for p in space.inputs:
        assert p.low <= p.default <= p.high, p.name
        assert p.unit and p.description and p.symbol
    bounds = {p.name: (p.low, p.high) for p in space.inputs}
    assert bounds["stenosis_area_reduction"] == (0.0, 0.9)
    assert bounds["cardiac_output"] == (3.0, 7.0)
    assert bounds["recirculation_time"] == (10.0, 40.0)
    scalars = {o.name: o for o in space.scalar_outputs}
    assert set(scalars) == {"peak_time", "peak_concentration", "area_under_curve", "organ_flow"}
    assert all(o.physiological_range is not None for o in scalars.values())


def test_output_columns_and_sample_times(model):
    table = model.simulate(defaults(model))
    expected = [f"concentration_{k:03d}" for k in range(200)]
    assert model.space.output_columns[:200] == expected
    assert list(table.columns[:200]) == expected
    assert {"status", "reason"} <= set(table.columns)
    assert table["status"].iloc[0] == "ok"
    np.testing.assert_allclose(model.sample_times_s, np.linspace(0.0, 120.0, 200), atol=1e-12)


def test_corners_and_interior_pass_the_physiological_filter(model):
    """Healthy and diseased extremes alike: all 512 corners of the input box and random
    interior points simulate ok, and their features lie inside the configured ranges."""
    corners = np.array(list(itertools.product(*[(p.low, p.high) for p in model.inputs])))
    table = pd.concat(
        [pd.DataFrame(corners, columns=INPUTS), random_inputs(model, 64, seed=3)],
        ignore_index=True,
    )
    result = model.simulate(table)
    assert (result["status"] == "ok").all()
    for o in model.space.scalar_outputs:
        low, high = o.physiological_range
        assert result[o.name].between(low, high).all(), o.name


# --- numerics against independent references --------------------------------------------


def hat_weights(mean_s: float, dispersion: float, alpha: float, dt: float, n: int) -> np.ndarray:
    """Discrete convolution weights of a gamma propagator times ``e^{-αt}``, exact for a
    piecewise-linear signal on the grid ``k·dt`` (integrals of the pdf against hat
    functions, from the gamma CDFs)."""
    shape = 1.0 / dispersion
    theta = mean_s * dispersion / (1.0 + alpha * mean_s * dispersion)
    gain = (1.0 + alpha * mean_s * dispersion) ** (-shape)
    edges = np.arange(n + 1) * dt
    mass = np.diff(stats.gamma.cdf(edges, shape, scale=theta))
    first_moment = np.diff(stats.gamma.cdf(edges, shape + 1, scale=theta)) * shape * theta
    upper = first_moment / dt - np.arange(n) * mass
    weights = np.zeros(n + 1)
    weights[:-1] += mass - upper
    weights[1:] += upper
    return gain * weights[:n]


def reference_signal(model, row: dict[str, float], dt: float = 0.01) -> np.ndarray:
    """Organ concentration by an explicit time-domain sum over passes (steady organ flow)."""
    st = model.settings
    values = {p.name: np.array([row.get(p.name, p.default)]) for p in model.inputs}
    flows = circulation(values, st)
    alpha = values["elimination_rate"][0]
    n = round((st.window_end_s + 5.0) / dt) + 1
    t = np.arange(n) * dt
    # the box averaged against the hat of each grid point (half a hat at t = 0 and t_b)
    box = np.clip((st.bolus_duration_s - t) / dt + 0.5, 0, 1) * np.clip(t / dt + 0.5, 0, 1)
    injected = 1000.0 * st.dose_mg / (flows.cardiac_output_ml_s[0] * st.bolus_duration_s) * box
    heart_lung = hat_weights(flows.heart_lung_transit_s[0], st.heart_lung_dispersion, alpha, dt, n)
    body = (
        flows.organ_share[0] * hat_weights(flows.organ_transit_s[0], 1.0, alpha, dt, n)
        + flows.fast_share[0]
        * hat_weights(flows.fast_transit_s[0], st.fast_pathway_dispersion, alpha, dt, n)
        + flows.slow_share[0]
        * hat_weights(flows.slow_transit_s[0], st.slow_pathway_dispersion, alpha, dt, n)
    )
    loop = signal.fftconvolve(heart_lung, body)[:n]
    this_pass = signal.fftconvolve(injected, heart_lung)[:n]
    arterial = this_pass.copy()
    while np.abs(this_pass).max() > 1e-12 * arterial.max():
        this_pass = signal.fftconvolve(this_pass, loop)[:n]
        arterial += this_pass
    organ = signal.fftconvolve(arterial, hat_weights(flows.organ_transit_s[0], 1.0, alpha, dt, n))
    return np.interp(model.sample_times_s, t, organ[:n])


def test_signal_matches_time_domain_sum_over_passes():
    """Damped-FFT inversion of the closed-form recirculation equals a direct convolution
    over passes to 1e-4 of the peak (observed about 1e-6), from healthy to extreme corners."""
    steady = load_model("perfusion", options={"organ_flow_pulsatility": 0.0})
    rows = [
        {},
        {
            "cardiac_output": 7.0,
            "body_weight": 50.0,
            "specific_blood_volume": 60.0,
            "recirculation_time": 40.0,
            "organ_flow_fraction": 0.1,
        },
        {
            "cardiac_output": 3.0,
            "body_weight": 100.0,
            "specific_blood_volume": 80.0,
            "recirculation_time": 10.0,
            "stenosis_area_reduction": 0.9,
            "organ_flow_fraction": 0.1,
            "elimination_rate": 0.005,
        },
    ]
    rows += random_inputs(steady, 3, seed=11).to_dict("records")
    for row in rows:
        table = steady.simulate(pd.DataFrame([{**steady.space.defaults(), **row}]))
        got = signals(table)[0]
        expected = reference_signal(steady, row)
        assert np.abs(got - expected).max() < 1e-4 * expected.max(), row


def test_pulsatile_compartment_matches_adaptive_solver():
    """The exact flow-time integrator against solve_ivp on V dc/dt = Q(t)(c_in − c) − αVc."""
    volume_ml, mean_flow, period, systole, pulsatility, alpha = 25.0, 4.0, 0.8, 0.35, 1.0, 0.004

    def inflow(t):
        return 10.0 * (t / 8.0) ** 3 * np.exp(-t / 4.0)

    def flow(t):
        r = t % period
        g = (
            np.pi / (2 * systole) * np.sin(np.pi * r / (systole * period))
            if r < systole * period
            else 0.0
        )
        return mean_flow * (1 - pulsatility + pulsatility * g)

    times = np.linspace(0.0, 60.0, 6001)
    cumulative = half_sine_cumulative_flow(times, mean_flow, period, systole, pulsatility)
    got = pulsatile_compartment(times, inflow(times), cumulative, volume_ml, alpha)
    solution = solve_ivp(
        lambda t, c: flow(t) / volume_ml * (inflow(t) - c) - alpha * c,
        (0.0, 60.0),
        [0.0],
        t_eval=times,
        rtol=1e-10,
        atol=1e-12,
        max_step=0.005,
    )
    np.testing.assert_allclose(got, solution.y[0], atol=2e-6 * solution.y[0].max())
    # the cumulative flow has the prescribed mean over whole beats
    beats = np.array([0.0, 10 * period])
    delivered = half_sine_cumulative_flow(beats, mean_flow, period, systole, pulsatility)
    assert delivered[1] == pytest.approx(mean_flow * 10 * period, rel=1e-12)


def test_mixed_plateau_is_dose_over_blood_volume_less_elimination():
    """Late organ concentration = (dose/V_b)·e^{-αt}·(e^{α t_b} − 1)/(α t_b).

    At t = 1200 s every loop in the input space is mixed (slowest mixing time about 200 s,
    residual below 1e-9) and the damped FFT is accurate to about 1e-10 there, so 1e-7 is a
    tolerance that a wrong volume, flow share or elimination (any error of 1e-7 or more in
    the loop's mass balance) would break.
    """
    long = load_model("perfusion", options={"window_end_s": 1200.0, "transform_period_s": 4800.0})
    st = long.settings
    table = random_inputs(long, 24, seed=5)
    table.loc[0] = long.space.defaults()
    table.loc[1, ["cardiac_output", "body_weight", "specific_blood_volume"]] = [3.0, 100.0, 80.0]
    result = long.simulate(table)
    assert (result["status"] == "ok").all()
    alpha = table["elimination_rate"].to_numpy()
    t_end = long.sample_times_s[-1]
    plateau = (
        1000.0
        * st.dose_mg
        / (table["body_weight"] * table["specific_blood_volume"]).to_numpy()
        * np.exp(-alpha * t_end)
        * np.expm1(alpha * st.bolus_duration_s)
        / (alpha * st.bolus_duration_s)
    )
    np.testing.assert_allclose(signals(result)[:, -1], plateau, rtol=1e-7)


def test_recirculation_passes_sum_to_the_closed_form(model):
    table = random_inputs(model, 6, seed=8)
    closed = signals(model.simulate(table))
    many = signals(load_model("perfusion", options={"recirculation_passes": 80}).simulate(table))
    first = signals(load_model("perfusion", options={"recirculation_passes": 0}).simulate(table))
    np.testing.assert_allclose(many, closed, rtol=0, atol=1e-9 * closed.max())
    assert (first <= closed + 1e-9).all()
    # without recirculation the late signal falls far below the mixed plateau
    assert (first[:, -1] < 0.5 * closed[:, -1]).all()


def test_organ_flow_solves_the_stenosis_quadratic(model):
    table = random_inputs(model, 50, seed=2)
    values = {k: table[k].to_numpy() for k in INPUTS}
    flows = circulation(values, model.settings)
    q = values["cardiac_output"] * 1000 / 60
    resistance = values["mean_arterial_pressure"] / (values["organ_flow_fraction"] * q)
    k = stenosis_coefficient(values["stenosis_area_reduction"], model.settings)
    q_o = flows.organ_flow_ml_s
    np.testing.assert_allclose(
        resistance * q_o + k * q_o**2, values["mean_arterial_pressure"], rtol=1e-12
    )
    healthy = circulation({**values, "stenosis_area_reduction": np.zeros(50)}, model.settings)
    np.testing.assert_allclose(
        healthy.organ_flow_ml_s, values["organ_flow_fraction"] * q, rtol=1e-14
    )


def test_features_agree_with_the_signal(model):
    table = model.simulate(random_inputs(model, 20, seed=4))
    c = signals(table)
    assert (c >= -1e-9 * c.max()).all()
    assert (table["peak_concentration"].to_numpy() >= c.max(axis=1) - 1e-12).all()
    sample_peak = model.sample_times_s[c.argmax(axis=1)]
    assert np.abs(table["peak_time"].to_numpy() - sample_peak).max() < 0.61
    auc = np.trapezoid(c, model.sample_times_s, axis=1)
    np.testing.assert_allclose(table["area_under_curve"], auc, rtol=2e-3)


# --- clinical trends ---------------------------------------------------------------------


def test_tighter_stenosis_delays_and_lowers_the_peak(model):
    sweep = defaults(model, 4)
    sweep["stenosis_area_reduction"] = [0.0, 0.5, 0.7, 0.9]
    out = model.simulate(sweep)
    assert (np.diff(out["peak_time"]) > 0).all()
    assert (np.diff(out["peak_concentration"]) < 0).all()
    assert (np.diff(out["organ_flow"]) < 0).all()
    # and across the space: s0 = 0.9 against s0 = 0 at random other inputs
    base = random_inputs(model, 30, seed=6)
    healthy = model.simulate(base.assign(stenosis_area_reduction=0.0))
    stenosed = model.simulate(base.assign(stenosis_area_reduction=0.9))
    assert (stenosed["peak_time"] > healthy["peak_time"]).all()
    assert (stenosed["peak_concentration"] < healthy["peak_concentration"]).all()


def test_lower_cardiac_output_delays_the_peak(model):
    base = random_inputs(model, 30, seed=7)
    times = [model.simulate(base.assign(cardiac_output=co))["peak_time"] for co in (7.0, 5.0, 3.0)]
    assert (times[1] > times[0]).all() and (times[2] > times[1]).all()


def test_higher_elimination_lowers_the_late_signal(model):
    base = random_inputs(model, 30, seed=9)
    slow = signals(model.simulate(base.assign(elimination_rate=0.001)))
    fast = signals(model.simulate(base.assign(elimination_rate=0.005)))
    late = model.sample_times_s >= 60.0
    assert (fast[:, late] < slow[:, late]).all()
    ratio = fast[:, -1] / slow[:, -1]
    # after mixing the ratio is about e^{-Δα t}: 0.62 at 120 s; still mixing, 0.55-0.75
    assert ((ratio > 0.55) & (ratio < 0.75)).all()


# --- failures and interface --------------------------------------------------------------


def test_bad_inputs_get_a_status_naming_the_input(model):
    table = defaults(model, 4)
    table.loc[1, "cardiac_output"] = np.nan
    table.loc[2, "recirculation_time"] = 55.0
    out = model.simulate(table)
    assert list(out["status"]) == ["ok", "invalid_input", "invalid_input", "ok"]
    assert "cardiac_output" in out["reason"].iloc[1]
    assert "recirculation_time" in out["reason"].iloc[2]
    assert out.loc[1:2, "concentration_100"].isna().all()
    assert np.array_equal(signals(out)[0], signals(out)[3])


def test_unknown_input_column_is_an_error_naming_it(model):
    with pytest.raises(ParameterSpaceError, match="cardiac_outptu"):
        model.simulate(pd.DataFrame({"cardiac_outptu": [5.0]}))


def test_bad_options_are_errors_naming_them():
    with pytest.raises(ParameterSpaceError, match="organ_flow_pulsatility"):
        load_model("perfusion", options={"organ_flow_pulsatility": 2.0})
    with pytest.raises(ParameterSpaceError, match="window_end_s"):
        load_model("perfusion", options={"window_end_s": 400.0})
    with pytest.raises(ParameterSpaceError, match="recirculation_passes"):
        load_model("perfusion", options={"recirculation_passes": -2})
    with pytest.raises(ParameterSpaceError, match="dose_mgs"):
        load_model("perfusion", options={"dose_mgs": 10.0})


def test_recirculation_time_that_cannot_fit_is_a_constraint_violation():
    crowded = load_model("perfusion", options={"fast_pathway_flow_fraction": 0.7})
    table = defaults(crowded, 2)
    table.loc[
        1, ["cardiac_output", "body_weight", "specific_blood_volume", "recirculation_time"]
    ] = [
        7.0,
        50.0,
        60.0,
        40.0,
    ]
    out = crowded.simulate(table)
    assert list(out["status"]) == ["ok", "constraint_violated"]
    assert "recirculation_time" in out["reason"].iloc[1]
    assert out.loc[1, "concentration_050"] != out.loc[1, "concentration_050"]  # NaN


def test_results_do_not_depend_on_the_batch(model):
    table = random_inputs(model, 40, seed=12)
    full = model.simulate(table)
    columns = model.space.output_columns
    reference = full[columns].to_numpy()
    reordered = model.simulate(table.iloc[::-1])
    assert np.array_equal(reordered[columns].to_numpy()[::-1], reference)
    for i in (0, 17, 39):
        single = model.simulate(table.iloc[[i]])
        assert np.array_equal(single[columns].to_numpy()[0], reference[i])
    mixed = pd.concat([random_inputs(model, 9, seed=99), table.iloc[5:12]], ignore_index=True)
    assert np.array_equal(model.simulate(mixed)[columns].to_numpy()[9:], reference[5:12])
    threads = numba.get_num_threads()
    try:
        numba.set_num_threads(1)
        serial = model.simulate(table)
    finally:
        numba.set_num_threads(threads)
    assert np.array_equal(serial[columns].to_numpy(), reference)
