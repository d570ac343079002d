"""The training loop of the network surrogates: mini-batch Adam with early stopping.

One compiled ``tf.function`` (:class:`Trainer`) runs the whole training: every epoch
(shuffle, every mini-batch step, the validation loss) and the early stopping, with the
best weights kept in TensorFlow variables beside the network's. Python is entered once
per fit, not once per epoch, and no weights cross to the host until the end: the old
per-epoch round trip with a ``get_weights`` copy at every improvement cost about 1 ms of
CPU an epoch, a third of an epoch at 500 training samples. The data and the plan are the
function's arguments, so the fits of one architecture in a process (a sweep's sizes)
share one trace. Keras' ``Model.fit`` spends most of its time in per-step overhead on
networks this small; a step of the dense networks here is now bound by its matrix
products (about 0.6 ms of CPU for the default 128-128-64 network at batch 256).

The loss is the mean squared error on standardised outputs. A validation part of the
training data (``validation_fraction``, seeded) stops training after ``patience`` epochs
without improvement and the best weights are restored. The learning rate is constant or
follows Keras' cosine decay over the planned number of steps. Adam is Keras' Adam (the
rate at the step count before the step, the bias corrections of the count after it)
applied as one fused ``ResourceApplyAdam`` op per variable instead of Keras' dozen small
ops; it agrees with Keras' to float rounding. XLA (``jit_compile``) was measured and not
taken: on this CPU its matrix products are about twice as slow as TensorFlow's, and the
epoch and the LSTM step ran 1.5-3x slower under it.
Units: scaled inputs (``[-1, 1]``) and standardised outputs; losses in those units squared.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable, Hashable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from metacirc.surrogates.tensorflow_setup import keras, tf

#: Adam's constants, those of ``keras.optimizers.Adam``
BETA_1 = 0.9
BETA_2 = 0.999
EPSILON = 1e-7
#: the cosine schedule ends at this share of the initial learning rate
COSINE_ALPHA = 0.01


class _OneTracePerTrainer(logging.Filter):
    """Drops TensorFlow's warning on frequent retracing where it is about
    :meth:`Trainer._run`: a trainer built for one fit alone (``train_network`` without an
    architecture) traces its own function once, by design."""

    def filter(self, record: logging.LogRecord) -> bool:
        return "Trainer._run" not in record.getMessage()


tf.get_logger().addFilter(_OneTracePerTrainer())


@dataclass
class TrainingReport:
    """What a training run did: epochs run, the best epoch and its validation loss."""

    epochs: int
    best_epoch: int
    best_validation_loss: float
    steps: int
    n_fit: int
    n_validation: int

    def as_dict(self) -> dict[str, Any]:
        return dict(self.__dict__)


def validation_split(n: int, fraction: float, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Seeded indices of the fitting and validation parts of ``n`` training samples.

    At least one validation sample and at least one fitting sample are kept.
    """
    order = np.random.default_rng(seed).permutation(n)
    n_validation = min(n - 1, max(1, round(fraction * n)))
    return np.sort(order[n_validation:]), np.sort(order[:n_validation])


