"""Model 1 (portal pressure after partial hepatectomy).

- Agreement with a reference: scipy's Radau (rtol 1e-9) run on the same right-hand side
  (called from Python), its periodic state found by Newton's method on the beat map at the
  same blood volume (exactly periodic to 1e-8); every output of 30 random samples, before
  and after resection, within 0.5 % (or 0.05 mmHg / 0.5 mL).
- The defaults reproduce the six targets within 1 %; a further beat changes no output by
  more than the solver tolerance; blood volume is the same before and after resection.
- Clinical trends: a larger resection raises portal pressure; a right hepatectomy (the
  larger lobe) more than a left one.
- Broken constraints give ``constraint_violated`` with a reason; a calibration that cannot
  meet its tolerance gives ``calibration_failed``; results are independent of the batch.
"""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from metacirc.models import liver, load_model
from metacirc.models.base import CALIBRATION_FAILED, CONSTRAINT_VIOLATED, OK
from metacirc.models.solver import PeriodicOptions, solve_periodic
from scipy.integrate import solve_ivp

TARGETS = {
    "mean_arterial_pressure": "target_mean_arterial_pressure",
    "portal_pressure": "target_portal_pressure",
    "vena_cava_pressure": "target_vena_cava_pressure",
    "cardiac_output": "target_cardiac_output",
    "hepatic_artery_flow": "target_hepatic_artery_flow",
    "portal_vein_flow": "target_portal_vein_flow",
}

#: Absolute tolerance per output where 0.5 % would be tighter than it (volumes of about
#: 100 mL, met to 0.5 mL: Model 1 at its targets must reproduce them closely).
ABSOLUTE = {"ra_end_diastolic_volume": 0.5, "rv_end_diastolic_volume": 0.5,
            "la_end_diastolic_volume": 0.5}
for _name in ("mean_arterial_pressure", "portal_pressure", "vena_cava_pressure",
              "mean_la_pressure", "peak_pa_pressure"):
    ABSOLUTE[_name] = 0.05


@pytest.fixture(scope="module")
def model():
    return load_model("liver")


def defaults(model, n: int = 1) -> pd.DataFrame:
    return pd.DataFrame({p.name: [p.default] * n for p in model.inputs})


def random_valid_inputs(model, n: int, seed: int) -> dict[str, np.ndarray]:
    rng = np.random.default_rng(seed)
    values = {p.name: rng.uniform(p.low, p.high, 3 * n) for p in model.inputs}
    keep = np.flatnonzero(liver.constraint_reasons(values, 0.05) == "")[:n]
    assert keep.size == n
    return {k: v[keep] for k, v in values.items()}


def radau_beat(y, p, t_eval=None):
    """One beat of the liver equations from phase 0 with scipy's Radau (rtol 1e-9)."""

    def f(t, state):
        dydt = np.empty(liver.N_STATES)
        liver.liver_rhs(t, np.ascontiguousarray(state), p, dydt)
        return dydt

    sol = solve_ivp(f, (0.0, p[liver.P_PERIOD]), y, method="Radau", rtol=1e-9, atol=1e-8,
                    t_eval=t_eval)
    assert sol.success, sol.message
    return sol


def rk4_beat_jacobian(y, p, steps):
    """Jacobian of the beat map by finite differences of the fast RK4 beat (Newton only)."""
    n = len(y)
    eps = 1e-4 * np.maximum(np.abs(y), 1.0)
    starts = np.vstack([y, y + np.diag(eps)])
    rows = np.tile(p, (n + 1, 1))
    options = PeriodicOptions(max_cycles=2, tolerance=1e-300, acceleration_window=0,
                              steps_per_cycle=steps)
    beat = solve_periodic(liver.liver_rhs, liver.liver_observe, liver.N_OBSERVED, starts, rows,
                          rows[:, liver.P_PERIOD], options).state  # state after one beat
    return (beat[1:] - beat[0]).T / eps


def reference_outputs(y, p, steps, samples=200):
    """Outputs of the exactly periodic Radau orbit with the blood volume of ``y``."""
    volumes = np.zeros(len(y))
    volumes[liver.VOLUME_STATES] = 1.0
    volume = volumes @ y
    system = rk4_beat_jacobian(y, p, steps) - np.eye(len(y))
    # The beat keeps the blood volume and the intrathoracic pressure: one volume equation
    # becomes "the volume stays", the pressure's (zero) row "the pressure stays".
    system[liver.PVN, :] = volumes
    system[liver.TH, :] = 0.0
    system[liver.TH, liver.TH] = 1.0
    scale = np.maximum(np.abs(y), 1.0)
    for _ in range(6):
        residual = radau_beat(y, p).y[:, -1] - y
        residual[liver.PVN] = volumes @ y - volume
        residual[liver.TH] = 0.0
        y = y - np.linalg.solve(system, residual)
        if np.max(np.abs(residual) / scale) < 1e-10:
            break
    times = np.linspace(0.0, p[liver.P_PERIOD], samples + 1)
    sol = radau_beat(y, p, t_eval=times)
    periodicity = np.max(np.abs(sol.y[:, -1] - y) / scale)
    observed = np.empty((1, samples + 1, liver.N_OBSERVED))
    for k in range(samples + 1):
        liver.liver_observe(times[k], np.ascontiguousarray(sol.y[:, k]), p, observed[0, k])
    return liver.cycle_values(observed, p[None]), periodicity


