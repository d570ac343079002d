"""Benchmark: where one optimiser step of the network surrogates' training goes (issue 21,
item 2: "measure where a fit's time goes").

One thread (what a fit job of the default study gets), batch 256, Model 1's shape (18
scaled inputs, 12 standardised outputs), random data (the cost of a step does not depend on
the values), 20,000 training rows: 70 steps an epoch, as in the sweep's two largest fits,
which are most of its time (an epoch's shuffle and validation pass are shared by its
steps). Per step, in milliseconds of wall time, each measured ``--repeats`` times
interleaved (the minimum and the median are recorded; this machine's speed moves by 10-30 %
within an hour, so compare entries of one run only):

- ``package_silu``: the package's training loop (:func:`metacirc.surrogates.training.
  train_network`, the whole fit one compiled ``tf.function``) on the default ``nn``
  network, 128-128-64 SiLU;
- ``package_relu``: the same network with ReLU (the activation's share of the step);
- ``package_tiny``: an 8-8 SiLU network, whose arithmetic is negligible: the loop's fixed
  cost per step (shuffled gathers, Adam's eight updates, the loop itself);
- ``numpy_step``: the same step (forward, backward, Adam) written in NumPy float32;
- ``matmul_floor``: the step's eleven matrix products alone (four forward, four weight
  gradients, three input gradients) in NumPy float32: what the arithmetic costs at the
  BLAS rate, with ``sgemm_gflops`` that rate.

Run as ``python benchmarks/bench_training_step.py [--repeats 3]`` (about a minute);
writes ``benchmarks/results/bench_training_step.json``.
"""

from __future__ import annotations

import argparse
import itertools
import os
import statistics
import sys
import time
from collections.abc import Callable
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "workflow"))
from record import record

N_INPUTS, N_OUTPUTS, BATCH, ROWS = 18, 12, 256, 20000
HIDDEN = [128, 128, 64]


def package_step(hidden: list[int], activation: str, epochs: int) -> Callable[[], float]:
    """Milliseconds per step of :func:`train_network` on ``hidden`` (one warm-up fit)."""
    from metacirc.surrogates.nn import dense_network
    from metacirc.surrogates.training import train_network

    rng = np.random.default_rng(0)
    x = rng.uniform(-1.0, 1.0, (ROWS, N_INPUTS))
    y = np.tanh(x @ rng.normal(size=(N_INPUTS, N_OUTPUTS)))
    settings = {"learning_rate": 3e-3, "schedule": "cosine", "batch_size": BATCH,
                "epochs": epochs, "patience": 10**6, "validation_fraction": 0.1,
                "max_steps": 10**7}  # fmt: skip
    network = dense_network(N_INPUTS, N_OUTPUTS, hidden, activation)
    train_network(network, x, y, {**settings, "epochs": 2}, 0)  # trace once

    def measure() -> float:
        start = time.perf_counter()
        report = train_network(network, x, y, settings, 0)
        return 1e3 * (time.perf_counter() - start) / report.steps

    return measure


