"""Few-to-sequence LSTM surrogate of a signal output (Model 3's organ concentration).

The model inputs, scaled to [-1, 1], are embedded by a dense layer and repeated over
``steps`` time steps together with the step's position in the window (a ramp from -1 to
1); one LSTM layer runs over them, and a dense head turns each step's hidden state into
``samples / steps`` consecutive signal samples. With the default ``steps = 25`` the
recurrent layer runs over an eighth of the 200 samples (8 samples per step), which is what
makes the LSTM trainable on a CPU at every training size of the sweep (a CPU LSTM costs
per step, not per sample: a recurrent step is a dozen small sequential ops). The network
(:class:`FewToSequence`) evaluates its layer graph by a shorter route. The signal is
standardised with one common scale (its early samples are zero for every sample), the
loss is the mean squared error, training as for the dense networks
(:mod:`metacirc.surrogates.training`).
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np

from metacirc.io import atomic_path
from metacirc.surrogates.base import SurrogateInputError
from metacirc.surrogates.files import reading
from metacirc.surrogates.nn import NeuralNetworkSurrogate
from metacirc.surrogates.scaling import OutputScaler
from metacirc.surrogates.tensorflow_setup import configure_tensorflow, keras, tf

WEIGHTS_FILE = "network.weights.h5"
SCALER_FILE = "output_scaler.npz"


class FewToSequence(keras.Model):
    """The few-to-sequence network, whose :meth:`call` takes a shorter route to the same
    function as its layer graph.

    The layer graph (inputs -> ``embedding`` -> ``repeated`` and ``position`` ->
    ``sequence`` -> ``lstm`` -> ``head`` -> ``samples`` -> ``signal``) holds the weights
    and fixes the saved weights file (a file saved before this class loads into it). The
    LSTM's input at step ``t`` is the embedding ``e`` and the ramp value ``r_t``, so its
    input projection ``[e, r_t] W + b`` is ``(e W_e + b) + r_t w_r``: one ``(B, units)``
    product for all steps instead of a ``(B, units + 1)`` product at every step. The
    recurrence is unrolled (the steps are few) rather than run by Keras' generic RNN loop,
    and the head runs on ``(B * steps, units)`` rows (one matrix product, whose kernel
    gradient is one product too, where on ``(B, steps, units)`` it is a batched product
    summed over the batch). Keras' LSTM cell otherwise (gates i, f, c, o; its activations;
    zero initial state): it agrees with the layer graph to float rounding (about 1e-7).
    A training step at batch 512 (25 steps, 32 units) costs about 18 ms of CPU against
    24 ms through the layer graph; tracing it costs about 1 s more (once per sweep).
    """

    def call(self, inputs: tf.Tensor, training: bool | None = None) -> tf.Tensor:
        """Signal (B, samples) of scaled inputs (B, d)."""
        cell = self.get_layer("lstm").cell
        steps = self.get_layer("repeated").n
        units = cell.units
        embedded = self.get_layer("embedding")(inputs)
        kernel = cell.kernel
        ramp = tf.constant(np.linspace(-1.0, 1.0, steps, dtype="float32")[:, None, None])
        # (steps, B, 4 units): every step's input projection and bias, unstacked in one op
        projected = tf.unstack(
            (tf.matmul(embedded, kernel[:units]) + cell.bias)[None] + ramp * kernel[units]
        )
        sigmoid, tanh = cell.recurrent_activation, cell.activation
        states = []
        hidden = carry = None  # zero initial state: step 0 has no recurrent or forget term
        for z in projected:
            if hidden is not None:
                z = z + tf.matmul(hidden, cell.recurrent_kernel)
            gate_in, gate_forget, candidate, gate_out = tf.split(z, 4, axis=-1)
            update = sigmoid(gate_in) * tanh(candidate)
            carry = update if carry is None else sigmoid(gate_forget) * carry + update
            hidden = sigmoid(gate_out) * tanh(carry)
            states.append(hidden)
        states = tf.stack(states, axis=1)
        sequence = tf.reshape(states, (-1, units))
        samples = self.get_layer("samples")(self.get_layer("head")(sequence))
        return tf.reshape(samples, (-1, steps * samples.shape[-1]))


def few_to_sequence_network(
    n_inputs: int, n_samples: int, steps: int, units: int, head: int
) -> FewToSequence:
    """Inputs (B, d) -> signal (B, n_samples) through one LSTM over ``steps`` steps."""
    if n_samples % steps:
        divisors = [k for k in range(1, n_samples + 1) if n_samples % k == 0]
        raise SurrogateInputError(
            f"lstm setting steps: {steps} does not divide the signal's {n_samples} samples; "
            f"allowed values are {divisors}"
        )
    per_step = n_samples // steps
    inputs = keras.Input(shape=(n_inputs,), name="inputs")
    embedded = keras.layers.Dense(units, activation="silu", name="embedding")(inputs)
    repeated = keras.layers.RepeatVector(steps, name="repeated")(embedded)
    ramp = np.linspace(-1.0, 1.0, steps, dtype="float32").reshape(1, steps, 1)
    position = keras.layers.Lambda(
        lambda tensor: keras.ops.broadcast_to(
            keras.ops.convert_to_tensor(ramp), (keras.ops.shape(tensor)[0], steps, 1)
        ),
        output_shape=(steps, 1),
        name="position",
    )(repeated)
    sequence = keras.layers.Concatenate(axis=-1, name="sequence")([repeated, position])
    hidden = keras.layers.LSTM(units, return_sequences=True, name="lstm")(sequence)
    hidden = keras.layers.Dense(head, activation="silu", name="head")(hidden)
    samples = keras.layers.Dense(per_step, name="samples")(hidden)
    signal = keras.layers.Reshape((n_samples,), name="signal")(samples)
    return FewToSequence(inputs, signal, name="few_to_sequence")


class LstmSurrogate(NeuralNetworkSurrogate):
    """One LSTM block from the inputs to every sample of a signal (prediction and the
    differentiable forward map as for the dense networks)."""

    method = "lstm"
    _architecture_settings = ("steps", "units", "dense_head")

    # Fitted as the dense network (NeuralNetworkSurrogate._fit) with this network, the
    # signal's samples scaled together and not logged.
    _log_outputs = False

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.signal = True  # its outputs are always the samples of one signal

    def _network(self, n_inputs: int, n_samples: int) -> keras.Model:
        return few_to_sequence_network(
            n_inputs,
            n_samples,
            int(self.settings["steps"]),
            int(self.settings["units"]),
            int(self.settings["dense_head"]),
        )

    def _save_state(self, directory: Path) -> None:
        # the position ramp is a Lambda layer: store the weights, rebuild the architecture;
        # Keras insists on the suffix .weights.h5, so the temporary name keeps it whole
        partial = directory / f".partial.{WEIGHTS_FILE}"
        self.network.save_weights(partial)
        os.replace(partial, directory / WEIGHTS_FILE)
        with atomic_path(directory / SCALER_FILE) as tmp:
            self.output_scaler.save(tmp)

    def _load_state(self, directory: Path) -> None:
        configure_tensorflow(self.threads)
        with reading(directory / SCALER_FILE):
            self.output_scaler = OutputScaler.load(directory / SCALER_FILE)
        self.network = self._network(len(self.inputs), len(self.output_names))
        with reading(directory / WEIGHTS_FILE):
            self.network.load_weights(directory / WEIGHTS_FILE)
