"""Benchmark: Model 1 (liver) runs per second, batched solver against scipy one by one.

A run is one sample of a study: constraint check, calibration of the blood volume and the
intrathoracic pressure to the pre-operative CO and vena cava pressure, resection,
post-operative periodic state. The script draws a scrambled Sobol' design (seeded) over the
18 inputs, loads or compiles the kernels on a small batch, then times ``Model.simulate`` on
the whole design with all numba threads and with one. In the same process it times the
one-quantity calibration at the earlier periodic tolerance (``calibration.mode:
cardiac_output``, ``solver.tolerance: 2e-4``: the model before the six-target calibration)
on the same design, and records how far each of the six targets is missed.

Two scipy baselines, on a few samples, one sample at a time, with ``solve_ivp`` (LSODA and
RK45 at rtol = atol = 1e-6, the faster one counts) integrating the same equations (the same
numba right-hand side, called from Python) beat by beat:

- same beats: as many beats as the batched solver needed for that sample (pre- plus
  post-operative): the integrator's cost alone;
- conventional: what a plain implementation does: beats until the cycle-to-cycle change
  of every state is below a tolerance, the blood volume found by Brent's method on the
  pre-operative CO (warm-started, to 0.5 mL), then the resection. At a tolerance of
  1e-3 (capped at 60 beats) it stops early on slow modes: its post-operative portal pressure is
  recorded against the batched solver's to show by how much; at 1e-6 (capped at 3000) it
  reaches the periodic state too, at the cost of many more beats. It calibrates the blood
  volume only, so it is compared with the one-quantity model.

Run as ``python benchmarks/bench_liver.py [--samples 4096] [--baseline 4]``. The machine's
load average is recorded before and after: other jobs on the same cores slow both sides.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

sys.path.insert(0, str(Path(__file__).parent))
from metacirc.models import cycle_outputs as co
from metacirc.models import liver, load_model
from metacirc.sampling import design_size
from record import record
from workload import sobol_inputs, time_batched


def scipy_beat(y: np.ndarray, params: np.ndarray, method: str, times=None):
    """One beat of the liver equations from phase 0 with solve_ivp."""

    def f(t, state):
        dydt = np.empty(liver.N_STATES)
        liver.liver_rhs(t, np.ascontiguousarray(state), params, dydt)
        return dydt

    return solve_ivp(f, (0.0, params[liver.P_PERIOD]), y, method=method, rtol=1e-6,
                     atol=1e-6, t_eval=times)


def scipy_beats(y: np.ndarray, params: np.ndarray, beats: int, method: str) -> np.ndarray:
    """Integrate ``beats`` beats of the liver equations with solve_ivp, beat by beat."""
    for _ in range(beats):
        y = scipy_beat(y, params, method).y[:, -1]
    return y


def liver_problem(model, rows: pd.DataFrame):
    """Inputs, pre- and post-operative parameter rows and initial states of ``rows``."""
    values = {k: rows[k].to_numpy() for k in rows}
    r_veins = model.settings["resistances_mmhg_s_per_ml"]["systemic_veins"]
    res = liver.target_resistances(values, r_veins)
    pre_params = liver.build_parameters(values, model.settings, res["liver"], res)
    post_params = pre_params.copy()
    liver.set_liver_resistance(post_params, liver.resected_liver_resistance(
        pre_params[:, liver.P_R_LIVER], values["left_liver_volume"],
        values["right_liver_volume"], model.settings["resection"]))
    cal = model.settings["calibration"]
    thorax = None  # six targets: the calibration's first guess
    if cal["mode"] == "cardiac_output":
        thorax = np.full(len(rows), float(cal["intrathoracic_pressure_mmhg"]))
    return values, pre_params, post_params, liver.initial_state(values, pre_params, thorax)


def scipy_seconds_per_run(model, table: pd.DataFrame, batched: pd.DataFrame, count: int,
                          method: str) -> float:
    """Seconds per run of scipy doing the beats the batched solver did, on ``count`` runs."""
    ok = batched.index[batched["status"] == "ok"][:count]
    _, pre_params, post_params, y0 = liver_problem(model, table.loc[ok])
    start = time.perf_counter()
    for j, index in enumerate(ok):
        y = scipy_beats(y0[j], pre_params[j], int(batched.loc[index, "pre_cycles"]), method)
        scipy_beats(y, post_params[j], int(batched.loc[index, "post_cycles"]), method)
    return (time.perf_counter() - start) / len(ok)


def scipy_periodic(y: np.ndarray, params: np.ndarray, method: str, tolerance: float,
                   max_beats: int) -> tuple[np.ndarray, float, float]:
    """Beats until every state changes by < ``tolerance``; state, CO (mL/s), portal mmHg."""
    for _ in range(max_beats):
        new = scipy_beat(y, params, method).y[:, -1]
        volumes = liver.VOLUME_STATES  # the intrathoracic pressure is constant
        change = np.max(np.abs(new[volumes] - y[volumes]) / np.abs(new[volumes]))
        y = new
        if change < tolerance:
            break
    times = np.linspace(0.0, params[liver.P_PERIOD], 201)
    beat = scipy_beat(y, params, method, times)
    observed = np.empty((1, len(times), liver.N_OBSERVED))
    for k, t in enumerate(times):
        liver.liver_observe(t, np.ascontiguousarray(beat.y[:, k]), params, observed[0, k])
    flow = float(co.cycle_mean(observed, liver.O_Q_ARTERIAL)[0])
    return y, flow, float(co.cycle_mean(observed, liver.O_P_PV)[0])


def conventional_scipy(model, table: pd.DataFrame, batched: pd.DataFrame, count: int,
                       method: str, tolerance: float, max_beats: int) -> tuple[float, float]:
    """A plain scipy pipeline (module docstring) on ``count`` runs.

    Returns the seconds per run and the largest relative difference of its post-operative
    portal pressure from the batched solver's.
    """
    ok = batched.index[batched["status"] == "ok"][:count]
    values, pre_params, post_params, y0 = liver_problem(model, table.loc[ok])
    calibration = liver.calibration_for(values, pre_params, model.settings)
    deviation = 0.0
    start = time.perf_counter()
    for j, index in enumerate(ok):
        last = {"added": 0.0, "state": y0[j]}

        def miss(added, j=j, last=last):
            y = last["state"] + (added - last["added"]) * calibration.direction[j]
            y, flow, _ = scipy_periodic(y, pre_params[j], method, tolerance, max_beats)
            last.update(added=added, state=y)
            return flow - calibration.target[j]

        low, high = 0.0, 0.0
        f_low = f_high = miss(0.0)
        step = 100.0 if f_low < 0 else -100.0
        while f_low * f_high > 0:
            low, f_low = high, f_high
            high += step
            f_high = miss(high)
        brentq(miss, min(low, high), max(low, high), xtol=0.5)
        _, _, portal = scipy_periodic(last["state"], post_params[j], method, tolerance,
                                      max_beats)
        deviation = max(deviation, abs(portal / batched.loc[index, "portal_pressure"] - 1.0))
    return (time.perf_counter() - start) / len(ok), deviation


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples", type=int, default=4096, help="runs in the timed batch")
    parser.add_argument("--baseline", type=int, default=4, help="runs timed with scipy")
    args = parser.parse_args()

    load_before = os.getloadavg()[0]
    model = load_model("liver")
    one_quantity = load_model("liver", options={"calibration": {"mode": "cardiac_output"},
                                                "solver": {"tolerance": 2e-4}})
    table = sobol_inputs(model, args.samples)
    saltelli_runs = design_size(len(model.sampled_inputs), 1024, second_order=True)
    timing = time_batched(model, table)
    result, runs_per_s = timing.result, timing.runs_per_s
    single_runs_per_s = timing.runs_per_s_one_thread
    previous = time_batched(one_quantity, table)
    ok = result["status"] == "ok"
    miss = {output: (result.loc[ok, f"pre_{output}"] / table.loc[ok, f"target_{output}"] - 1.0)
            for output in ("cardiac_output", "vena_cava_pressure", "mean_arterial_pressure",
                           "portal_pressure", "hepatic_artery_flow", "portal_vein_flow")}
    target_miss = {
        output: float(f"{values.abs().max():.2e}") for output, values in miss.items()
    }
    thorax = result.loc[ok, "intrathoracic_pressure_mmhg"]

    scipy_s = {m: scipy_seconds_per_run(model, table, result, args.baseline, m)
               for m in ("LSODA", "RK45")}
    baseline_method = min(scipy_s, key=scipy_s.get)
    conventional = {
        tolerance: conventional_scipy(one_quantity, table, previous.result, args.baseline,
                                      baseline_method, tolerance, max_beats)
        for tolerance, max_beats in ((1e-3, 60), (1e-6, 3000))
    }
    record(
        "bench_liver",
        {
            "samples": args.samples,
            **timing.summary(),
            "six_target_max_rel_miss": target_miss,
            "intrathoracic_pressure_mmhg_p0_p5_p50_p95_p100": [
                round(float(v), 2) for v in np.percentile(thorax, [0, 5, 50, 95, 100])],
            "one_quantity_tol_2e-4": previous.summary(),
            "runs_per_s_ratio_vs_one_quantity": round(runs_per_s / previous.runs_per_s, 3),
            "projected_saltelli_1024_s": round(saltelli_runs / runs_per_s, 1),
            "mean_beats_per_run": round(float((result.loc[ok, "pre_cycles"]
                                               + result.loc[ok, "post_cycles"]).mean()), 2),
            "max_beats_per_run": int((result.loc[ok, "pre_cycles"]
                                      + result.loc[ok, "post_cycles"]).max()),
            "scipy_runs": args.baseline,
            "scipy_same_beats_s_per_run": {m: round(s, 4) for m, s in scipy_s.items()},
            "scipy_baseline_method": baseline_method,
            "speedup_vs_scipy_same_beats": round(scipy_s[baseline_method] * runs_per_s, 1),
            "speedup_vs_scipy_same_beats_one_thread": round(
                scipy_s[baseline_method] * single_runs_per_s, 1),
            **{
                f"scipy_conventional_tol_{tol:g}": {
                    "s_per_run": round(seconds, 3),
                    "speedup": round(seconds * runs_per_s, 1),
                    "speedup_one_thread": round(seconds * single_runs_per_s, 1),
                    "max_rel_diff_portal_pressure_vs_batched": float(f"{deviation:.2e}"),
                }
                for tol, (seconds, deviation) in conventional.items()
            },
            "load_average_before": round(load_before, 2),
            "load_average_after": round(os.getloadavg()[0], 2),
        },
    )


if __name__ == "__main__":
    main()