def assert_outputs_close(ours, ref, label):
    for name, value in ref.items():
        tolerance = max(0.005 * abs(value[0]), ABSOLUTE.get(name, 0.0))
        assert abs(ours[name] - value[0]) <= tolerance, (
            f"{label}: {name} = {ours[name]:.6g}, reference {value[0]:.6g}"
        )


def test_the_parameter_row_is_laid_out_by_name():
    """Every slot of the row has one name; the P_* constants are the named slots."""
    assert len(liver.ROW) == len(liver.PARAMETER_ROW) == liver.N_PARAMS
    assert liver.PARAMETER_ROW[liver.P_R_LIVER] == "r_liver"
    assert liver.PARAMETER_ROW[liver.P_LV + liver.CH_V0] == "lv_v0_ml"
    assert liver.PARAMETER_ROW[liver.P_ELASTANCE:] == tuple(
        f"{chamber}_elastance_now" for chamber in liver.CHAMBERS)
    assert liver.DRIVE.offset + liver.DRIVE.size == liver.N_PARAMS


@pytest.mark.slow
def test_outputs_agree_with_a_tight_radau_reference(model):
    values = random_valid_inputs(model, 30, seed=2024)
    pre, pre_params = model.preoperative(values)
    post, post_params = model.postoperative(values, pre, pre_params)
    assert pre.converged.all() and post.converged.all()
    pre_values = liver.cycle_values(pre.observed, pre_params)
    post_values = liver.cycle_values(post.observed, post_params)
    pre_steps = model.steps_per_cycle(pre_params)
    post_steps = model.steps_per_cycle(post_params)
    for j in range(30):
        ref, periodicity = reference_outputs(pre.state[j].copy(), pre_params[j], pre_steps[j])
        assert periodicity < 1e-8
        assert_outputs_close({k: v[j] for k, v in pre_values.items()}, ref, f"pre {j}")
        # The calibrated volume gives the target CO in the reference too.
        assert ref["cardiac_output"][0] == pytest.approx(
            values["target_cardiac_output"][j], rel=5e-3)
        ref, periodicity = reference_outputs(post.state[j].copy(), post_params[j],
                                             post_steps[j])
        assert periodicity < 1e-8
        assert_outputs_close({k: v[j] for k, v in post_values.items()}, ref, f"post {j}")


def test_defaults_reproduce_the_six_targets(model):
    table = model.simulate(defaults(model))
    assert table.loc[0, "status"] == OK, table.loc[0, "reason"]
    for output, target in TARGETS.items():
        wanted = model.space.input(target).default
        assert table.loc[0, f"pre_{output}"] == pytest.approx(wanted, rel=0.01), output
    # The calibration itself is much tighter than 1 %.
    assert table.loc[0, "pre_cardiac_output"] == pytest.approx(
        model.space.input("target_cardiac_output").default, rel=2e-4)
    assert 500.0 < table.loc[0, "stressed_blood_volume_ml"] < 3000.0
    assert table.loc[0, "post_liver_resistance_mmhg_s_per_ml"] == pytest.approx(
        3.0 * table.loc[0, "pre_liver_resistance_mmhg_s_per_ml"])  # right lobe: 2/3 removed


def test_every_target_is_met_on_random_samples(model):
    """Six-target calibration: CO (blood volume) and P_VC (intrathoracic pressure) to the
    calibration tolerance, the other four, which follow from the resistances, to 1e-3."""
    inputs = pd.DataFrame(random_valid_inputs(model, 60, seed=11))
    table = model.simulate(inputs)
    assert (table["status"] == OK).all(), table.loc[table["status"] != OK, "reason"].tolist()
    tolerance = model.settings["calibration"]["tolerance"]
    for output, target in TARGETS.items():
        wanted = inputs[target].to_numpy()
        rtol = tolerance if output in ("cardiac_output", "vena_cava_pressure") else 1e-3
        np.testing.assert_allclose(table[f"pre_{output}"], wanted, rtol=rtol, err_msg=output)
    thorax = table["intrathoracic_pressure_mmhg"]
    assert thorax.between(*model.settings["calibration"]["intrathoracic_pressure_range_mmhg"]).all()
    assert thorax.std() > 1.0  # it is calibrated per sample, not a constant


