"""Sobol' analysis of a liver-sized design: SALib's per-output ``analyze`` against ours.

A synthetic model with the liver's sizes (d = 18 inputs, m = 12 outputs, N = 16384 base
samples, first and total order, 100 bootstrap resamples, conf_level 0.95) is sampled with
SALib's Saltelli scheme, and the same output array is analysed in the same process
- by ``SALib.analyze.sobol.analyze``, one output at a time (what ``sobol._analyze`` did),
- by :func:`metacirc.analysis.saltelli_estimators.saltelli_indices`, all outputs at once;
the ratio of the two times is what one network of the ensemble Sobol' stage saves, and
the largest absolute difference of any index or half-width shows the numbers agree. Needs
no study results.
"""

from __future__ import annotations

import sys
import time
import warnings
from pathlib import Path

import numpy as np
from SALib.analyze import sobol as sobol_analyze
from SALib.sample import sobol as sobol_sample

sys.path.insert(0, str(Path(__file__).resolve().parent))
from metacirc.analysis.saltelli_estimators import saltelli_indices
from metacirc.analysis.sobol import _bootstrap_seed
from metacirc.surrogates.threads import limit_threads
from record import record

INPUTS, OUTPUTS, BASE_SAMPLES, RESAMPLES, CONF_LEVEL, SEED = 18, 12, 16384, 100, 0.95, 1
KEYS = ("S1", "S1_conf", "ST", "ST_conf")


def liver_sized_outputs() -> tuple[dict, np.ndarray]:
    """A nonlinear model with interactions on a ``(d + 2)·N``-row Saltelli design."""
    problem = {"num_vars": INPUTS, "names": [f"x{j}" for j in range(INPUTS)],
               "bounds": [[0.0, 1.0]] * INPUTS}
    X = sobol_sample.sample(problem, BASE_SAMPLES, calc_second_order=False, seed=SEED)
    rng = np.random.default_rng(SEED)
    weights = rng.normal(size=(INPUTS, OUTPUTS)) * np.linspace(2.0, 0.05, INPUTS)[:, None]
    Y = np.sin(X @ weights) + 2.0 * X[:, :1] * X[:, 1:2] + (X**2) @ rng.random((INPUTS, OUTPUTS))
    return problem, Y


def salib(problem: dict, Y: np.ndarray, seed: int) -> dict[str, np.ndarray]:
    per_output = []
    for k in range(Y.shape[1]):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            per_output.append(sobol_analyze.analyze(
                problem, Y[:, k], calc_second_order=False, num_resamples=RESAMPLES,
                conf_level=CONF_LEVEL, seed=seed))
    return {key: np.array([S[key] for S in per_output]) for key in KEYS}


def main() -> None:
    limit_threads(1)
    problem, Y = liver_sized_outputs()
    seed = _bootstrap_seed(SEED)
    start = time.perf_counter()
    reference = salib(problem, Y, seed)
    salib_seconds = time.perf_counter() - start
    fast_runs = []
    for _ in range(3):
        start = time.perf_counter()
        fast = saltelli_indices(Y, INPUTS, False, seed, CONF_LEVEL, RESAMPLES)
        fast_runs.append(time.perf_counter() - start)
    fast_seconds = min(fast_runs)
    max_abs = max(float(np.max(np.abs(fast[key] - reference[key]))) for key in KEYS)
    record("bench_sobol_estimators", {
        "threads": 1,
        "inputs": INPUTS, "outputs": OUTPUTS, "base_samples": BASE_SAMPLES,
        "rows": len(Y), "resamples": RESAMPLES,
        "salib_seconds": round(salib_seconds, 3),
        "fast_seconds_best_of_3": round(fast_seconds, 3),
        "fast_seconds_runs": [round(t, 3) for t in fast_runs],
        "speedup": round(salib_seconds / fast_seconds, 1),
        "max_abs_difference": max_abs,
        "identical": all(np.array_equal(fast[key], reference[key]) for key in KEYS),
    })


if __name__ == "__main__":
    main()