def numpy_steps(steps: int) -> tuple[Callable[[], float], Callable[[], float]]:
    """Milliseconds per step of the whole step in NumPy, and of its matrix products alone."""
    rng = np.random.default_rng(1)
    sizes = [N_INPUTS, *HIDDEN, N_OUTPUTS]
    kernels = [(0.1 * rng.normal(size=(a, b))).astype(np.float32)
               for a, b in itertools.pairwise(sizes)]  # fmt: skip
    biases = [np.zeros(b, np.float32) for b in sizes[1:]]
    params = kernels + biases
    moments = [np.zeros_like(p) for p in params]
    velocities = [np.zeros_like(p) for p in params]
    x_all = rng.uniform(-1.0, 1.0, (ROWS, N_INPUTS)).astype(np.float32)
    y_all = rng.normal(size=(ROWS, N_OUTPUTS)).astype(np.float32)
    order = rng.permutation(ROWS)

    def step(rows: np.ndarray, count: int, rate: float = 1e-3) -> None:
        x, y = x_all[rows], y_all[rows]
        activations, cached = [x], []
        h = x
        for k in range(4):
            z = h @ kernels[k]
            z += biases[k]
            if k < 3:
                s = 1.0 / (1.0 + np.exp(-z))
                cached.append((z, s))
                h = z * s
            else:
                h = z
            activations.append(h)
        g = (2.0 / (BATCH * N_OUTPUTS)) * (h - y)
        grads_w, grads_b = [None] * 4, [None] * 4
        for k in range(3, -1, -1):
            grads_w[k] = activations[k].T @ g
            grads_b[k] = g.sum(axis=0)
            if k > 0:
                g = g @ kernels[k].T
                z, s = cached[k - 1]
                g *= s * (1.0 + z * (1.0 - s))
        scale = rate * np.sqrt(1.0 - 0.999**count) / (1.0 - 0.9**count)
        for p, m, v, grad in zip(params, moments, velocities, grads_w + grads_b, strict=True):
            m *= 0.9
            m += 0.1 * grad
            v *= 0.999
            v += 0.001 * grad * grad
            p -= scale * m / (np.sqrt(v) + 1e-7)

    def whole() -> float:
        start = time.perf_counter()
        for k in range(steps):
            first = (k * BATCH) % (ROWS - BATCH)
            step(order[first:first + BATCH], k + 1)
        return 1e3 * (time.perf_counter() - start) / steps

    a = [rng.normal(size=(BATCH, n)).astype(np.float32) for n in sizes[:-1]]
    g = [rng.normal(size=(BATCH, n)).astype(np.float32) for n in sizes[1:]]

    def products() -> float:
        start = time.perf_counter()
        for _ in range(steps):
            for k in range(4):
                _ = a[k] @ kernels[k]  # forward
                _ = a[k].T @ g[k]  # weight gradient
                if k > 0:
                    _ = g[k] @ kernels[k].T  # input gradient
        return 1e3 * (time.perf_counter() - start) / steps

    return whole, products


def step_flops() -> float:
    """Floating-point operations of the eleven matrix products of one step."""
    sizes = [N_INPUTS, *HIDDEN, N_OUTPUTS]
    pairs = list(itertools.pairwise(sizes))
    forward = sum(a * b for a, b in pairs)
    backward = forward + sum(a * b for a, b in pairs[1:])
    return 2.0 * BATCH * (forward + backward)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3, help="measurements per entry")
    args = parser.parse_args()
    from metacirc.surrogates.tensorflow_setup import configure_tensorflow

    configure_tensorflow(1)
    whole, products = numpy_steps(1000)
    entries = {
        "package_silu": package_step(HIDDEN, "silu", 15),
        "package_relu": package_step(HIDDEN, "relu", 15),
        "package_tiny": package_step([8, 8], "silu", 15),
        "numpy_step": whole,
        "matmul_floor": products,
    }
    times: dict[str, list[float]] = {name: [] for name in entries}
    for _ in range(args.repeats):
        for name, measure in entries.items():
            times[name].append(measure())
            print(f"{name}: {times[name][-1]:.3f} ms/step", flush=True)
    summary = {name: {"min_ms": round(min(v), 3), "median_ms": round(statistics.median(v), 3),
                      "all_ms": [round(t, 3) for t in v]}
               for name, v in times.items()}  # fmt: skip
    floor = summary["matmul_floor"]["min_ms"]
    record("bench_training_step", {
        "threads": 1, "batch": BATCH, "network": HIDDEN, "inputs": N_INPUTS,
        "outputs": N_OUTPUTS, "repeats": args.repeats, "per_step": summary,
        "step_gflop": round(step_flops() / 1e9, 4),
        "sgemm_gflops": round(step_flops() / (floor * 1e-3) / 1e9, 1),
        "package_silu_over_matmul_floor": round(summary["package_silu"]["min_ms"] / floor, 2),
        "package_silu_over_numpy_step": round(summary["package_silu"]["min_ms"]
                                              / summary["numpy_step"]["min_ms"], 2),
        "fixed_cost_share_of_silu_step": round(summary["package_tiny"]["min_ms"]
                                               / summary["package_silu"]["min_ms"], 2),
    })  # fmt: skip


if __name__ == "__main__":
    main()
