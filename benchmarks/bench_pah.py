"""Benchmark: Model 2 (PAH, post-shunt) runs per second, batched solver against scipy.

A run is one sample of the study design: parameter row, periodic state of the closed loop
(four single-fibre chambers, per-sample step refinement where a sample is stiff), outputs.
The design is a Saltelli design (SALib, second order, seeded) over the ten sampled inputs,
as in the workflow; ``--base-samples`` N gives (2·10 + 2)·N runs. The kernels are loaded
or compiled on a small batch first, then ``Model.simulate`` is timed on the whole design
with all numba threads and on a quarter of it with one thread.

Periodic tolerance, before and after: in the same process the script times the earlier
settings (``tolerance: 1e-3``, no flow-balance test: ``flow_balance_tolerance: 1.0`` never
triggers) against the shipped ones (``tolerance: 1e-4``, ``flow_balance_tolerance: 1e-4``)
on the same design, on one numba thread, alternating ``--repeats`` times and keeping the
best of each, for both variants. The cost compared is the process CPU time per run (on a
machine shared with other jobs the wall time swings by a factor of two, the CPU time
much less); the beats per run, which the cost follows, are recorded too, and how far the
flows balance: |Qp:Qs - 1| of the ``pre`` variant (no shunt) and the final beat's
|Q_p + Q_shunt - Q_s|/Q_s of both.

Baselines, one sample at a time on the first ``--baseline`` runs, through the same numba
right-hand side called from Python by ``scipy.integrate.solve_ivp``:
- same beats: LSODA at rtol = atol = 1e-6 for as many beats as the batched solver needed
  (the integrator's cost for the same work; without the solver's extrapolation a plain
  iteration needs several times more beats);
- reference: ``pah_reference_solution`` of tests/oracles.py (LSODA, rtol 1e-8, beat by
  beat to a 1e-7 periodic state), the reference of the accuracy tests.

Run as ``python benchmarks/bench_pah.py [--base-samples 64] [--baseline 4] [--repeats 2]``. The load
average is recorded before and after: other jobs on the same cores slow both sides, so
numbers from a shared machine are noisy.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numba
import numpy as np
import pandas as pd
from scipy.integrate import solve_ivp

sys.path.insert(0, str(Path(__file__).parent))
sys.path.insert(0, str(Path(__file__).parents[1] / "tests"))
from metacirc.models import load_model, pah
from metacirc.sampling import design_size, saltelli_design
from oracles import pah_reference_solution
from record import record
from workload import time_batched, timed_simulate

#: The periodic settings before the flow-balance test (a balance tolerance of 1 never
#: triggers the continuation).
EARLIER_SETTINGS = {"solver": {"tolerance": 1e-3, "flow_balance_tolerance": 1.0}}


def full_values(model, rows: pd.DataFrame) -> dict[str, np.ndarray]:
    values = {p.name: np.full(len(rows), p.default) for p in model.inputs}
    values.update({c: rows[c].to_numpy() for c in rows.columns})
    return values


def scipy_same_beats_s(params: np.ndarray, y0: np.ndarray, beats: np.ndarray) -> float:
    """Seconds per run of LSODA (rtol = atol = 1e-6) doing each run's beats."""
    start = time.perf_counter()
    for p, y, n in zip(params, y0, beats, strict=True):
        p = np.ascontiguousarray(p)

        def f(t, state, p=p):
            dydt = np.empty(pah.N_STATES)
            pah.pah_rhs(t, np.ascontiguousarray(state), p, dydt)
            return dydt

        period = p[pah.PERIOD]
        for k in range(int(n)):
            y = solve_ivp(f, (k * period, (k + 1) * period), y, method="LSODA", rtol=1e-6,
                          atol=1e-6).y[:, -1]
    return (time.perf_counter() - start) / len(params)


def scipy_reference_s(params: np.ndarray, y0: np.ndarray) -> tuple[float, float]:
    """Seconds per run and mean beats of the periodic reference solution."""
    start = time.perf_counter()
    beats = [pah_reference_solution(p, y)[1] for p, y in zip(params, y0, strict=True)]
    return (time.perf_counter() - start) / len(params), float(np.mean(beats))


def compare_settings(table: pd.DataFrame, repeats: int) -> dict[str, dict[str, float]]:
    """Cost and flow balance of the earlier and the shipped settings, per variant.

    Each setting runs ``table`` on one numba thread ``repeats`` times, alternating with the
    other; the least CPU time and the least wall time count. Keys
    ``<variant>_<earlier|shipped>``.
    """
    out: dict[str, dict[str, float]] = {}
    threads = numba.get_num_threads()
    numba.set_num_threads(1)
    try:
        for variant in ("post", "pre"):
            out.update(_compare_variant(table, variant, repeats))
    finally:
        numba.set_num_threads(threads)
    return out


