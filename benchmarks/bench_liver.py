"""Benchmark: Model 1 (liver) runs per second, batched solver against scipy one by one.

A run is one sample of a study: constraint check, calibration of the blood volume and the
intrathoracic pressure to the pre-operative CO and vena cava pressure, resection,
post-operative periodic state. The script draws a scrambled Sobol' design (seeded) over the
18 inputs, loads or compiles the kernels on a small batch, then times ``Model.simulate``
on the whole design on 2 numba threads and on its first quarter on 1 thread, ``--rounds``
times, and records the medians: runs per second of wall time, and runs per second of
process CPU time (on a machine shared with other jobs the wall time also counts theirs;
the CPU time much less, and on an idle machine the 2-thread wall rate is about twice the
2-thread CPU rate when both threads stay busy). The beats per run (pre- plus
post-operative), which the cost follows, are recorded too.

Baseline (issue 21, the right-hand side rewritten for speed): ``--against TREE``, a checkout
of an earlier commit (``git worktree add /tmp/liver_base <commit>``), times TREE's model in
the same way, in a subprocess (``PYTHONPATH=TREE/workflow``), round by round alternating
with this tree's, so that both see the same load; it records the baseline's rates and
beats per run, the speed-ups, and the largest relative change of every output (post- and
pre-operative) between the two trees over the runs that are ok in both.

In the same process it times the one-quantity calibration at the earlier periodic tolerance
(``calibration.mode: cardiac_output``, ``solver.tolerance: 2e-4``: the model before the
six-target calibration) on the same design, and records how far each of the six targets is
missed.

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

Run as ``python benchmarks/bench_liver.py [--samples 4096] [--baseline 4] [--rounds 3]
[--against TREE]``. The machine's load average is recorded before and after: other jobs on
the same cores slow both sides.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import metacirc
import numba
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


#: Thread counts timed: 2 (or all numba has, if fewer) and 1.
THREADS = tuple(dict.fromkeys((min(2, numba.config.NUMBA_NUM_THREADS), 1)))


def timed_round(model, table: pd.DataFrame) -> tuple[dict[str, float], pd.DataFrame]:
    """One round: the design on 2 threads, its first quarter on 1; rates in runs/s.

    Returns ``{"wall_<k>": runs per wall second, "cpu_<k>": runs per process CPU second}``
    for k threads, and the result table of the whole design.
    """
    rates: dict[str, float] = {}
    result = None
    threads_before = numba.get_num_threads()
    try:
        for threads in THREADS:
            part = table if threads == THREADS[0] else table.iloc[: max(len(table) // 4, 1)]
            numba.set_num_threads(threads)
            wall, cpu = time.perf_counter(), time.process_time()
            simulated = model.simulate(part)
            wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
            rates[f"wall_{threads}"] = len(part) / wall
            rates[f"cpu_{threads}"] = len(part) / cpu
            if threads == THREADS[0]:
                result = simulated
    finally:
        numba.set_num_threads(threads_before)
    return rates, result


def beats_per_run(result: pd.DataFrame) -> tuple[float, int]:
    """Mean and largest beats per ok run (pre- plus post-operative)."""
    beats = result.loc[result["status"] == "ok", ["pre_cycles", "post_cycles"]].sum(axis=1)
    return round(float(beats.mean()), 2), int(beats.max())


def worker(samples: int, table_path: str) -> None:
    """``--worker``: one timed round of the liver model on this path's ``metacirc``.

    Prints the rates as JSON and writes the result table to ``table_path`` (parquet).
    """
    model = load_model("liver")
    table = sobol_inputs(model, samples)
    model.simulate(table.iloc[:8])  # numba compile or cache load
    rates, result = timed_round(model, table)
    result.to_parquet(table_path)
    print(json.dumps({"rates": rates, "metacirc": metacirc.__file__}))


def baseline_round(tree: Path, samples: int, table_path: str) -> dict[str, float]:
    """One round of :func:`worker` on the checkout ``tree``, in a subprocess."""
    env = dict(os.environ, PYTHONPATH=str(tree / "workflow"))
    done = subprocess.run(
        [sys.executable, __file__, "--worker", table_path, "--samples", str(samples)],
        env=env, capture_output=True, text=True, check=False,
    )
    if done.returncode:
        raise SystemExit(f"baseline run in {tree} failed:\n{done.stderr[-4000:]}")
    reply = json.loads(done.stdout.strip().splitlines()[-1])
    if not Path(reply["metacirc"]).resolve().is_relative_to(tree.resolve()):
        raise SystemExit(f"baseline run imported {reply['metacirc']}, not the one in {tree}")
    return reply["rates"]


def medians(rounds: list[dict[str, float]]) -> dict[str, float]:
    """Median over rounds of each rate (runs/s), rounded."""
    return {key: round(float(np.median([r[key] for r in rounds])), 1) for key in rounds[0]}


def output_changes(new: pd.DataFrame, old: pd.DataFrame) -> dict[str, float]:
    """Largest relative change of each output (and ``pre_`` output), ok runs of both."""
    ok = (new["status"] == "ok") & (old["status"] == "ok")
    names = [*liver.OUTPUT_NAMES, *(f"pre_{name}" for name in liver.OUTPUT_NAMES)]
    return {name: float(f"{(new.loc[ok, name] / old.loc[ok, name] - 1.0).abs().max():.2e}")
            for name in names}


def compare_with(tree: Path, model, table: pd.DataFrame, rounds: int) -> dict[str, object]:
    """This tree's and ``tree``'s rates, alternating round by round (see the docstring)."""
    ours, theirs = [], []
    result = baseline_result = None
    with tempfile.TemporaryDirectory() as folder:
        table_path = str(Path(folder) / "baseline.parquet")
        for k in range(rounds):
            for side in ((0, 1) if k % 2 == 0 else (1, 0)):
                if side == 0:
                    rates, result = timed_round(model, table)
                    ours.append(rates)
                else:
                    theirs.append(baseline_round(tree, len(table), table_path))
                    if baseline_result is None:
                        baseline_result = pd.read_parquet(table_path)
    commit = subprocess.run(["git", "-C", str(tree), "rev-parse", "HEAD"], capture_output=True,
                            text=True, check=False).stdout.strip()
    mean_beats, max_beats = beats_per_run(baseline_result)
    new_rates, old_rates = medians(ours), medians(theirs)
    return {
        "ours": ours, "result": result,
        "record": {
            "tree": str(tree), "commit": commit or None,
            "runs_per_s_median": old_rates,
            "runs_per_s_rounds": [{k: round(v, 1) for k, v in r.items()} for r in theirs],
            "mean_beats_per_run": mean_beats, "max_beats_per_run": max_beats,
            "status_counts": baseline_result["status"].value_counts().to_dict(),
            "speedup": {key: round(new_rates[key] / old_rates[key], 2) for key in new_rates},
            "runs_whose_status_changed": int((result["status"] != baseline_result["status"]).sum()),
            "max_rel_change_of_outputs": output_changes(result, baseline_result),
        },
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples", type=int, default=4096, help="runs in the timed batch")
    parser.add_argument("--baseline", type=int, default=4, help="runs timed with scipy")
    parser.add_argument("--rounds", type=int, default=3, help="timed rounds (medians kept)")
    parser.add_argument("--against", type=Path, default=None,
                        help="checkout of an earlier commit to time alongside (baseline)")
    parser.add_argument("--worker", default=None, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.worker:
        worker(args.samples, args.worker)
        return

    load_before = os.getloadavg()[0]
    model = load_model("liver")
    one_quantity = load_model("liver", options={"calibration": {"mode": "cardiac_output"},
                                                "solver": {"tolerance": 2e-4}})
    table = sobol_inputs(model, args.samples)
    saltelli_runs = design_size(len(model.sampled_inputs), 1024, second_order=True)
    warmup = time.perf_counter()
    model.simulate(table.iloc[:8])
    warmup = time.perf_counter() - warmup
    baseline = None
    if args.against is not None:
        baseline = compare_with(args.against, model, table, args.rounds)
        ours, result = baseline["ours"], baseline["result"]
    else:
        ours = []
        for _ in range(args.rounds):
            rates, result = timed_round(model, table)
            ours.append(rates)
    rates = medians(ours)
    runs_per_s = rates[f"wall_{THREADS[0]}"]
    single_runs_per_s = rates["wall_1"]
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
    mean_beats, max_beats = beats_per_run(result)
    record(
        "bench_liver",
        {
            "samples": args.samples,
            "threads": list(THREADS),
            "warmup_compile_or_cache_load_s": round(warmup, 3),
            "rounds": args.rounds,
            "runs_per_s": runs_per_s,
            "runs_per_s_one_thread": single_runs_per_s,
            "runs_per_s_median": rates,
            "runs_per_s_rounds": [{k: round(v, 1) for k, v in r.items()} for r in ours],
            "status_counts": result["status"].value_counts().to_dict(),
            **({"baseline": baseline["record"]} if baseline else {}),
            "six_target_max_rel_miss": target_miss,
            "intrathoracic_pressure_mmhg_p0_p5_p50_p95_p100": [
                round(float(v), 2) for v in np.percentile(thorax, [0, 5, 50, 95, 100])],
            "one_quantity_tol_2e-4": previous.summary(),
            "runs_per_s_ratio_vs_one_quantity": round(runs_per_s / previous.runs_per_s, 3),
            "projected_saltelli_1024_s": round(saltelli_runs / runs_per_s, 1),
            "mean_beats_per_run": mean_beats,
            "max_beats_per_run": max_beats,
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
