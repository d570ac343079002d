"""Benchmark: the patient UQ's 0D reference, per-problem scipy against all problems batched.

The problems are the default study's first ``--problems`` inverse problems of the patient UQ
(its measurement samples, seed as the rule's), solved directly on the pre-intervention 0D
model (``pah``, variant ``pre``): eight inputs estimated, the shunt's two held, residuals
divided by the measured outputs' standard deviations (of the study's training set where
``results/pah_pre/split/train.parquet`` exists, else of a 256-run Sobol' design of the
prior box).

- old: scipy ``least_squares`` per problem (trust-region reflective, forward-difference
  Jacobian as one batch of 9 runs, 30 evaluations at most; ``tests/scipy_uq_reference.py``,
  what the stage ran before);
- new: :func:`metacirc.stages.patient_uq.reference_least_squares`, every problem in one
  batched Levenberg–Marquardt iteration (Broyden updates between difference Jacobians).

Recorded: wall and process CPU seconds per problem (the machine is shared: the CPU time
swings less), 0D runs per problem, their ratios, and the agreement of the solutions: per
input the largest |new − old| in % of its range, and the cost (½ ‖scaled residuals‖²) of
each. The eight measurements do not pin every input (the RV's activation onset, the
chambers' volumes are sloppy): ``--shifted`` solves the problems by scipy once more from a
start moved by 1 % of every range, the spread of scipy's own answer in those inputs. The
new method runs before and after the old one (the better of the two is kept), and the load
average is recorded before and after.

Run as ``python benchmarks/bench_uq_reference.py [--problems 16] [--shifted]``;
``--problems 2048 --new-only`` times the batched reference of all the default study's
problems alone (``bench_uq_reference_new_only.json``).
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
from scipy.stats import qmc

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from metacirc.analysis.uq import measurement_samples
from metacirc.models import load_model
from metacirc.stages.patient_uq import reference_least_squares
from metacirc.study.schema import validate_config
from metacirc.study.seeds import derive_seed
from record import record
from scipy_uq_reference import scipy_reference

REPO = Path(__file__).resolve().parents[1]


def problems(n: int) -> dict:
    """The default study's first ``n`` UQ inverse problems and what solving them needs."""
    config = validate_config({})
    uq = config["uq"]
    model = load_model("pah", variant="pre")
    names = [p.name for p in model.sampled_inputs]
    lower = np.array([p.low for p in model.sampled_inputs])
    upper = np.array([p.high for p in model.sampled_inputs])
    samples = measurement_samples({k: v["value"] for k, v in uq["measurements"].items()},
                                  {k: v["relative_error"] for k, v in uq["measurements"].items()},
                                  n=uq["samples"], seed=derive_seed(config["seed"], "uq"))
    measured = list(samples.columns)
    train = REPO / "results" / "pah_pre" / "split" / "train.parquet"
    if train.exists():
        scale, source = pd.read_parquet(train)[measured].to_numpy().std(axis=0), str(train)
    else:
        design = qmc.scale(qmc.Sobol(len(names), rng=0).random(256), lower, upper)
        runs = model.simulate(pd.DataFrame(design, columns=names))
        scale = runs.loc[runs["status"] == "ok", measured].to_numpy().std(axis=0)
        source = "256-run Sobol' design of the prior box"
    return {"model": model, "targets": samples.iloc[:n], "names": names, "lower": lower,
            "upper": upper, "estimated": [k for k in names if k not in uq["fixed_inputs"]],
            "fixed": dict(uq["fixed_inputs"]), "scale": scale, "scale_source": source}


def timed(function, *arguments, **keywords) -> tuple[object, float, float]:
    """``function``'s result, wall seconds and process CPU seconds."""
    wall, cpu = time.perf_counter(), time.process_time()
    result = function(*arguments, **keywords)
    return result, time.perf_counter() - wall, time.process_time() - cpu


