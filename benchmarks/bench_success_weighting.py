"""What the adaptive design's success weighting saves on a model whose runs fail: Model 1.

Issue 20, item 3: "the probability that a candidate fails or leaves the physiological
ranges lowers its score, because a failed run costs as much as a good one". On Model 2 and
on ModularCirc's Naghavi model almost every run lands in the training pool, so the
weighting had nothing to save there. Model 1 (``liver``, the default study's entry, its
filter) is the built-in model whose runs do leave the pool: in the default study 8.4 % of
the Saltelli runs violate a constraint and about 6 % more fall outside the physiological
ranges.

For each of ``--seeds`` replicates, three adaptive designs with the same seeds
(:func:`metacirc.design_efficiency.adaptive_design`; wave 0 ``--initial`` Sobol' runs, then waves of
``--batch``, budget ``--budget``, 4,096 candidates), which differ in ``success_power``: one
as the workflow runs it (``weighted``, 1: the random-forest classifier's probability that a
run lands in the pool multiplies each candidate's score), one with that probability's square
root (``tempered``, 0.5: a candidate with a chance of 0.5 keeps 71 % of its score instead of
half, so more runs reach the pool's edge), one without it (``unweighted``, 0: every candidate
scored as if its run were sure to land). Wave 0 is the same Sobol' design in all three.
Beside them, a scrambled-Sobol' design of the budget (its seed per replicate).

Measured per replicate: the share of the runs of waves 1.. that land in the pool (the
weighting's direct effect), the pool rows among the budget's runs, and the study's NN
(``nn``, 1 thread, seeded per replicate) trained on those pool rows and scored on one
independent test set (``--test-runs`` Sobol' runs of a seed of their own, their pool
rows): the lowest Q² and the worst p99 relative error
(:func:`metacirc.design_efficiency.score_runs`). Per variant the median and min/max over
the replicates, and over every NN seed of every replicate. For seed 0, where the weighted
design's worst p99 output errs (:func:`pool_edge`): the test points split by their chance
of landing in the pool, the p99 error and the distance to the nearest training run on each
part, weighted and tempered against Sobol'. And how much of a difference between two
designs is the NN's own seed (:func:`nn_seed_spread`): each design of each replicate scored
again with ``--nn-seeds`` other NN seeds, the same runs.

Run from the repository root: ``python benchmarks/bench_success_weighting.py`` (about
11 minutes on 2 cores; ``--seeds 1 --budget 500`` for a small check). Writes
``benchmarks/results/bench_success_weighting.json``.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_designs import Study, plain
from metacirc.adaptive import AdaptiveSettings
from metacirc.design_efficiency import adaptive_design, score_runs
from metacirc.sampling import point_set_design
from metacirc.study.seeds import derive_seed
from metacirc.surrogates.threads import limit_threads
from record import record

NAME = "bench_success_weighting"
ENTRY = "liver"
#: the designs compared, by their ``success_power``
VARIANTS = {"weighted": 1.0, "unweighted": 0.0, "tempered": 0.5}


def seed_of(study: Study, *labels: object) -> int:
    return derive_seed(study.config["seed"], NAME, *map(str, labels))


def measure(study: Study, runs: pd.DataFrame, test: pd.DataFrame, replicate: int,
            later_waves: np.ndarray) -> dict[str, Any]:
    """Pool share of the later waves' runs, and the NN on the pool rows of ``runs``."""
    pool = study.in_pool(runs)
    found = score_runs(study.space, runs, test, study.train_on, "nn", None,
                       seed_of(study, "nn", replicate), threads=1)
    statuses = runs.loc[later_waves, "status"].value_counts().to_dict()
    return {"later_runs": int(later_waves.sum()),
            "later_pool_share": round(float(pool[later_waves].mean()), 4),
            "later_statuses": {str(k): int(v) for k, v in statuses.items()},
            **{k: found[k] for k in ("runs", "pool", "lowest_q2", "lowest_q2_output",
                                     "worst_p99", "worst_p99_output", "q2", "p99")}}