def test_the_one_quantity_calibration_keeps_the_paper_behaviour():
    """mode cardiac_output: only CO is calibrated; P_VC is the heart's, and the absolute
    pressures shift by P_VC − P_VC,m while the flows and pressure drops meet the targets."""
    model = load_model("liver", options={"calibration": {"mode": "cardiac_output"}})
    inputs = pd.DataFrame(random_valid_inputs(model, 10, seed=11))
    table = model.simulate(inputs)
    assert (table["status"] == OK).all()
    assert (table["intrathoracic_pressure_mmhg"] == 0.0).all()
    for output in ("cardiac_output", "hepatic_artery_flow", "portal_vein_flow"):
        np.testing.assert_allclose(table[f"pre_{output}"], inputs[TARGETS[output]], rtol=2e-3)
    offset = table["pre_vena_cava_pressure"] - inputs["target_vena_cava_pressure"]
    assert offset.abs().max() > 0.5  # the vena cava target is not met
    for output in ("mean_arterial_pressure", "portal_pressure"):
        np.testing.assert_allclose(
            table[f"pre_{output}"] - offset, inputs[TARGETS[output]], rtol=2e-3, atol=0.02
        )


def test_the_intrathoracic_pressure_shifts_every_pressure_and_no_flow(model):
    """Gauge of the calibration's second channel: +ΔP in the thorax and C·ΔP in each
    extrathoracic vessel is again a periodic state, every pressure ΔP higher."""
    values = random_valid_inputs(model, 4, seed=5)
    pre, params = model.preoperative(values)
    shifted = pre.state.copy()
    shifted[:, liver.TH] += 3.0
    for index, column in ((liver.AR, liver.P_C_AR), (liver.PV, liver.P_C_PV),
                          (liver.SV, liver.P_C_SV), (liver.VC, liver.P_C_VC)):
        shifted[:, index] += 3.0 * params[:, column]
    again = solve_periodic(
        liver.liver_rhs, liver.liver_observe, liver.N_OBSERVED, shifted, params,
        params[:, liver.P_PERIOD], PeriodicOptions(max_cycles=1, tolerance=1e-300,
                                                   acceleration_window=0),
        steps_per_cycle=model.steps_per_cycle(params))
    before = liver.cycle_values(pre.observed, params)
    after = liver.cycle_values(again.observed, params)
    for name in ("mean_arterial_pressure", "portal_pressure", "vena_cava_pressure",
                 "mean_la_pressure", "peak_pa_pressure"):
        np.testing.assert_allclose(after[name], before[name] + 3.0, rtol=1e-9, atol=1e-9)
    for name in ("cardiac_output", "hepatic_artery_flow", "lv_ejection_fraction"):
        np.testing.assert_allclose(after[name], before[name], rtol=1e-9)


def test_an_unreachable_vena_cava_target_is_a_calibration_failure():
    narrow = load_model("liver", options={"calibration": {
        "intrathoracic_pressure_range_mmhg": [-1.0, 1.0]}})
    inputs = defaults(narrow, 3)
    inputs.loc[1, "target_vena_cava_pressure"] = 9.0  # needs about +3.7 mmHg
    inputs.loc[2, "target_vena_cava_pressure"] = 2.0  # needs about -3.3 mmHg
    table = narrow.simulate(inputs)
    assert list(table["status"]) == [OK, CALIBRATION_FAILED, CALIBRATION_FAILED]
    for row, sign in ((1, "-"), (2, "+")):
        reason = table.loc[row, "reason"]
        assert "target vena cava pressure" in reason and "outside the allowed [-1, 1]" in reason
        assert f"misses its target by {sign}" in reason
    assert table.loc[1:, narrow.space.output_columns].isna().all().all()


def test_one_more_beat_changes_no_output_beyond_the_tolerance(model):
    values = random_valid_inputs(model, 12, seed=7)
    pre, pre_params = model.preoperative(values)
    post, post_params = model.postoperative(values, pre, pre_params)
    tolerance = model.solver_options.tolerance
    for solution, params in ((pre, pre_params), (post, post_params)):
        assert solution.converged.all()
        again = solve_periodic(
            liver.liver_rhs, liver.liver_observe, liver.N_OBSERVED, solution.state, params,
            params[:, liver.P_PERIOD],
            PeriodicOptions(max_cycles=2, tolerance=1e-300, acceleration_window=0),
            steps_per_cycle=model.steps_per_cycle(params),
        )  # the second beat starts where the final beat ended
        before = liver.cycle_values(solution.observed, params)
        after = liver.cycle_values(again.observed, params)
        for name in liver.OUTPUT_NAMES:
            change = np.max(np.abs(after[name] / before[name] - 1.0))
            assert change <= tolerance, f"{name} changed by {change:.2e}"


