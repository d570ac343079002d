"""Which rule picks the Naghavi model's runs best: five acquisition rules on cached runs.

Issue 20, item 4's target on ``examples/naghavi`` (512 adaptive runs as accurate as 1,024
scrambled-Sobol' runs) was missed by the workflow's rule (``bench_designs_naghavi.py``).
This benchmark asks whether another rule would meet it, without a new 0D run: every rule
picks its runs from a finite pool of runs already simulated (pool-based active learning),
the Sobol' designs of ``bench_designs_naghavi.py``'s cache (``--cache``: three replicates of
1,024 runs, 3,072 in all, none in the test set). For replicate ``k`` each rule starts
from the first 128 runs of replicate ``k``'s Sobol' design (the same runs for every rule)
and adds waves of 64 until 512 runs, as the workflow's adaptive design does; each wave
fits the workflow's GP emulator (:func:`metacirc.adaptive.fit_wave_emulator`, on at most
500 runs) and scores every unused pool run. The rules:

- ``alc``: the workflow's rule (:mod:`metacirc.adaptive`): ALC (Cohn 1996) over a uniform
  reference set, ranked batch-mode selection (Cardoso et al. 2017);
- ``alc_batch``: ALC with each pick conditioned on the picks before it (the GP's posterior
  covariance updated by rank one per pick, exact for a GP since its variance does not
  depend on the outputs), no diversity term: the batch version of ALC without ranked
  batch's weight ``α``, which is about 0.9 for these pools;
- ``eigf``: expected improvement for global fit (Lam and Notz 2008),
  ``(μ(x) − y(x_nearest))² + σ²(x)`` in standardised units summed over the outputs: large
  where the response changes fast as well as where the GP is unsure; ranked batch;
- ``loo_voronoi``: the GP's leave-one-out residual of each run (closed form), summed over
  the outputs, times the squared distance to that nearest run (the cross-validation
  Voronoi rule of Xu et al. 2014); ranked batch;
- ``random``: uniform random picks from the pool (a lower reference).

The study's NN (``nn``, its default settings, 1 thread, the seed of replicate ``k`` in
``bench_designs_naghavi.py``) is trained on each rule's 512 runs and scored on the cached
independent test set (512 Sobol' runs of their own seed). Beside them: the NN on 512 and
1,024 runs of each replicate's Sobol' design (the cached predictions of
``bench_designs_naghavi.py``), and, for replicate 0's Sobol' designs, the NN refitted
with three other seeds: how much of the difference between designs is the network's own
seed.

Run from the repository root after ``bench_designs_naghavi.py`` filled its cache:

    python benchmarks/bench_acquisition_naghavi.py --cache /work/naghavi_runs

(about 13 minutes on 2 cores with ``--processes 2``; it exits with status 77 when the cache
lacks the runs). Writes ``benchmarks/results/bench_acquisition_naghavi.json``.
``--errors-only`` (seconds, no fit) writes where the cached NNs of
``bench_designs_naghavi.py`` err, ``bench_acquisition_naghavi_errors.json``: the share of
``lv_pressure_min``'s squared error on the worst 5 % of test points, per design.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

sys.path.insert(0, str(Path(__file__).resolve().parent))
from metacirc.adaptive import REFERENCE_POINTS, WaveEmulator, fit_wave_emulator, ranked_batch
from metacirc.io import read_table
from metacirc.surrogates.threads import limit_threads
from record import record

NAME = "bench_acquisition_naghavi"
EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "naghavi"
RULES = ("alc", "alc_batch", "eigf", "loo_voronoi", "random")
START, WAVE, BUDGET = 128, 64, 512  # the example's adaptive design: initial, batch, budget
EMULATOR_RUNS = 500
NEAR_FACE = 0.05
NOISE_SEEDS = (1, 2, 3)


def _blocks(folder: Path) -> pd.DataFrame:
    parts = [read_table(path) for path in sorted(folder.glob("block_*.parquet"))]
    return pd.concat(parts, ignore_index=True) if parts else pd.DataFrame()


def load(cache: Path, replicates: int) -> tuple[pd.DataFrame, pd.DataFrame]:
    """The test set's ``ok`` rows and the pool: the ``ok`` runs of every replicate's Sobol'
    design, with ``replicate`` and ``position`` (the row in its design)."""
    test = _blocks(cache / "test")
    parts = []
    for k in range(replicates):
        runs = _blocks(cache / f"sobol_{k}")
        if len(runs) < 1024:
            raise FileNotFoundError(f"{cache / f'sobol_{k}'}: {len(runs)} of 1,024 runs")
        parts.append(runs.assign(replicate=k, position=np.arange(len(runs))))
    pool = pd.concat(parts, ignore_index=True)
    return (test.loc[test["status"] == "ok"].reset_index(drop=True),
            pool.loc[pool["status"] == "ok"].reset_index(drop=True))


def loo_squared_residuals(emulator: WaveEmulator) -> np.ndarray:
    """Each training run's squared leave-one-out residual, standardised units summed over
    the outputs: ``(K⁻¹y)_i / (K⁻¹)_ii`` per output (Rasmussen and Williams 2006, 5.12)."""
    from scipy.linalg import solve_triangular

    total = 0.0
    for model in emulator.models:
        inverse = solve_triangular(model.L_, np.eye(len(model.L_)), lower=True)
        residual = model.alpha_.ravel() / (inverse**2).sum(axis=0)
        total = total + residual**2
    return np.asarray(total)


def alc_batch(emulator: WaveEmulator, candidates: np.ndarray, reference: np.ndarray,
              size: int) -> np.ndarray:
    """``size`` picks, each maximising ALC given the picks before it (rank-one updates)."""
    from scipy.linalg import solve_triangular

    blocks = []
    for model in emulator.models:
        kernel, train, lower = model.kernel_, model.X_train_, model.L_
        a_c = solve_triangular(lower, kernel(train, candidates), lower=True)
        a_r = solve_triangular(lower, kernel(train, reference), lower=True)
        blocks.append([kernel(reference, candidates) - a_r.T @ a_c,
                       kernel(candidates) - a_c.T @ a_c])
    picks: list[int] = []
    for _ in range(size):
        gain = np.zeros(len(candidates))
        for cross, own in blocks:
            gain += (cross**2).mean(axis=0) / np.maximum(np.diag(own), 1e-12)
        gain[picks] = -np.inf
        pick = int(np.argmax(gain))
        picks.append(pick)
        for block in blocks:
            cross, own = block
            column = own[:, pick].copy()
            variance = max(column[pick], 1e-12)
            block[0] = cross - np.outer(cross[:, pick], column) / variance
            block[1] = own - np.outer(column, column) / variance
    return np.asarray(picks)


def pick_wave(rule: str, emulator: WaveEmulator, unit_runs: np.ndarray,
              values: pd.DataFrame, candidates: np.ndarray,
              rng: np.random.Generator) -> np.ndarray:
    """Indices into ``candidates`` of the next :data:`WAVE` runs by ``rule``; ``values``:
    the outputs of the runs at ``unit_runs``."""
    if rule == "random":
        return rng.choice(len(candidates), WAVE, replace=False)
    reference = rng.random((REFERENCE_POINTS, candidates.shape[1]))
    if rule == "alc_batch":
        return alc_batch(emulator, candidates, reference, WAVE)
    if rule == "alc":
        score = emulator.variance_reduction(candidates, reference)
    else:
        distance = np.sqrt(((candidates[:, None, :] - unit_runs[None]) ** 2).sum(axis=2))
        nearest = distance.argmin(axis=1)
        if rule == "eigf":
            mean, sd = emulator.predict(candidates)
            observed = values[emulator.outputs].to_numpy(float)
            score = ((((mean - observed[nearest]) / emulator.scale) ** 2)
                     + (sd / emulator.scale) ** 2).sum(axis=1)
        elif rule == "loo_voronoi":
            score = loo_squared_residuals(emulator)[nearest] * distance.min(axis=1) ** 2
        else:
            raise ValueError(f"rule {rule!r}; allowed: {list(RULES)}")
    return ranked_batch(candidates, score / score.max(), np.ones(len(candidates)), unit_runs,
                        WAVE)


def nn_score(inputs: list[str], outputs: list[str], space: Any, train: pd.DataFrame,
             test: pd.DataFrame, seed: int) -> dict[str, Any]:
    from bench_designs_naghavi import score
    from metacirc.surrogates.registry import build_surrogate

    surrogate = build_surrogate("nn", space.sampled_inputs, outputs, None, seed=seed,
                                threads=1)
    surrogate.fit(train[inputs], train[outputs])
    predicted = surrogate.predict(test[inputs])[outputs].reset_index(drop=True)
    found = score(test, predicted, outputs)
    return {k: found[k] for k in ("lowest_q2", "lowest_q2_output", "worst_p99", "q2")}


def run_rule(cache: Path, replicates: int, rule: str, replicate: int) -> dict[str, Any]:
    """One rule's 512 runs for one replicate, and its NN's scores."""
    os.environ.setdefault("TF_CPP_MIN_LOG_LEVEL", "2")
    limit_threads(1)
    from bench_designs_naghavi import NaghaviStudy
    from metacirc.surrogates.tensorflow_setup import configure_tensorflow

    configure_tensorflow(1)
    started = time.perf_counter()
    study = NaghaviStudy(1)
    test, pool = load(cache, replicates)
    unit = study.unit(pool)
    chosen = list(np.flatnonzero((pool["replicate"] == replicate)
                                 & (pool["position"] < START)))
    rng = np.random.default_rng([replicate, RULES.index(rule)])
    while len(chosen) < BUDGET:
        fitted = np.asarray(chosen)
        if len(fitted) > EMULATOR_RUNS:  # the workflow's cap, a seeded subset beyond
            fitted = np.sort(rng.choice(fitted, EMULATOR_RUNS, replace=False))
        emulator = fit_wave_emulator(unit[fitted], pool.iloc[fitted][study.outputs],
                                     int(rng.integers(2**31)))
        unused = np.setdiff1d(np.arange(len(pool)), chosen)
        picks = pick_wave(rule, emulator, unit[chosen], pool.iloc[chosen][study.outputs],
                          unit[unused], rng)
        chosen += unused[picks].tolist()
    picked = unit[chosen[START:]]
    found = nn_score(study.inputs, study.outputs, study.space, pool.iloc[chosen], test,
                     study.nn_seed(replicate))
    return {"rule": rule, "replicate": replicate, **found,
            "near_face_share": round(float((np.minimum(picked, 1 - picked).min(axis=1)
                                            < NEAR_FACE).mean()), 4),
            "mean_2|u-0.5|": round(float((2 * np.abs(picked - 0.5)).mean()), 4),
            "seconds": round(time.perf_counter() - started, 1)}


def seed_noise(cache: Path, replicates: int, runs: int) -> list[dict[str, Any]]:
    """Replicate 0's Sobol' design at ``runs``, its NN refitted with :data:`NOISE_SEEDS`."""
    os.environ.setdefault("TF_CPP_MIN_LOG_LEVEL", "2")
    limit_threads(1)
    from bench_designs_naghavi import NaghaviStudy
    from metacirc.surrogates.tensorflow_setup import configure_tensorflow

    configure_tensorflow(1)
    study = NaghaviStudy(1)
    test, pool = load(cache, replicates)
    train = pool.loc[(pool["replicate"] == 0) & (pool["position"] < runs)]
    return [{"runs": runs, "nn_seed": seed,
             **nn_score(study.inputs, study.outputs, study.space, train, test, seed)}
            for seed in NOISE_SEEDS]


def cached_sobol(cache: Path, replicates: int, test: pd.DataFrame) -> list[dict[str, Any]]:
    """The NN on 512 and 1,024 Sobol' runs per replicate, from the cached predictions."""
    from bench_designs_naghavi import score

    outputs = ["lv_pressure_min", "lv_pressure_max", "lv_pressure_mean", "lv_pressure_range"]
    rows = []
    for k in range(replicates):
        for n in (512, 1024):
            path = cache / "predictions" / f"sobol_{k}_{n}.parquet"
            if path.is_file():
                found = score(test, read_table(path), outputs)
                rows.append({"rule": f"sobol_{n}", "replicate": k,
                             **{key: found[key] for key in ("lowest_q2", "lowest_q2_output",
                                                            "worst_p99", "q2")}})
    return rows