def nn_seed_spread(study: Study, runs: pd.DataFrame, test: pd.DataFrame, replicate: int,
                   seeds: int) -> dict[str, Any]:
    """The lowest Q² and worst p99 of the NN on the pool rows of ``runs`` with ``seeds``
    NN seeds other than the replicate's (the same runs, the same test set)."""
    found = [score_runs(study.space, runs, test, study.train_on, "nn", None,
                        seed_of(study, "nn", replicate, "other", j), threads=1)
             for j in range(seeds)]
    return {"lowest_q2": [f["lowest_q2"] for f in found],
            "worst_p99": [f["worst_p99"] for f in found],
            "worst_p99_output": [f["worst_p99_output"] for f in found]}


def pool_edge(study: Study, designs: dict[str, pd.DataFrame], test: pd.DataFrame,
              replicate: int, output: str, edge: float = 0.7) -> dict[str, Any]:
    """Where each design's NN is worst: the test points split by their chance of landing
    in the pool (a random forest on the runs of every design given, :data:`edge` the
    split), per design the 99th-percentile relative error of ``output`` on each part and
    the median distance (unit box) from a test point to the nearest training run."""
    from metacirc.adaptive import success_probability
    from metacirc.surrogates.registry import build_surrogate

    every = pd.concat(list(designs.values()), ignore_index=True)
    chance = success_probability(study.unit(every), study.in_pool(every), study.unit(test),
                                 seed_of(study, "edge", replicate))
    low = chance < edge
    outputs = [o.name for o in study.space.scalar_outputs]
    found: dict[str, Any] = {"output": output, "edge": edge, "test_points_below": int(low.sum()),
                             "test_points": len(test)}
    for label, runs in designs.items():
        train = runs.loc[study.in_pool(runs)]
        surrogate = build_surrogate("nn", study.space.sampled_inputs, outputs, None,
                                    seed=seed_of(study, "nn", replicate), threads=1)
        surrogate.fit(train[study.inputs], train[outputs])
        observed = test[output].to_numpy(float)
        error = np.abs(surrogate.predict(test[study.inputs])[output].to_numpy() - observed)
        error /= np.abs(observed)
        distance = np.sqrt(((study.unit(test)[:, None] - study.unit(train)[None]) ** 2)
                           .sum(axis=2)).min(axis=1)
        worst = error >= np.quantile(error, 0.99)
        found[label] = {
            "p99_below": float(np.quantile(error[low], 0.99)),
            "p99_above": float(np.quantile(error[~low], 0.99)),
            "median_distance_below": float(np.median(distance[low])),
            "median_distance_above": float(np.median(distance[~low])),
            "worst_1pct_mean_chance": float(chance[worst].mean()),
            "worst_1pct_median_value": float(np.median(observed[worst])),
        }
    found["mean_chance"] = float(chance.mean())
    found["median_value"] = float(np.median(test[output]))
    return found


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    parser.add_argument("--seeds", type=int, default=3)
    parser.add_argument("--budget", type=int, default=1000)
    parser.add_argument("--initial", type=int, default=250)
    parser.add_argument("--batch", type=int, default=250)
    parser.add_argument("--test-runs", type=int, default=2048)
    parser.add_argument("--nn-seeds", type=int, default=3,
                        help="other NN seeds per design, for the NN's own spread")
    args = parser.parse_args(argv)
    os.environ.setdefault("TF_CPP_MIN_LOG_LEVEL", "2")
    limit_threads(1)
    from metacirc.surrogates.tensorflow_setup import configure_tensorflow

    configure_tensorflow(1)
    started = time.perf_counter()
    study = Study(ENTRY)
    settings = AdaptiveSettings(initial=args.initial, batch=args.batch, budget=args.budget)
    test_runs = study.simulate(point_set_design(study.space, "sobol", args.test_runs,
                                                seed_of(study, "test")))
    test = test_runs.loc[study.in_pool(test_runs)].reset_index(drop=True)
    print(f"test set: {len(test)} pool rows of {len(test_runs)} runs", flush=True)

    rows: list[dict[str, Any]] = []
    waves_out: dict[str, list[dict[str, Any]]] = {}
    edge: dict[str, Any] = {}
    for k in range(args.seeds):
        designs = {}
        for variant, power in VARIANTS.items():
            start = time.perf_counter()
            runs, waves, _ = adaptive_design(
                study.space, replace(settings, success_power=power), study.simulate, test,
                study.train_on, lambda wave, k=k: seed_of(study, "adaptive", k, wave),
                lambda line: None, k)
            designs[variant] = runs
            later = (runs["wave"] > 0).to_numpy()
            row = {"variant": variant, "success_power": power, "seed": k,
                   **measure(study, runs, test, k, later),
                   "seconds": round(time.perf_counter() - start, 1),
                   "other_nn_seeds": nn_seed_spread(study, runs, test, k, args.nn_seeds)}
            rows.append(row)
            waves_out[f"{variant}_{k}"] = plain(waves[["wave", "runs", "pool_runs",
                                                       "mean_success_probability"]]
                                                .to_dict(orient="records"))
            print(f"{variant} seed {k}: later waves {row['later_pool_share']:.1%} in the pool, "
                  f"pool {row['pool']} of {row['runs']}, lowest Q2 {row['lowest_q2']:.6f}, "
                  f"worst p99 {row['worst_p99']:.4%}", flush=True)
        sobol = study.simulate(point_set_design(study.space, "sobol", args.budget,
                                                seed_of(study, "sobol", k)))
        later = np.arange(len(sobol)) >= args.initial  # the rows a later wave would hold
        rows.append({"variant": "sobol", "success_power": None, "seed": k,
                     **measure(study, sobol, test, k, later),
                     "other_nn_seeds": nn_seed_spread(study, sobol, test, k, args.nn_seeds),
                     "seconds": None})
        if k == 0:  # where the weighted design's worst p99 output errs (the pool's edge)
            worst = next(row["worst_p99_output"] for row in rows
                         if row["variant"] == "weighted" and row["seed"] == k)
            edge = pool_edge(study, {"weighted": designs["weighted"],
                                     "tempered": designs["tempered"], "sobol": sobol}, test,
                             k, worst)
            print(f"seed 0, {worst} by the chance of landing in the pool: {edge}", flush=True)
        print(f"sobol seed {k}: pool {rows[-1]['pool']} of {args.budget}, lowest Q2 "
              f"{rows[-1]['lowest_q2']:.6f}", flush=True)

    frame = pd.DataFrame(rows)
    summary = []
    for variant, group in frame.groupby("variant", sort=False):
        entry: dict[str, Any] = {"variant": variant, "seeds": len(group)}
        for metric in ("later_pool_share", "pool", "lowest_q2", "worst_p99"):
            values = group[metric].to_numpy(float)
            entry[metric] = {"median": float(np.median(values)), "min": float(values.min()),
                             "max": float(values.max())}
            if metric in ("lowest_q2", "worst_p99"):  # every NN seed of every replicate
                every = np.concatenate([values, *(np.asarray(o[metric], float)
                                                  for o in group["other_nn_seeds"])])
                entry[f"{metric}_every_nn_seed"] = {
                    "fits": len(every), "median": float(np.median(every)),
                    "min": float(every.min()), "max": float(every.max())}
        summary.append(entry)
    for entry in summary:
        print(entry, flush=True)
    record(NAME, plain({
        "model": ENTRY,
        "adaptive_settings": {"initial": args.initial, "batch": args.batch,
                              "budget": args.budget, "candidates": settings.candidates,
                              "train_on": study.train_on},
        "test_set": {"scheme": "sobol", "runs": len(test_runs), "pool_rows": len(test),
                     "pool_share": round(len(test) / len(test_runs), 4)},
        "summary": summary,
        "per_seed": frame.to_dict(orient="records"),
        "waves": waves_out,
        "pool_edge_seed_0": edge,
        "seconds": round(time.perf_counter() - started, 1),
    }))


if __name__ == "__main__":
    main()