def _compare_variant(table: pd.DataFrame, variant: str, repeats: int) -> dict[str, dict]:
    """:func:`compare_settings` for one variant."""
    models = {"earlier": load_model("pah", variant=variant, options=EARLIER_SETTINGS),
              "shipped": load_model("pah", variant=variant)}
    cpu = {name: np.inf for name in models}
    wall = {name: np.inf for name in models}
    results = {}
    for _ in range(repeats):
        for name, model in models.items():
            start = time.process_time()
            results[name], wall_s = timed_simulate(model, table)
            cpu[name] = min(cpu[name], time.process_time() - start)
            wall[name] = min(wall[name], wall_s)
    out: dict[str, dict] = {}
    for name, result in results.items():
        ok = result[result["status"] == "ok"]
        entry = {
            "cpu_ms_per_run": round(1e3 * cpu[name] / len(table), 3),
            "runs_per_cpu_s": round(len(table) / cpu[name], 1),
            "runs_per_s_one_thread_wall": round(len(table) / wall[name], 1),
            "mean_beats_per_run": round(float(result["cycles"].mean()), 3),
            "max_beats_per_run": int(result["cycles"].max()),
            "ok_runs": len(ok),
            "max_abs_flow_imbalance": float(ok["flow_imbalance"].abs().max()),
            "runs_flow_imbalance_above_1e-4": int((ok["flow_imbalance"].abs() > 1e-4).sum()),
        }
        if variant == "pre":
            off = (ok["qp_qs_ratio"] - 1.0).abs()
            entry["max_abs_qp_qs_minus_1"] = float(off.max())
            entry["runs_qp_qs_off_1_above_1e-4"] = int((off > 1e-4).sum())
        out[f"{variant}_{name}"] = entry
    shipped = out[f"{variant}_shipped"]
    shipped["runs_per_cpu_s_change_percent"] = round(
        100.0 * (cpu["earlier"] / cpu["shipped"] - 1.0), 1)
    shipped["beats_per_run_change_percent"] = round(
        100.0 * (shipped["mean_beats_per_run"] / out[f"{variant}_earlier"]["mean_beats_per_run"]
                 - 1.0), 1)
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--base-samples", type=int, default=64,
                        help="Saltelli base samples N; (2d+2)N runs are timed")
    parser.add_argument("--baseline", type=int, default=4, help="runs timed with scipy")
    parser.add_argument("--repeats", type=int, default=2,
                        help="alternating timings of the earlier and shipped settings")
    args = parser.parse_args()

    load_before = os.getloadavg()[0]
    model = load_model("pah")
    table = saltelli_design(model.space, args.base_samples, True, seed=20240917).drop(
        columns="sample_id"
    )
    saltelli_runs = design_size(len(model.sampled_inputs), 1024, second_order=True)
    timing = time_batched(model, table)
    result, runs_per_s = timing.result, timing.runs_per_s
    single_runs_per_s = timing.runs_per_s_one_thread
    settings = compare_settings(table, args.repeats)

    ok = result.index[result["status"] == "ok"][: args.baseline]
    params, y0 = pah.prepare_batch(full_values(model, table.loc[ok]), "post", "main_pa")
    same_beats_s = scipy_same_beats_s(params, y0, result.loc[ok, "cycles"].to_numpy())
    reference_s, reference_beats = scipy_reference_s(params, y0)
    record(
        "bench_pah",
        {
            "base_samples": args.base_samples,
            "runs": len(table),
            **timing.summary(),
            "target_runs_per_s": 75.0,
            "projected_saltelli_1024_s": round(saltelli_runs / runs_per_s, 1),
            "steps_per_cycle_counts": {str(int(k)): int(v) for k, v in
                                       result["steps_per_cycle"].value_counts().items()},
            "mean_beats_per_run": round(float(result["cycles"].mean()), 2),
            "max_beats_per_run": int(result["cycles"].max()),
            "periodic_settings_earlier": EARLIER_SETTINGS,
            "periodic_settings_compared": settings,
            "scipy_runs": len(ok),
            "scipy_same_beats_s_per_run": round(same_beats_s, 4),
            "scipy_reference_s_per_run": round(reference_s, 3),
            "scipy_reference_mean_beats": round(reference_beats, 1),
            "speedup_vs_scipy_same_beats": round(same_beats_s * runs_per_s, 1),
            "speedup_vs_scipy_same_beats_one_thread": round(same_beats_s * single_runs_per_s,
                                                            1),
            "speedup_vs_scipy_reference": round(reference_s * runs_per_s, 1),
            "scipy_same_beats_projected_saltelli_1024_s": round(saltelli_runs * same_beats_s, 1),
            "load_average_before": round(load_before, 2),
            "load_average_after": round(os.getloadavg()[0], 2),
        },
    )


if __name__ == "__main__":
    main()