def training_plan(n_fit: int, settings: dict[str, Any]) -> tuple[int, int, int]:
    """``(batch, steps_per_epoch, epochs)`` for a fitting part of ``n_fit`` samples: the
    batch at most the part, full batches, at most ``epochs`` and ``max_steps`` steps."""
    batch = int(min(settings["batch_size"], n_fit))
    steps_per_epoch = math.ceil(n_fit / batch)
    epochs = int(max(1, min(settings["epochs"], settings["max_steps"] // steps_per_epoch)))
    return batch, steps_per_epoch, epochs


def cosine_rate(initial: tf.Tensor, decay_steps: tf.Tensor, alpha: tf.Tensor,
                one_minus_alpha: tf.Tensor, step: tf.Tensor) -> tf.Tensor:
    """Keras' ``CosineDecay`` at ``step`` (float32 tensors): ``initial`` down to
    ``alpha * initial`` over ``decay_steps`` steps, then constant; ``alpha = 1`` (and
    ``one_minus_alpha = 0``) is the constant rate ``initial``, exactly."""
    fraction = tf.minimum(step, decay_steps) / decay_steps
    cosine = 0.5 * (1.0 + tf.cos(math.pi * fraction))
    return initial * (one_minus_alpha * cosine + alpha)


def schedule(settings: dict[str, Any], total_steps: int) -> tuple[float, float, float, float]:
    """``(initial, decay_steps, alpha, one_minus_alpha)`` of :func:`cosine_rate` for the
    learning rate of ``settings``: ``learning_rate`` (``schedule: constant``) or a cosine
    decay over ``total_steps`` steps to 1 % of it (``cosine``)."""
    rate = float(settings["learning_rate"])
    if settings["schedule"] == "cosine":
        return rate, float(total_steps), COSINE_ALPHA, 1.0 - COSINE_ALPHA
    if settings["schedule"] == "constant":
        return rate, 1.0, 1.0, 0.0
    raise ValueError(
        f"setting schedule: {settings['schedule']!r} is not one of ['constant', 'cosine']"
    )


class FusedAdam:
    """Keras' Adam on ``variables`` (Keras or TensorFlow variables), one fused
    ``ResourceApplyAdam`` op per variable: the same update as ``keras.optimizers.Adam``
    (moments, bias corrections, epsilon outside the square root) up to float rounding.
    ``rate``: the learning rate, or a function of the step count (float32) giving it."""

    def __init__(self, variables: Sequence[Any], rate: float | Callable = 1e-3) -> None:
        self.variables = list(variables)
        self.rate = rate
        self.momenta = [tf.Variable(tf.zeros(v.shape, tf.float32)) for v in self.variables]
        self.velocities = [tf.Variable(tf.zeros(v.shape, tf.float32)) for v in self.variables]
        self.iterations = tf.Variable(0, dtype=tf.int64)

    def reset(self) -> None:
        """Back to the state of a new optimiser: zero moments, zero steps."""
        for slot in (*self.momenta, *self.velocities):
            slot.assign(tf.zeros_like(slot))
        self.iterations.assign(0)

    def apply(self, gradients: Sequence[tf.Tensor], rate: Callable | None = None) -> None:
        """One Adam step (``rate`` in place of the optimiser's own): the rate at the step
        count before the step, the bias corrections of the count after it."""
        rate = self.rate if rate is None else rate
        step = tf.cast(self.iterations, tf.float32)
        rate = rate(step) if callable(rate) else tf.constant(rate, tf.float32)
        count = step + 1.0
        beta_1_power, beta_2_power = tf.pow(BETA_1, count), tf.pow(BETA_2, count)
        for variable, m, v, gradient in zip(self.variables, self.momenta, self.velocities,
                                            gradients, strict=True):  # fmt: skip
            tf.raw_ops.ResourceApplyAdam(
                var=variable.handle, m=m.handle, v=v.handle, beta1_power=beta_1_power,
                beta2_power=beta_2_power, lr=rate, beta1=BETA_1, beta2=BETA_2,
                epsilon=EPSILON, grad=gradient,
            )  # fmt: skip
        self.iterations.assign_add(1)


class Trainer:
    """The compiled training of one network architecture, reusable for every fit of it.

    It trains its own ``network`` (the caller's, or a copy of the architecture): a fit
    copies the caller's initial weights in, runs :meth:`run` (one ``tf.function`` traced
    once for every size and setting: the data and the plan are its arguments) and copies
    the best weights out. Tracing and building the graph cost about 1 s of CPU for a
    dense network and 2 s for the LSTM, so a sweep that fits eight sizes in one process
    pays them once instead of eight times."""

    def __init__(self, network: keras.Model) -> None:
        self.network = network
        self.variables = list(network.trainable_variables)
        self.optimizer = FusedAdam(self.variables)
        self.best = [tf.Variable(tf.zeros(v.shape, tf.float32)) for v in self.variables]
        self.generator = tf.random.Generator.from_seed(0)
        n_inputs, n_outputs = network.inputs[0].shape[-1], network.outputs[0].shape[-1]
        data = [tf.TensorSpec([None, n], tf.float32)
                for n in (n_inputs, n_outputs, n_inputs, n_outputs)]  # fmt: skip
        plan = [tf.TensorSpec([], tf.int32)] * 4 + [tf.TensorSpec([], tf.float32)] * 4
        self.run = tf.function(self._run, input_signature=data + plan)

    def fit(self, network: keras.Model, data: Sequence[tf.Tensor], plan: Sequence[Any],
            seed: int) -> tuple[int, int, float]:
        """Train ``network`` (of this trainer's architecture) from its weights on ``data``
        (fitting inputs, targets, validation inputs, targets) by ``plan`` (batch, steps
        per epoch, epochs, patience, then the :func:`cosine_rate` constants), batches
        shuffled by ``seed``; it ends with its best weights. Returns the epochs run, the
        best epoch and its validation loss."""
        for variable, initial in zip(self.variables, network.trainable_variables,
                                     strict=True):  # fmt: skip
            variable.assign(initial)
        self.optimizer.reset()
        self.generator.reset_from_seed(seed)
        types = [tf.int32] * 4 + [tf.float32] * 4
        epochs, best_epoch, best_loss = self.run(
            *data, *(tf.constant(value, kind) for value, kind in zip(plan, types, strict=True))
        )
        if network is not self.network:
            for variable, trained in zip(network.trainable_variables, self.variables,
                                         strict=True):  # fmt: skip
                variable.assign(trained)
        return int(epochs), int(best_epoch), float(best_loss)

    def _run(self, x_fit: tf.Tensor, y_fit: tf.Tensor, x_val: tf.Tensor, y_val: tf.Tensor,
             batch: tf.Tensor, steps_per_epoch: tf.Tensor, epochs: tf.Tensor,
             patience: tf.Tensor, initial: tf.Tensor, decay_steps: tf.Tensor,
             alpha: tf.Tensor, one_minus_alpha: tf.Tensor) -> tuple[tf.Tensor, ...]:
        """Every epoch until ``patience`` epochs without improvement; the best weights
        written back. Returns the epochs run, the best epoch and its validation loss."""
        network, variables = self.network, self.variables
        n_fit = tf.shape(x_fit)[0]
        padded = steps_per_epoch * batch

        def rate(step: tf.Tensor) -> tf.Tensor:
            return cosine_rate(initial, decay_steps, alpha, one_minus_alpha, step)

        def run_epoch() -> None:
            order = tf.argsort(self.generator.uniform([n_fit]))
            # wrap around so that every step sees a full batch (the first rows of the
            # permutation are seen twice in an epoch whose size is not a multiple of it)
            order = tf.concat([order, order[: padded - n_fit]], axis=0)
            for step in tf.range(steps_per_epoch):
                rows = order[step * batch : (step + 1) * batch]
                with tf.GradientTape() as tape:
                    predicted = network(tf.gather(x_fit, rows), training=True)
                    loss = tf.reduce_mean(tf.square(predicted - tf.gather(y_fit, rows)))
                self.optimizer.apply(tape.gradient(loss, variables), rate)

        for variable, kept in zip(variables, self.best, strict=True):
            kept.assign(variable)
        epoch, best_epoch, best_loss = tf.constant(0), tf.constant(0), tf.constant(math.inf)
        while epoch < epochs and epoch - best_epoch < patience:
            epoch += 1
            run_epoch()
            validation = tf.reduce_mean(tf.square(network(x_val, training=False) - y_val))
            if validation < best_loss:
                best_loss, best_epoch = validation, epoch
                for variable, kept in zip(variables, self.best, strict=True):
                    kept.assign(variable)
        for variable, kept in zip(variables, self.best, strict=True):
            variable.assign(kept)
        return epoch, best_epoch, best_loss


#: architecture key -> its trainer, kept for the process (see :func:`train_network`)
_TRAINERS: dict[Hashable, Trainer] = {}


def train_network(
    network: keras.Model,
    x: np.ndarray,
    y: np.ndarray,
    settings: dict[str, Any],
    seed: int,
    architecture: tuple[Hashable, Callable[[], keras.Model]] | None = None,
) -> TrainingReport:
    """Train ``network`` on scaled inputs ``x`` (n, d) and standardised targets ``y``.

    ``settings``: ``learning_rate``, ``schedule`` (``constant`` | ``cosine``),
    ``batch_size``, ``epochs``, ``patience``, ``validation_fraction`` and ``max_steps``
    (a cap on the optimiser steps: large training sets run fewer epochs). The network
    ends with the weights of its epoch of lowest validation loss (its initial weights if
    no epoch gave a finite one).

    ``architecture``: ``(key, build)``, a key naming the network's architecture (every
    network of one key must be built alike) and a function building a new network of it:
    the :class:`Trainer` of the key, built on first use around a network of its own, is
    kept and traced once for every later fit of the key in the process. ``None``: a
    trainer around ``network`` for this fit alone. Either way the same fit gives the same
    weights.
    """
    fit_rows, validation_rows = validation_split(len(x), settings["validation_fraction"], seed)
    data = [tf.constant(part[rows], dtype=tf.float32)
            for rows in (fit_rows, validation_rows) for part in (x, y)]  # fmt: skip
    n_fit = len(fit_rows)
    batch, steps_per_epoch, epochs = training_plan(n_fit, settings)
    plan = (batch, steps_per_epoch, epochs, int(settings["patience"]),
            *schedule(settings, epochs * steps_per_epoch))  # fmt: skip
    if architecture is None:
        trainer = Trainer(network)
    else:
        key, build = architecture
        if key not in _TRAINERS:
            _TRAINERS[key] = Trainer(build())
        trainer = _TRAINERS[key]
    epochs_run, best_epoch, best_loss = trainer.fit(network, data, plan, seed)
    return TrainingReport(
        epochs=epochs_run,
        best_epoch=best_epoch,
        best_validation_loss=best_loss,
        steps=epochs_run * steps_per_epoch,
        n_fit=n_fit,
        n_validation=len(validation_rows),
    )


def predict_in_batches(network: keras.Model, x: np.ndarray, batch: int = 8192) -> np.ndarray:
    """Network outputs for ``x`` in fixed-size batches (the same rows give the same values)."""
    parts = [
        network(tf.constant(x[start : start + batch], dtype=tf.float32), training=False).numpy()
        for start in range(0, len(x), batch)
    ]
    return np.concatenate(parts, axis=0).astype(float)
