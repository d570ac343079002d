"""Benchmark: the network fits of the training-size sweep, the old training loop against the new.

For ``nn`` on Model 1 (liver) and ``nn_signal`` and ``lstm`` on Model 3 (perfusion), with
the study's default settings and one TensorFlow thread (what a fit job of the default
study gets), runs the sweep (:func:`metacirc.stages.fit_surrogates.run_sweep`: fit, save,
predict the test set, assess) over a few training sizes twice per seed, interleaved:

- ``old``: the training loop and the LSTM network as they were before this benchmark was
  written, kept here alone (:func:`old_train_network`: one ``tf.function`` per epoch,
  Python-side early stopping with ``get_weights`` on every improvement, Keras' Adam;
  :func:`old_few_to_sequence_network`: the Keras layer graph with Keras' LSTM loop);
- ``new``: the package's (:mod:`metacirc.surrogates.training`: the whole training in one
  ``tf.function`` with the best weights kept in-graph and a fused Adam;
  :class:`metacirc.surrogates.lstm.FewToSequence`: the LSTM's input projection once for
  all steps, the recurrence unrolled, the head on 2-D rows).

Recorded per method, loop and seed: the sweep's wall and CPU seconds (CPU time of the
process, which other jobs on the same cores disturb less than the wall time), each size's
fit seconds, epochs and steps, and the accuracy: the lowest Q² over the outputs (for a
signal method: the whole signal and its scalar features) and the worst 99th-percentile
relative error over them; the two seeds give the run-to-run noise of each. Data: the
models simulated by the package on a scrambled Sobol' design (seed 1) and a test design
of another seed (2), physiologically filtered as the study filters them.

Run as ``python benchmarks/bench_fits.py [--sizes 200 1000 4000] [--seeds 1 2]
[--cache DIR]`` (``--cache``: keep the simulated tables there and reuse them).
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

sys.path.insert(0, str(Path(__file__).resolve().parent))
from metacirc.filtering import apply_filter
from metacirc.models import load_model
from metacirc.stages.fit_surrogates import run_sweep
from metacirc.surrogates.threads import limit_threads
from record import record
from workload import sobol_inputs

#: method -> model it is benchmarked on
METHODS = {"nn": "liver", "nn_signal": "perfusion", "lstm": "perfusion"}


# ------------------------------------------------------------------ the old code, kept here
def old_train_network(network, x: np.ndarray, y: np.ndarray, settings: dict[str, Any],
                      seed: int, architecture: Any = None):  # -> TrainingReport
    """The training loop before this benchmark (``train_network`` of
    metacirc/surrogates/training.py at commit 7eab44c), word for word; ``architecture``
    (what the new loop shares its trace by) is ignored: it traced once per fit."""
    from metacirc.surrogates.tensorflow_setup import keras, tf
    from metacirc.surrogates.training import TrainingReport, validation_split

    fit_rows, validation_rows = validation_split(len(x), settings["validation_fraction"], seed)
    x_fit = tf.constant(x[fit_rows], dtype=tf.float32)
    y_fit = tf.constant(y[fit_rows], dtype=tf.float32)
    x_val = tf.constant(x[validation_rows], dtype=tf.float32)
    y_val = tf.constant(y[validation_rows], dtype=tf.float32)
    n_fit = len(fit_rows)
    batch = int(min(settings["batch_size"], n_fit))
    steps_per_epoch = math.ceil(n_fit / batch)
    epochs = int(max(1, min(settings["epochs"], settings["max_steps"] // steps_per_epoch)))
    total_steps = epochs * steps_per_epoch
    if settings["schedule"] == "cosine":
        rate = keras.optimizers.schedules.CosineDecay(
            settings["learning_rate"], decay_steps=total_steps, alpha=0.01
        )
    elif settings["schedule"] == "constant":
        rate = settings["learning_rate"]
    else:
        raise ValueError(
            f"setting schedule: {settings['schedule']!r} is not one of ['constant', 'cosine']"
        )
    optimizer = keras.optimizers.Adam(learning_rate=rate)
    optimizer.build(network.trainable_variables)
    generator = tf.random.Generator.from_seed(seed)
    padded = steps_per_epoch * batch

    @tf.function(reduce_retracing=True)
    def run_epoch() -> tuple[tf.Tensor, tf.Tensor]:
        order = tf.argsort(generator.uniform([n_fit]))
        order = tf.concat([order, order[: padded - n_fit]], axis=0)
        total = tf.constant(0.0)
        for step in tf.range(steps_per_epoch):
            rows = order[step * batch : (step + 1) * batch]
            x_batch = tf.gather(x_fit, rows)
            y_batch = tf.gather(y_fit, rows)
            with tf.GradientTape() as tape:
                loss = tf.reduce_mean(tf.square(network(x_batch, training=True) - y_batch))
            gradients = tape.gradient(loss, network.trainable_variables)
            optimizer.apply_gradients(zip(gradients, network.trainable_variables, strict=True))
            total += loss
        validation = tf.reduce_mean(tf.square(network(x_val, training=False) - y_val))
        return total / tf.cast(steps_per_epoch, tf.float32), validation

    best_loss = math.inf
    best_epoch = 0
    best_weights = network.get_weights()
    epoch = 0
    for epoch in range(1, epochs + 1):
        _, validation = run_epoch()
        validation = float(validation)
        if validation < best_loss:
            best_loss, best_epoch = validation, epoch
            best_weights = network.get_weights()
        elif epoch - best_epoch >= settings["patience"]:
            break
    network.set_weights(best_weights)
    return TrainingReport(epochs=epoch, best_epoch=best_epoch, best_validation_loss=best_loss,
                          steps=epoch * steps_per_epoch, n_fit=n_fit,
                          n_validation=len(validation_rows))  # fmt: skip


def old_few_to_sequence_network(n_inputs: int, n_samples: int, steps: int, units: int,
                                head: int):  # -> keras.Model
    """The LSTM network before this benchmark: the same layer graph (and weights file),
    evaluated by Keras layer by layer (Keras' LSTM loop, the head on 3-D sequences)."""
    from metacirc.surrogates.lstm import FewToSequence
    from metacirc.surrogates.tensorflow_setup import keras

    network = OldLoop.saved[1](n_inputs, n_samples, steps, units, head)
    assert isinstance(network, FewToSequence)
    return keras.Model(network.inputs, network.outputs, name=network.name)


class OldLoop:
    """Within the block, the network surrogates train with the old loop and LSTM."""

    saved: tuple[Any, Any] = (None, None)  # the package's train_network and LSTM network

    def __enter__(self) -> OldLoop:
        import metacirc.surrogates.lstm as lstm
        import metacirc.surrogates.nn as nn

        OldLoop.saved = (nn.train_network, lstm.few_to_sequence_network)
        nn.train_network = old_train_network
        lstm.few_to_sequence_network = old_few_to_sequence_network
        return self

    def __exit__(self, *_: object) -> None:
        import metacirc.surrogates.lstm as lstm
        import metacirc.surrogates.nn as nn

        nn.train_network, lstm.few_to_sequence_network = OldLoop.saved


# ------------------------------------------------------------------ data and sweeps
def simulated(model_name: str, n: int, seed: int, cache: Path | None) -> pd.DataFrame:
    """Physiological rows (inputs, outputs, ``sample_id``) of ``n`` scrambled Sobol'
    points of ``seed`` over the model's sampled inputs, in design order."""
    path = cache / f"{model_name}_{n}_{seed}.parquet" if cache else None
    if path is not None and path.exists():
        return pd.read_parquet(path)
    model = load_model(model_name)
    inputs = sobol_inputs(model, n, seed=seed)
    outputs = model.simulate(inputs)
    table, _ = apply_filter(inputs.join(outputs.drop(columns=inputs.columns, errors="ignore")),
                            model.space)  # fmt: skip
    table = table[table["physiological"].to_numpy()].reset_index(drop=True)
    table.insert(0, "sample_id", np.arange(len(table)))
    if path is not None:
        path.parent.mkdir(parents=True, exist_ok=True)
        table.to_parquet(path)
    return table


def sweep(method: str, space: Any, train: pd.DataFrame, test: pd.DataFrame,
          sizes: list[int], seed: int) -> dict[str, Any]:
    """Times and accuracy of one sweep of ``method`` (seed ``seed`` at every size), its
    first fit tracing the training anew (as the first fit of a study's sweep job does)."""
    from metacirc.surrogates import training

    training._TRAINERS.clear()
    with tempfile.TemporaryDirectory() as directory:
        wall, cpu = time.perf_counter(), time.process_time()
        result = run_sweep(space, method, train, test, sizes, None, lambda n: seed,
                           directory, threads=1)  # fmt: skip
        wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
    metrics = result.metrics
    per_size = {}
    for n in result.fitted_sizes:
        rows = metrics[metrics["n_train"] == n]
        timing = result.timings[result.timings["n_train"] == n].iloc[0]
        per_size[str(n)] = {
            "fit_s": round(float(timing["fit_seconds"]), 2),
            "lowest_q2": float(rows["q2"].min()),
            "worst_p99_rel_error": float(rows["p99_rel_error"].max()),
            **({"signal_rel_l2": float(rows["signal_rel_l2"].max())}
               if rows["signal_rel_l2"].notna().any() else {}),
        }  # fmt: skip
    return {"sweep_wall_s": round(wall, 2), "sweep_cpu_s": round(cpu, 2), "sizes": per_size}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=[200, 1000, 4000])
    parser.add_argument("--seeds", type=int, nargs="+", default=[1, 2])
    parser.add_argument("--methods", nargs="+", default=list(METHODS), choices=list(METHODS))
    parser.add_argument("--cache", type=Path, default=None, help="keep simulated tables here")
    args = parser.parse_args()
    os.environ.setdefault("TF_CPP_MIN_LOG_LEVEL", "2")
    limit_threads(1)
    from metacirc.surrogates.tensorflow_setup import configure_tensorflow

    configure_tensorflow(1)
    load_before = os.getloadavg()[0]
    largest = max(args.sizes)
    data = {}
    for model_name in sorted(set(METHODS[m] for m in args.methods)):
        start = time.perf_counter()
        n_design = 2 ** math.ceil(math.log2(largest / 0.75))  # about 80 % of liver's pass
        train = simulated(model_name, n_design, 1, args.cache)
        test = simulated(model_name, 2048, 2, args.cache)
        if len(train) < largest:
            raise SystemExit(f"{model_name}: {len(train)} physiological training rows, "
                             f"fewer than the largest size {largest}")
        data[model_name] = (load_model(model_name).space, train, test)
        print(f"{model_name}: {len(train)} training and {len(test)} test rows "
              f"({time.perf_counter() - start:.0f} s)", flush=True)
    measurements: dict[str, Any] = {"threads": 1, "sizes": args.sizes, "seeds": args.seeds,
                                    "test_rows": {k: len(v[2]) for k, v in data.items()}}
    for method in args.methods:
        space, train, test = data[METHODS[method]]
        runs: dict[str, dict[str, Any]] = {"old": {}, "new": {}}
        for seed in args.seeds:
            with OldLoop():
                runs["old"][str(seed)] = sweep(method, space, train, test, args.sizes, seed)
            runs["new"][str(seed)] = sweep(method, space, train, test, args.sizes, seed)
            print(method, seed, {k: v[str(seed)] for k, v in runs.items()}, flush=True)
        measurements[method] = {"model": METHODS[method], **runs, **summary(runs, args.seeds)}
    measurements["load_average_before"] = round(load_before, 2)
    measurements["load_average_after"] = round(os.getloadavg()[0], 2)
    record("bench_fits", measurements)


def summary(runs: dict[str, dict[str, Any]], seeds: list[int]) -> dict[str, Any]:
    """Old-over-new time ratios (wall and CPU, summed over seeds) and the accuracy of
    both with the spread between seeds (the run-to-run noise), at the largest size."""
    total = {loop: {k: sum(runs[loop][str(s)][k] for s in seeds)
                    for k in ("sweep_wall_s", "sweep_cpu_s")} for loop in runs}  # fmt: skip
    largest = max(runs["new"][str(seeds[0])]["sizes"], key=int)
    accuracy = {}
    for key in ("lowest_q2", "worst_p99_rel_error"):
        for loop in runs:
            values = [runs[loop][str(s)]["sizes"][largest][key] for s in seeds]
            accuracy[f"{loop}_{key}_at_{largest}"] = {"mean": float(np.mean(values)),
                                                      "seed_spread": float(np.ptp(values))}
    return {
        "old_over_new_wall": round(total["old"]["sweep_wall_s"] / total["new"]["sweep_wall_s"], 2),
        "old_over_new_cpu": round(total["old"]["sweep_cpu_s"] / total["new"]["sweep_cpu_s"], 2),
        "accuracy_largest_size": accuracy,
    }


if __name__ == "__main__":
    main()
