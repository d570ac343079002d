"""Benchmark: the NN ensemble (``nn_ensemble``) trained as one stacked network against its
members fitted one after another, and against one member alone, on Model 1 (liver).

Data, simulated here with the package: ``--train`` runs of a scrambled Sobol' design of
the model's sampled inputs (seed 20240601) and ``--test`` runs of another seed (20240602),
each kept where converged and physiological (:func:`metacirc.filtering.apply_filter`, as
the workflow's filter). Settings: the registry's ``nn_ensemble`` defaults (five 128-128-64
SiLU members, 10 % of the rows held out to calibrate the spread), one TensorFlow and one
BLAS thread (a fit job of the default study).

For every ensemble seed of ``--seeds`` (two: the run-to-run noise), on the same data:

- ``one_member``: the ``nn`` surrogate of member 0's seed on the ensemble's fitting rows
  (one member's fit as the old ensemble fitted it);
- ``sequential``: the members fitted one after another as ``nn`` surrogates from their
  seeds on the fitting rows, their spread calibrated on the held-out rows (what
  ``nn_ensemble`` did before the stacked fit);
- ``stacked``: ``nn_ensemble`` fitted as it is now (one stacked network).

Times are wall seconds and CPU seconds of this process (the machine may be shared: the
CPU time depends less on the other jobs than the wall time). Accuracy on the test set:
per ensemble, the lowest Q² and the worst 99th-percentile relative error over the outputs
(of the mean, and the worst single member), the calibrated 90 % interval's test coverage
(lowest and mean over the outputs), and how far each stacked member's test predictions
lie from the same member fitted alone (largest relative difference).

Run as ``python benchmarks/bench_ensemble.py [--train 4000] [--test 2000] [--seeds 1 2]``;
writes ``benchmarks/results/bench_ensemble.json``.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

sys.path.insert(0, str(Path(__file__).resolve().parent))
from metacirc.analysis.metrics import output_metrics
from metacirc.filtering import apply_filter
from metacirc.models import load_model
from metacirc.surrogates import build_surrogate
from metacirc.surrogates.calibration import SpreadCalibration
from metacirc.surrogates.ensemble import calibration_rows, member_seed
from metacirc.surrogates.registry import method_settings
from metacirc.surrogates.threads import limit_threads
from record import record
from workload import sobol_inputs

TRAIN_SEED, TEST_SEED = 20240601, 20240602
LEVEL = 0.9


def physiological_runs(model, n: int, seed: int) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Inputs and scalar outputs (physical units) of the converged, physiological runs of
    ``n`` scrambled Sobol' points of seed ``seed``."""
    table = sobol_inputs(model, n, seed=seed)
    result = model.simulate(table)
    kept, _ = apply_filter(result, model.space)
    keep = kept["physiological"].to_numpy()
    outputs = [o.name for o in model.space.scalar_outputs]
    return table.loc[keep].reset_index(drop=True), result.loc[keep, outputs].reset_index(drop=True)


def timed(fit: Callable[[], Any]) -> tuple[Any, float, float]:
    """``fit()``, its wall seconds and this process's CPU seconds."""
    wall, cpu = time.perf_counter(), time.process_time()
    value = fit()
    return value, time.perf_counter() - wall, time.process_time() - cpu


def accuracy(observed: pd.DataFrame, predicted: np.ndarray) -> dict[str, float]:
    """Lowest Q² and worst p99 relative error (over the outputs) of ``predicted``."""
    ids = np.arange(len(observed))
    rows = [output_metrics(observed[c].to_numpy(), predicted[:, k], ids)
            for k, c in enumerate(observed.columns)]  # fmt: skip
    return {"min_q2": min(r["q2"] for r in rows),
            "worst_p99_rel_error": max(r["p99_rel_error"] for r in rows)}  # fmt: skip


def coverage(observed: pd.DataFrame, mean: np.ndarray, half: np.ndarray) -> dict[str, float]:
    """Lowest and mean (over the outputs) test share inside ``mean ± half``."""
    inside = (np.abs(observed.to_numpy() - mean) <= half).mean(axis=0)
    return {"coverage_90_min": float(inside.min()), "coverage_90_mean": float(inside.mean())}


def summary(observed: pd.DataFrame, members: np.ndarray, half: np.ndarray) -> dict[str, Any]:
    """Accuracy of the mean and of the worst member, and the coverage of ``half``."""
    mean = members.mean(axis=0)
    each = [accuracy(observed, m) for m in members]
    return {
        "mean": accuracy(observed, mean),
        "worst_member": {"min_q2": min(a["min_q2"] for a in each),
                         "worst_p99_rel_error": max(a["worst_p99_rel_error"] for a in each)},
        **coverage(observed, mean, half),
    }  # fmt: skip