def agreement(new: pd.DataFrame, old: pd.DataFrame, setup: dict) -> dict:
    """Largest |new − old| per input (% of its range) and the costs' differences."""
    index = [setup["names"].index(k) for k in setup["estimated"]]
    width = setup["upper"][index] - setup["lower"][index]
    difference = np.abs(new[setup["estimated"]].to_numpy() - old[setup["estimated"]].to_numpy())
    percent = 100 * difference.max(axis=0) / width
    cost = new["cost"].to_numpy() - old["cost"].to_numpy()
    return {
        "max_input_difference_percent_of_range": {
            k: round(float(v), 2) for k, v in zip(setup["estimated"], percent, strict=True)},
        "cost_difference_max": round(float(cost.max()), 6),
        "cost_difference_min": round(float(cost.min()), 6),
        "cost_difference_max_relative": round(float((cost / old["cost"].to_numpy()).max()), 4),
        "cost_sum": round(float(new["cost"].sum()), 5),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--problems", type=int, default=16)
    parser.add_argument("--shifted", action="store_true",
                        help="also scipy from a start moved by 1 %% of every range")
    parser.add_argument("--new-only", action="store_true",
                        help="time the batched reference alone, once (all 2048: --problems "
                             "2048); written to bench_uq_reference_new_only.json")
    args = parser.parse_args()
    setup = problems(args.problems)
    arguments = (setup["model"], setup["targets"], setup["names"], setup["lower"],
                 setup["upper"], setup["estimated"], setup["fixed"], setup["scale"])
    middle = 0.5 * (setup["lower"] + setup["upper"])
    setup["model"].simulate(pd.DataFrame([middle], columns=setup["names"]))  # load the kernels
    load_before = os.getloadavg()
    if args.new_only:
        reference, wall, cpu = timed(reference_least_squares, *arguments)
        table = reference.estimates
        record("bench_uq_reference_new_only", {
            "problems": args.problems, "numba_threads": numba.get_num_threads(),
            "scale": setup["scale_source"], "wall_seconds": round(wall, 1),
            "cpu_seconds": round(cpu, 1), "seconds_per_problem": round(wall / args.problems, 3),
            "runs_per_problem": round(reference.runs_per_problem, 1),
            "model_calls": reference.calls,
            "evaluations_per_problem": round(float(table["evaluations"].mean()), 1),
            "status_counts": {str(k): int(v) for k, v in table["status"].value_counts().items()},
            "cost_median": round(float(table["cost"].median()), 5),
            "cost_max": round(float(table["cost"].max()), 5),
            "load_average_before": [round(v, 2) for v in load_before],
            "load_average_after": [round(v, 2) for v in os.getloadavg()],
        })
        return
    first, new_wall, new_cpu = timed(reference_least_squares, *arguments)
    (old, _), old_wall, old_cpu = timed(scipy_reference, *arguments)
    again, wall_again, cpu_again = timed(reference_least_squares, *arguments)
    n = args.problems
    new_runs = first.runs_per_problem
    old_runs = float(old["runs"].mean())
    measurements = {
        "problems": n,
        "estimated_inputs": len(setup["estimated"]),
        "numba_threads": numba.get_num_threads(),
        "scale": setup["scale_source"],
        "old_scipy_per_problem": {
            "seconds_per_problem": round(old_wall / n, 3),
            "cpu_seconds_per_problem": round(old_cpu / n, 3),
            "runs_per_problem": round(old_runs, 1),
            "model_calls": int(old["evaluations"].sum() + old["jacobians"].sum()),
            "cost_sum": round(float(old["cost"].sum()), 5),
            "status_counts": {str(k): int(v) for k, v in old["status"].value_counts().items()},
        },
        "new_batched": {
            "seconds_per_problem": round(min(new_wall, wall_again) / n, 3),
            "seconds_per_problem_each_run": [round(new_wall / n, 3), round(wall_again / n, 3)],
            "cpu_seconds_per_problem": round(min(new_cpu, cpu_again) / n, 3),
            "runs_per_problem": round(new_runs, 1),
            "runs_asked_per_problem": round(float(first.estimates["runs"].mean()), 1),
            "evaluations_per_problem": round(float(first.estimates["evaluations"].mean()), 1),
            "model_calls": first.calls,
            "status_counts": {str(k): int(v)
                              for k, v in first.estimates["status"].value_counts().items()},
            "same_result_twice": bool(first.estimates.equals(again.estimates)),
        },
        "speedup_wall": round(old_wall / min(new_wall, wall_again), 2),
        "speedup_cpu": round(old_cpu / min(new_cpu, cpu_again), 2),
        "runs_ratio": round(old_runs / new_runs, 2),
        "new_against_old": agreement(first.estimates, old, setup),
    }
    if args.shifted:
        index = [setup["names"].index(k) for k in setup["estimated"]]
        low, high = setup["lower"][index], setup["upper"][index]
        shifted, _ = scipy_reference(*arguments, x0=0.5 * (low + high) + 0.01 * (high - low))
        measurements["old_shifted_start_against_old"] = agreement(shifted, old, setup)
    measurements["load_average_before"] = [round(v, 2) for v in load_before]
    measurements["load_average_after"] = [round(v, 2) for v in os.getloadavg()]
    record("bench_uq_reference", measurements)


if __name__ == "__main__":
    main()