def error_concentration(cache: Path, replicates: int, test: pd.DataFrame,
                        output: str = "lv_pressure_min", share: float = 0.05) -> dict[str, Any]:
    """Where the NN errs, from the cached test-set predictions of
    ``bench_designs_naghavi.py`` (no fit): per design, the share of the squared error of
    ``output`` held by the ``share`` of test points with the largest one, and how many of
    those points are also among replicate 0's 1,024-run Sobol' design's; per input, the mean
    unit coordinate of that design's worst points (uniform: 0.5)."""
    from bench_designs_naghavi import NaghaviStudy

    study = NaghaviStudy(1)
    observed = test[output].to_numpy(float)
    count = max(1, round(share * len(test)))
    worst: dict[str, np.ndarray] = {}
    held: dict[str, float] = {}
    for k in range(replicates):
        for label in (f"sobol_{k}_512", f"sobol_{k}_1024", f"adaptive_{k}_512"):
            path = cache / "predictions" / f"{label}.parquet"
            if not path.is_file():
                continue
            squared = (read_table(path)[output].to_numpy(float) - observed) ** 2
            order = np.argsort(squared)[::-1]
            worst[label] = order[:count]
            held[label] = round(float(squared[order[:count]].sum() / squared.sum()), 4)
    reference = "sobol_0_1024"
    if reference not in worst:
        return {}
    unit = study.unit(test)[worst[reference]].mean(axis=0)
    return {"output": output, "share_of_test_points": share, "points": count,
            "share_of_squared_error": held,
            f"points_shared_with_{reference}": {
                label: int(np.intersect1d(points, worst[reference]).size)
                for label, points in worst.items()},
            f"mean_unit_coordinate_of_{reference}_worst": {
                name: round(float(v), 3) for name, v in zip(study.inputs, unit, strict=True)}}


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    parser.add_argument("--cache", type=Path,
                        default=EXAMPLE / "results" / "naghavi_adaptive" / "bench_designs_naghavi",
                        help="the cache of bench_designs_naghavi.py (default: its default)")
    parser.add_argument("--replicates", type=int, default=3)
    parser.add_argument("--rules", nargs="+", default=list(RULES), choices=RULES)
    parser.add_argument("--processes", type=int, default=2)
    parser.add_argument("--errors-only", action="store_true",
                        help="only where the cached NNs err (no fit, seconds): "
                             f"benchmarks/results/{NAME}_errors.json")
    args = parser.parse_args(argv)
    try:
        test, _ = load(args.cache, args.replicates)
    except FileNotFoundError as error:
        print(f"skipped: {error} (run bench_designs_naghavi.py --cache {args.cache} first)")
        raise SystemExit(77) from None
    if args.errors_only:
        found = error_concentration(args.cache, args.replicates, test)
        print(json.dumps(found, indent=1), flush=True)
        record(f"{NAME}_errors", found)
        return
    started = time.perf_counter()
    jobs = [(rule, k) for k in range(args.replicates) for rule in args.rules]
    rows: list[dict[str, Any]] = []
    with ProcessPoolExecutor(args.processes) as executor:
        noise = [executor.submit(seed_noise, args.cache, args.replicates, n) for n in (512, 1024)]
        futures = {executor.submit(run_rule, args.cache, args.replicates, rule, k): (rule, k)
                   for rule, k in jobs}
        for future, (rule, k) in futures.items():
            row = future.result()
            rows.append(row)
            print(f"{rule} replicate {k}: lowest Q2 {row['lowest_q2']:.4f}, worst p99 "
                  f"{row['worst_p99']:.2%}, near a face {row['near_face_share']:.0%}, "
                  f"{row['seconds']} s", flush=True)
        noise_rows = [row for future in noise for row in future.result()]
    rows += cached_sobol(args.cache, args.replicates, test)
    frame = pd.DataFrame(rows)
    summary = []
    for rule, group in frame.groupby("rule", sort=False):
        entry: dict[str, Any] = {"rule": rule, "replicates": len(group)}
        for metric in ("lowest_q2", "worst_p99"):
            values = group[metric].to_numpy(float)
            entry[metric] = {"median": float(np.median(values)), "min": float(values.min()),
                             "max": float(values.max())}
        if "near_face_share" in group and group["near_face_share"].notna().any():
            entry["near_face_share_median"] = float(group["near_face_share"].median())
        summary.append(entry)
        print(json.dumps(entry), flush=True)
    print(pd.DataFrame(noise_rows)[["runs", "nn_seed", "lowest_q2", "worst_p99"]]
          .to_string(), flush=True)
    record(NAME, json.loads(json.dumps({
        "cache": str(args.cache),
        "design": {"start": START, "wave": WAVE, "budget": BUDGET,
                   "emulator_runs": EMULATOR_RUNS,
                   "pool": "the ok runs of the cached Sobol' designs (3 x 1,024)"},
        "summary": summary,
        "per_replicate": frame.to_dict(orient="records"),
        "nn_seed_noise_on_sobol_replicate_0": noise_rows,
        "seconds": round(time.perf_counter() - started, 1),
    }, default=float)))


if __name__ == "__main__":
    main()