def one_seed(inputs, outputs, train, test, seed: int) -> dict[str, Any]:
    """The three fits of ensemble seed ``seed`` (module docstring) and their numbers."""
    settings = method_settings("nn_ensemble")
    member = {k: v for k, v in settings.items()
              if k not in ("members", "calibration_fraction", "sizes")}  # fmt: skip
    x, y = train
    x_test, y_test = test
    fit_rows, held_out = calibration_rows(len(x), settings["calibration_fraction"], seed)
    seeds = [member_seed(seed, k) for k in range(settings["members"])]

    def nn(member_seed_: int):
        return build_surrogate("nn", inputs, outputs, member, seed=member_seed_, threads=1).fit(
            x.iloc[fit_rows], y.iloc[fit_rows]
        )

    one, one_wall, one_cpu = timed(lambda: nn(seeds[0]))

    def sequential():
        members = [nn(s) for s in seeds]
        cal = np.stack([m.predict(x.iloc[held_out]).to_numpy() for m in members])
        calibration = SpreadCalibration.fit(cal.mean(axis=0), cal.std(axis=0, ddof=1),
                                            y.iloc[held_out].to_numpy())  # fmt: skip
        return members, calibration

    (old, calibration), old_wall, old_cpu = timed(sequential)
    new, new_wall, new_cpu = timed(
        lambda: build_surrogate("nn_ensemble", inputs, outputs, seed=seed, threads=1).fit(x, y)
    )

    old_members = np.stack([m.predict(x_test).to_numpy() for m in old])
    new_members = np.stack([f.to_numpy() for f in new.predict_members(x_test)])
    old_half = calibration.half_width(old_members.std(axis=0, ddof=1), LEVEL)
    low, high = new.predict_interval(x_test, LEVEL)
    new_half = ((high - low) / 2).to_numpy()
    difference = np.abs(new_members - old_members) / np.abs(old_members)
    result = {
        "seed": seed,
        "one_member": {
            "wall_s": round(one_wall, 2),
            "cpu_s": round(one_cpu, 2),
            "epochs": int(one.info["epochs"]),
            **accuracy(y_test, one.predict(x_test).to_numpy()),
        },
        "sequential": {
            "wall_s": round(old_wall, 2),
            "cpu_s": round(old_cpu, 2),
            "member_epochs": [int(m.info["epochs"]) for m in old],
            **summary(y_test, old_members, old_half),
        },
        "stacked": {
            "wall_s": round(new_wall, 2),
            "cpu_s": round(new_cpu, 2),
            "member_epochs": new.info["member_epochs"],
            **summary(y_test, new_members, new_half),
        },
        "stacked_vs_alone_max_rel_difference": float(f"{difference.max():.2e}"),
        "stacked_vs_alone_p99_rel_difference": float(f"{np.quantile(difference, 0.99):.2e}"),
    }
    for kind in ("wall", "cpu"):
        base = result["one_member"][f"{kind}_s"]
        result[f"{kind}_ratio_stacked_to_one_member"] = round(
            result["stacked"][f"{kind}_s"] / base, 3
        )
        result[f"{kind}_ratio_sequential_to_one_member"] = round(
            result["sequential"][f"{kind}_s"] / base, 3
        )
        result[f"{kind}_speedup_stacked_vs_sequential"] = round(
            result["sequential"][f"{kind}_s"] / result["stacked"][f"{kind}_s"], 3
        )
    print(result, flush=True)
    return result


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--train", type=int, default=4000, help="training runs simulated")
    parser.add_argument("--test", type=int, default=2000, help="test runs simulated")
    parser.add_argument("--seeds", type=int, nargs="+", default=[1, 2], help="ensemble seeds")
    args = parser.parse_args()

    load_before = os.getloadavg()[0]
    limit_threads(1)
    from metacirc.surrogates.tensorflow_setup import configure_tensorflow

    configure_tensorflow(1)
    model = load_model("liver")
    start = time.perf_counter()
    train = physiological_runs(model, args.train, TRAIN_SEED)
    test = physiological_runs(model, args.test, TEST_SEED)
    simulate_s = time.perf_counter() - start
    inputs, outputs = list(model.sampled_inputs), list(train[1].columns)
    runs = [one_seed(inputs, outputs, train, test, seed) for seed in args.seeds]
    mean = {key: round(float(np.mean([r[key] for r in runs])), 3) for key in runs[0]
            if key.endswith(("_to_one_member", "_vs_sequential"))}  # fmt: skip
    record(
        "bench_ensemble",
        {
            "model": "liver",
            "train_runs": args.train,
            "test_runs": args.test,
            "train_rows_kept": len(train[0]),
            "test_rows_kept": len(test[0]),
            "simulate_s": round(simulate_s, 1),
            "settings": method_settings("nn_ensemble"),
            "threads": 1,
            "mean_over_seeds": mean,
            "runs": runs,
            "load_average_before": round(load_before, 2),
            "load_average_after": round(os.getloadavg()[0], 2),
        },
    )


if __name__ == "__main__":
    main()