def test_resection_keeps_the_blood_volume(model):
    values = random_valid_inputs(model, 8, seed=8)
    pre, pre_params = model.preoperative(values)
    post, _ = model.postoperative(values, pre, pre_params)
    np.testing.assert_allclose(post.state.sum(axis=1), pre.state.sum(axis=1), rtol=1e-9)


def test_larger_resection_raises_portal_pressure():
    portal = []
    for fraction in (0.2, 0.4, 0.6):
        resected = load_model("liver", options={"resection": fraction})
        table = resected.simulate(defaults(resected))
        assert table.loc[0, "status"] == OK
        portal.append(table.loc[0, "portal_pressure"])
    assert table.loc[0, "pre_portal_pressure"] < portal[0] < portal[1] < portal[2]
    by_lobe = {}
    for lobe in ("left", "right"):
        resected = load_model("liver", options={"resection": lobe})
        by_lobe[lobe] = resected.simulate(defaults(resected)).loc[0, "portal_pressure"]
    # The right lobe is the larger one at the defaults (1000 vs 500 mL).
    assert by_lobe["right"] > by_lobe["left"] > table.loc[0, "pre_portal_pressure"]


def test_distensible_liver_damps_the_portal_pressure_rise():
    rigid = load_model("liver")
    soft = load_model("liver", options={"liver_distensibility_per_mmhg": 0.05})
    p_rigid = rigid.simulate(defaults(rigid)).loc[0, "portal_pressure"]
    table = soft.simulate(defaults(soft))
    assert table.loc[0, "status"] == OK
    assert table.loc[0, "pre_portal_pressure"] < table.loc[0, "portal_pressure"] < p_rigid


def test_broken_constraints_get_a_status_and_a_reason(model):
    # Within the input bounds only P_PV,m > P_VC,m can break (MAP_m >= 60 > 18 >= P_PV,m
    # and Q_HA,m + Q_PV,m <= 2.2 < 3 <= CO_m); the model checks all three all the same.
    table = defaults(model, 3)
    table.loc[1, "target_portal_pressure"] = 6.0
    table.loc[1, "target_vena_cava_pressure"] = 8.0
    result = model.simulate(table)
    assert list(result["status"]) == [OK, CONSTRAINT_VIOLATED, OK]
    assert "vena cava" in result.loc[1, "reason"]
    assert result.loc[1, model.space.output_columns].isna().all()
    values = {k: np.array(v, dtype=float) for k, v in defaults(model, 3).items()}
    values["target_mean_arterial_pressure"][1] = 9.0
    values["target_hepatic_artery_flow"][2] = 3.0
    values["target_portal_vein_flow"][2] = 2.5
    raw = model._simulate(values)
    assert list(raw.status) == [OK, CONSTRAINT_VIOLATED, CONSTRAINT_VIOLATED]
    assert "MAP" in raw.reason[1] and "below target CO" in raw.reason[2]


def test_a_calibration_that_cannot_meet_its_tolerance_fails_with_its_status():
    # Steps of at most 1e-6 mL: the state becomes periodic near its first guess of the
    # blood volume, and the CO never reaches its target.
    strict = load_model("liver", options={"calibration": {"max_step_ml": 1e-6},
                                          "solver": {"max_cycles": 30}})
    result = strict.simulate(defaults(strict))
    assert result.loc[0, "status"] == CALIBRATION_FAILED, result.loc[0, "reason"]
    assert "target CO" in result.loc[0, "reason"]
    assert result.loc[0, strict.space.output_columns].isna().all()


def test_results_are_independent_of_the_batch(model):
    values = random_valid_inputs(model, 6, seed=9)
    table = pd.DataFrame(values)
    batch = model.simulate(table)
    assert (batch["status"] == OK).all()
    flipped = model.simulate(table.iloc[::-1]).loc[table.index]
    alone = pd.concat([model.simulate(table.iloc[[k]]) for k in (0, 4)])
    columns = model.space.output_columns + [f"pre_{n}" for n in liver.OUTPUT_NAMES]
    np.testing.assert_array_equal(flipped[columns].to_numpy(), batch[columns].to_numpy())
    np.testing.assert_array_equal(alone[columns].to_numpy(),
                                  batch.iloc[[0, 4]][columns].to_numpy())


def test_options_are_checked():
    with pytest.raises(ValueError, match="resection"):
        load_model("liver", options={"resection": "middle"})
    with pytest.raises(ValueError, match="fraction"):
        load_model("liver", options={"resection": 1.5})
    with pytest.raises(ValueError, match="unknown key"):
        load_model("liver", options={"solver": {"max_cycle": 10}})
