"""Training of ``M`` dense networks of one architecture as one stacked network (the members
of ``nn_ensemble``), each trained as :func:`metacirc.surrogates.training.train_network`
trains it alone.

The weights carry a leading member axis: a layer's kernel is ``(M, a, b)`` and its bias
``(M, 1, b)``, so that every Dense layer of all members is one batched matrix product
``(M, B, a) @ (M, a, b)`` and one compiled ``tf.function`` runs an epoch of all of them.
Each member keeps what it has when trained alone:

- its initial weights (the caller builds each network from the member's seed);
- its validation split (:func:`~metacirc.surrogates.training.validation_split` of its
  seed) and its batch order (a ``tf.random.Generator`` of its seed, one permutation an
  epoch, wrapped around to full batches);
- its Adam state: Adam is elementwise, so one Adam step over the stacked variables is
  ``M`` Adam steps (the loss is the sum of the members' mean squared errors, so a member's
  gradient is that of its own loss); the learning-rate schedule is common, as the steps are;
- its early stopping: the best validation loss, its epoch and the best weights of every
  member are tracked in-graph; a member that has gone ``patience`` epochs without a lower
  validation loss stops there (its best is frozen and its report ends at that epoch, as
  when trained alone); training goes on until every member has stopped or the epochs
  end, then each member's best weights are written back into its Keras network.

Units: the scaled inputs (``[-1, 1]``) and standardised outputs of the network surrogates;
losses are mean squared errors on the standardised outputs.

A member's numbers do not depend on the other members of its stack (the same bits
trained alone or beside others), which lets ``nn_ensemble`` split its members over worker
processes without changing them; they lie within float rounding (about 1e-6 of a test
prediction) of the ``nn`` fit of the same seed.

Cost: ``M`` members are ``M`` times one member's arithmetic, and on a CPU a step of the
default 128-128-64 network at batch 256 is bound by it (the fp32 batched products run near
the core's peak, about 130 GFLOP/s): stacking saves the per-member fixed costs (tracing,
dispatch, host round trips), not the arithmetic. On Model 1 (3,242 runs, one thread) five
stacked members took 4.4 times one member's CPU time, the five fitted one after another
5.2 times, on an Intel Xeon (2026-12-18, two seeds); on an AMD EPYC (Zen 3, 2026-12-22,
one seed) the stack took 5.65 times and the five one after another 4.49 times: there the
stack costs 26 % more than the members fitted in turn (``benchmarks/bench_ensemble.py``;
its JSON holds the latest run). Not because of the batched product itself: a loop of plain
products per member in one compiled step measured the same there (1.16-1.19 against
1.21-1.28 ms a member-step); why, is not measured. Fitting the members in turn would
change their last bits on that CPU (see :mod:`metacirc.surrogates.ensemble`: a member's
bits depend on its stack's size there), so the choice is one for every machine, not per
machine. A member that has stopped early is trained on
(its best frozen) until the last has stopped: the stack costs ``M`` times the longest run.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from metacirc.surrogates.tensorflow_setup import keras, tf
from metacirc.surrogates.training import TrainingReport, training_plan, validation_split

#: Adam's constants, those of ``keras.optimizers.Adam`` (what a member trained alone uses)
BETA_1 = 0.9
BETA_2 = 0.999
EPSILON = 1e-7


@tf.custom_gradient
def silu(a: tf.Tensor) -> tuple[tf.Tensor, Callable[[tf.Tensor], tf.Tensor]]:
    """SiLU ``a·σ(a)``, the same values as Keras' (``tf.nn.silu``), with its derivative
    ``σ + y·(1 − σ)`` from the forward pass's ``σ`` and ``y``: ``tf.nn.silu``'s gradient
    recomputes ``σ`` and takes seven elementwise passes where this takes four (about 10 %
    of a step of the default network)."""
    sigmoid = tf.sigmoid(a)
    y = a * sigmoid

    def gradient(upstream: tf.Tensor) -> tf.Tensor:
        return upstream * (sigmoid + y * (1.0 - sigmoid))

    return y, gradient


def activation_function(name: str) -> Callable[[tf.Tensor], tf.Tensor]:
    """The activation ``name`` of a Dense layer (Keras' own; :func:`silu` for ``silu``)."""
    return silu if name in ("silu", "swish") else keras.activations.get(name)


def stacked_weights(networks: Sequence[keras.Model]) -> list[tuple[np.ndarray, np.ndarray]]:
    """``(kernels (M, a, b), biases (M, 1, b))`` of every Dense layer of ``networks`` (M
    networks of one architecture, float32), stacked on a leading member axis.

    ``ValueError`` where the networks are not plain stacks of Dense layers of equal shapes
    and activations."""
    layers = [list(network.layers) for network in networks]
    if not networks or not layers[0]:
        raise ValueError("stacked training needs at least one network with Dense layers")

    def architecture(own: list) -> list:
        return [(type(layer).__name__, layer.get_config().get("activation"),
                 [w.shape for w in layer.get_weights()]) for layer in own]  # fmt: skip

    first = architecture(layers[0])
    if any(kind != "Dense" or len(shapes) != 2 for kind, _, shapes in first):
        raise ValueError(f"stacked training: network 0 is not a stack of Dense layers with a "
                         f"bias ({first})")  # fmt: skip
    for member, own in enumerate(layers[1:], start=1):
        if architecture(own) != first:
            raise ValueError(
                f"stacked training: network {member} differs from network 0 in its layers "
                f"({architecture(own)} against {first}); all must be one architecture"
            )
    stacked = []
    for position in range(len(layers[0])):
        weights = [own[position].get_weights() for own in layers]
        kernel = np.stack([w[0] for w in weights]).astype(np.float32)
        bias = np.stack([w[1][None, :] for w in weights]).astype(np.float32)
        stacked.append((kernel, bias))
    return stacked


def learning_rate(
    settings: dict[str, Any], total_steps: int
) -> float | keras.optimizers.schedules.LearningRateSchedule:
    """The learning rate of ``settings`` (``schedule``: ``constant`` or ``cosine`` decay
    over ``total_steps`` to 1 % of ``learning_rate``), as a member trained alone gets it."""
    if settings["schedule"] == "cosine":
        return keras.optimizers.schedules.CosineDecay(
            settings["learning_rate"], decay_steps=total_steps, alpha=0.01
        )
    if settings["schedule"] == "constant":
        return float(settings["learning_rate"])
    raise ValueError(
        f"setting schedule: {settings['schedule']!r} is not one of ['constant', 'cosine']"
    )


def train_stacked_networks(
    networks: Sequence[keras.Model],
    x: np.ndarray,
    y: np.ndarray,
    settings: dict[str, Any],
    seeds: Sequence[int],
) -> list[TrainingReport]:
    """Train ``networks`` (M Keras networks of one Dense architecture, each initialised
    from its member's seed) together on scaled inputs ``x`` (n, d) and standardised
    targets ``y`` (n, m); member ``k`` splits, shuffles and stops by ``seeds[k]``.

    ``settings`` as for :func:`~metacirc.surrogates.training.train_network`
    (``learning_rate``, ``schedule``, ``batch_size``, ``epochs``, ``patience``,
    ``validation_fraction``, ``max_steps``). Each network ends with its best weights;
    returns each member's :class:`~metacirc.surrogates.training.TrainingReport`."""
    if len(seeds) != len(networks):
        raise ValueError(f"stacked training: {len(networks)} networks but {len(seeds)} seeds")
    members = len(networks)
    splits = [validation_split(len(x), settings["validation_fraction"], int(s)) for s in seeds]
    x_fit = tf.constant(np.stack([x[rows] for rows, _ in splits]), dtype=tf.float32)
    y_fit = tf.constant(np.stack([y[rows] for rows, _ in splits]), dtype=tf.float32)
    x_val = tf.constant(np.stack([x[rows] for _, rows in splits]), dtype=tf.float32)
    y_val = tf.constant(np.stack([y[rows] for _, rows in splits]), dtype=tf.float32)
    n_fit, n_validation = len(splits[0][0]), len(splits[0][1])
    batch, steps_per_epoch, epochs = training_plan(n_fit, settings)
    padded = steps_per_epoch * batch
    rate = learning_rate(settings, epochs * steps_per_epoch)
    patience = int(settings["patience"])

    initial = stacked_weights(networks)
    variables = [tf.Variable(a) for pair in initial for a in pair]
    best = [tf.Variable(a) for pair in initial for a in pair]
    momenta = [tf.Variable(tf.zeros_like(v)) for v in variables]
    velocities = [tf.Variable(tf.zeros_like(v)) for v in variables]
    iterations = tf.Variable(0, dtype=tf.int64)
    best_loss = tf.Variable(tf.fill([members], math.inf))
    best_epoch = tf.Variable(tf.zeros([members], tf.int32))
    stopped_epoch = tf.Variable(tf.zeros([members], tf.int32))  # 0: still training
    generators = [tf.random.Generator.from_seed(int(s)) for s in seeds]
    activations = [activation_function(layer.get_config()["activation"])
                   for layer in networks[0].layers]  # fmt: skip

    def member_losses(inputs: tf.Tensor, targets: tf.Tensor) -> tf.Tensor:
        """Mean squared error of each member (M,) on its own rows ``(M, B, d)``."""
        h = inputs
        for position, activation in enumerate(activations):
            h = activation(tf.matmul(h, variables[2 * position]) + variables[2 * position + 1])
        return tf.reduce_mean(tf.square(h - targets), axis=[1, 2])

    def adam_step(gradients: list[tf.Tensor]) -> None:
        """One Adam step of every member (Keras' Adam: the rate at the step count before
        the step, bias corrections of the count after it)."""
        step = tf.cast(iterations, tf.float32)
        lr = rate(step) if callable(rate) else tf.constant(rate, tf.float32)
        count = step + 1.0
        beta_1_power, beta_2_power = tf.pow(BETA_1, count), tf.pow(BETA_2, count)
        for variable, m, v, gradient in zip(variables, momenta, velocities, gradients,
                                            strict=True):  # fmt: skip
            tf.raw_ops.ResourceApplyAdam(
                var=variable.handle, m=m.handle, v=v.handle, beta1_power=beta_1_power,
                beta2_power=beta_2_power, lr=lr, beta1=BETA_1, beta2=BETA_2,
                epsilon=EPSILON, grad=gradient,
            )  # fmt: skip
        iterations.assign_add(1)

    @tf.function(reduce_retracing=True)
    def run_epoch(epoch: tf.Tensor) -> tf.Tensor:
        """One epoch of every member; whether any member is still training after it."""
        order = tf.stack([tf.argsort(g.uniform([n_fit])) for g in generators])
        order = tf.concat([order, order[:, : padded - n_fit]], axis=1)
        for step in tf.range(steps_per_epoch):
            rows = order[:, step * batch : (step + 1) * batch]
            x_batch = tf.gather(x_fit, rows, batch_dims=1)
            y_batch = tf.gather(y_fit, rows, batch_dims=1)
            with tf.GradientTape() as tape:
                loss = tf.reduce_sum(member_losses(x_batch, y_batch))
            adam_step(tape.gradient(loss, variables))
        validation = member_losses(x_val, y_val)
        training = tf.equal(stopped_epoch, 0)
        improved = training & (validation < best_loss)
        for variable, kept in zip(variables, best, strict=True):
            kept.assign(tf.where(tf.reshape(improved, [-1, 1, 1]), variable, kept))
        best_loss.assign(tf.where(improved, validation, best_loss))
        best_epoch.assign(tf.where(improved, epoch, best_epoch))
        exhausted = training & ~improved & (epoch - best_epoch >= patience)
        stopped_epoch.assign(tf.where(exhausted, epoch, stopped_epoch))
        return tf.reduce_any(tf.equal(stopped_epoch, 0))

    epoch = 0
    for epoch in range(1, epochs + 1):
        if not bool(run_epoch(tf.constant(epoch, tf.int32))):
            break
    kept = [v.numpy() for v in best]
    for k, network in enumerate(networks):
        for position, layer in enumerate(network.layers):
            layer.set_weights([kept[2 * position][k], kept[2 * position + 1][k, 0]])
    stopped = stopped_epoch.numpy()
    reports = []
    for k in range(members):
        ran = int(stopped[k]) or epoch
        reports.append(TrainingReport(
            epochs=ran,
            best_epoch=int(best_epoch.numpy()[k]),
            best_validation_loss=float(best_loss.numpy()[k]),
            steps=ran * steps_per_epoch,
            n_fit=n_fit,
            n_validation=n_validation,
        ))  # fmt: skip
    return reports
