"""Benchmark: the overhead of each route of a user model (metacirc.models.user).

A trivial simulator (constant outputs) isolates what the workflow adds around the user's
own code:

- per-sample callable, in process (one thread) and in a pool of worker processes: the
  time per run beyond calling the same function in a plain loop in one process (target
  <= 1 ms), and the pool's start-up (once per shard job);
- batched callable: the time per call beyond calling the function directly;
- command: the time per program call beyond running the same program with subprocess
  directly (writing the input table, reading and checking the output table).

The simulators are written to a scratch folder, so that the benchmark needs nothing but
the package. Run as ``python benchmarks/bench_user_models.py [--samples 5000]
[--workers 2] [--calls 5]``; writes benchmarks/results/bench_user_models.json.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pandas as pd
import yaml

sys.path.insert(0, str(Path(__file__).parent))
from metacirc.models.user.model import UserModel
from metacirc.models.user.spec import parse_simulator
from metacirc.models.user.worker import load_callable
from metacirc.parameters import load_parameter_space
from record import record

SPACE = {
    "name": "bench",
    "inputs": [
        {"name": f"x{k}", "unit": "1", "low": 0.0, "high": 1.0, "default": 0.5,
         "description": f"input {k}"}
        for k in range(4)
    ],
    "outputs": [
        {"name": "y", "unit": "1", "description": "a scalar"},
        {"name": "z", "unit": "1", "description": "another scalar"},
        {"name": "s", "unit": "1", "description": "a signal", "size": 8},
    ],
}

SIMULATORS = '''
import numpy as np


def one(inputs):
    return {"y": 0.0, "z": 1.0, "s": [0.0] * 8}


def batched(inputs):
    import pandas as pd

    zeros = np.zeros(len(inputs))
    return pd.DataFrame({"y": zeros, "z": zeros + 1, **{f"s_{k}": zeros for k in range(8)}},
                        index=inputs.index)
'''

#: The trivial program: one output row of constants per input row (awk, no Python start-up).
PROGRAM = ("awk -F, 'NR == 1 {print \"sample_id,y,z,s_0,s_1,s_2,s_3,s_4,s_5,s_6,s_7\"; next} "
           "{print $1 \",0,1,0,0,0,0,0,0,0,0\"}' \"$0\" > \"$1\"")


def _best(function, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        function()
        times.append(time.perf_counter() - start)
    return min(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples", type=int, default=5000, help="runs per timed batch")
    parser.add_argument("--workers", type=int, default=2, help="processes of the pool")
    parser.add_argument("--calls", type=int, default=5, help="timed program calls")
    parser.add_argument("--repeats", type=int, default=3, help="timed repetitions")
    args = parser.parse_args()

    scratch = Path(tempfile.mkdtemp(prefix="bench_user_models_"))
    (scratch / "space.yaml").write_text(yaml.safe_dump(SPACE))
    (scratch / "sims.py").write_text(SIMULATORS)
    space = load_parameter_space(scratch / "space.yaml")
    rng = np.random.default_rng(0)
    n = args.samples
    inputs = pd.DataFrame(rng.uniform(size=(n, 4)), columns=[f"x{k}" for k in range(4)])

    def model(raw: dict, threads: int) -> UserModel:
        return UserModel(space, parse_simulator(raw), "bench", scratch / "build", None,
                         scratch / "work", threads, scratch)

    # per sample: the plain loop, in process, and in a pool
    one = load_callable("sims.py:one", scratch)
    dicts = [dict(zip(inputs.columns, row, strict=True)) for row in inputs.to_numpy().tolist()]
    plain_s = _best(lambda: [one(d) for d in dicts], args.repeats)
    per_sample = {"callable": "sims.py:one", "batched": False}
    alone = model(per_sample, 1)
    in_process_s = _best(lambda: alone.simulate(inputs), args.repeats)
    pooled = model(per_sample, args.workers)
    start = time.perf_counter()
    pooled.simulate(inputs.iloc[: 4 * args.workers])  # starts every worker
    pool_start_s = time.perf_counter() - start
    pool_s = _best(lambda: pooled.simulate(inputs), args.repeats)
    assert (pooled.simulate(inputs)["status"] == "ok").all()
    pooled.close()

    # batched: the function alone, then through the route
    batched = load_callable("sims.py:batched", scratch)
    frame = inputs.assign(sample_id=np.arange(n))
    direct_batched_s = _best(lambda: batched(frame), args.repeats)
    routed = model({"callable": "sims.py:batched"}, 1)
    routed_batched_s = _best(lambda: routed.simulate(inputs), args.repeats)

    # command: the program alone, then through the route (one call per simulate)
    rows = min(n, 1000)
    escaped = PROGRAM.replace("{", "{{").replace("}", "}}")  # literal braces in a command
    command_model = model({"command": ["sh", "-c", escaped, "{inputs}", "{outputs}"]}, 1)
    table = inputs.iloc[:rows]
    assert (command_model.simulate(table)["status"] == "ok").all()
    routed_call_s = _best(lambda: command_model.simulate(table), args.calls)
    table.assign(sample_id=np.arange(rows)).to_csv(scratch / "in.csv", index=False)
    bare = ["sh", "-c", PROGRAM, str(scratch / "in.csv"), str(scratch / "out.csv")]
    bare_call_s = _best(lambda: subprocess.run(bare, check=True), args.calls)

    record(
        "bench_user_models",
        {
            "samples": n,
            "workers": args.workers,
            "repeats": args.repeats,
            "per_sample_plain_loop_us_per_run": round(1e6 * plain_s / n, 2),
            "per_sample_in_process_us_per_run": round(1e6 * in_process_s / n, 2),
            "per_sample_in_process_overhead_us_per_run": round(1e6 * (in_process_s - plain_s)
                                                                / n, 2),
            "per_sample_pool_us_per_run": round(1e6 * pool_s / n, 2),
            "per_sample_pool_overhead_us_per_run": round(1e6 * (pool_s - plain_s) / n, 2),
            "per_sample_pool_start_s": round(pool_start_s, 3),
            "batched_direct_ms_per_call": round(1e3 * direct_batched_s, 2),
            "batched_route_ms_per_call": round(1e3 * routed_batched_s, 2),
            "batched_route_overhead_us_per_run": round(1e6 * (routed_batched_s
                                                              - direct_batched_s) / n, 3),
            "command_rows_per_call": rows,
            "command_bare_program_ms_per_call": round(1e3 * bare_call_s, 2),
            "command_route_ms_per_call": round(1e3 * routed_call_s, 2),
            "command_route_overhead_ms_per_call": round(1e3 * (routed_call_s - bare_call_s), 2),
        },
    )


if __name__ == "__main__":
    main()
