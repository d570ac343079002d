"""What the model benchmarks share: the input batch and the batched-solver timing.

Each benchmark times its model on the same kind of batch (scrambled Sobol' points over the
sampled inputs) in the same way: a small warm-up call (numba compile or cache load), the
whole batch on all numba threads, then a quarter of it on one thread, so the thread
scaling is measured in the same process.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numba
import numpy as np
import pandas as pd
from scipy.stats import qmc


def sobol_inputs(model, n: int, seed: int = 20240601) -> pd.DataFrame:
    """``n`` scrambled Sobol' points scaled to the bounds of the model's sampled inputs."""
    inputs = model.sampled_inputs
    unit = qmc.Sobol(d=len(inputs), scramble=True, seed=seed).random(n)
    low = np.array([p.low for p in inputs])
    high = np.array([p.high for p in inputs])
    return pd.DataFrame(low + unit * (high - low), columns=[p.name for p in inputs])


def timed_simulate(model, table: pd.DataFrame) -> tuple[pd.DataFrame, float]:
    """``model.simulate(table)`` and its wall time in s."""
    start = time.perf_counter()
    result = model.simulate(table)
    return result, time.perf_counter() - start


@dataclass
class BatchedTiming:
    """Timing of one batch: results, threads, wall time, rates (runs/s)."""

    result: pd.DataFrame
    threads: int
    warmup_s: float
    batched_s: float
    runs_per_s: float
    runs_per_s_one_thread: float

    def summary(self) -> dict[str, float | int]:
        return {
            "numba_threads": self.threads,
            "warmup_compile_or_cache_load_s": round(self.warmup_s, 3),
            "batched_wall_s": round(self.batched_s, 3),
            "runs_per_s": round(self.runs_per_s, 1),
            "runs_per_s_one_thread": round(self.runs_per_s_one_thread, 1),
            "status_counts": self.result["status"].value_counts().to_dict(),
        }


def time_batched(model, table: pd.DataFrame) -> BatchedTiming:
    """Warm up, time ``table`` on all numba threads, then a quarter of it on one thread."""
    _, warmup_s = timed_simulate(model, table.iloc[:8])
    threads = numba.get_num_threads()
    result, batched_s = timed_simulate(model, table)
    numba.set_num_threads(1)
    try:
        part = table.iloc[: max(len(table) // 4, 1)]
        _, single_s = timed_simulate(model, part)
    finally:
        numba.set_num_threads(threads)
    return BatchedTiming(
        result, threads, warmup_s, batched_s, len(table) / batched_s, len(part) / single_s
    )
