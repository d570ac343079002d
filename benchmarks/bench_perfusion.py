"""Benchmark: Model 3 (perfusion) simulations per second on batches from its input space.

Draws a scrambled Sobol' design (seeded) over the sampled inputs, compiles the numba
kernels on a small batch, then times ``Model.simulate`` on the full batch a few times and
records the best and median wall times, the simulations per second and the cost of one
simulation. Run as ``python benchmarks/bench_perfusion.py [--batch 4096] [--repeats 3]``.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numba
import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from metacirc.models import load_model
from record import record
from workload import sobol_inputs, timed_simulate


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--batch", type=int, default=4096, help="samples per batch")
    parser.add_argument("--repeats", type=int, default=3, help="timed repetitions")
    args = parser.parse_args()

    model = load_model("perfusion")
    table = sobol_inputs(model, args.batch)
    _, warmup_s = timed_simulate(model, table.iloc[:8])

    times = []
    for _ in range(args.repeats):
        start = time.perf_counter()
        result = model.simulate(table)
        times.append(time.perf_counter() - start)
    best = min(times)
    ok = int((result["status"] == "ok").sum())
    record(
        "bench_perfusion",
        {
            "batch_size": args.batch,
            "repeats": args.repeats,
            "numba_threads": numba.get_num_threads(),
            "warmup_compile_or_cache_load_s": round(warmup_s, 3),
            "best_batch_s": round(best, 4),
            "median_batch_s": round(float(np.median(times)), 4),
            "simulations_per_second": round(args.batch / best, 1),
            "ms_per_simulation": round(1000.0 * best / args.batch, 4),
            "ok_samples": ok,
            "transform_points": round(
                model.settings.transform_period_s / model.settings.transform_step_s
            ),
            "organ_grid_points": int(model.organ_times_s.size),
        },
    )


if __name__ == "__main__":
    main()
