"""Feed-forward neural-network surrogate (Keras 3 on TensorFlow), one network for all
outputs of a model.

Inputs are scaled from their bounds to [-1, 1]; outputs are log-transformed where positive
(``log_outputs``) and standardised (the samples of a signal, ``nn_signal``, with one common
scale); the loss is the mean squared error on the standardised
outputs, minimised by Adam with early stopping on a validation part of the training set
(best weights restored; :mod:`metacirc.surrogates.training`). The paper's network is
``hidden_layers: [64, 32, 32]``, ReLU, constant learning rate (method ``nn_paper``); the
default ``nn`` is wider, with SiLU, a cosine learning-rate decay and log outputs: at
Model 1's full training size its worst test error is 8x lower (3.4 % against 29 %) for
3x the fit time (see the README).

The saved network (``network.keras``) has named layers and no save date or object ids,
so that the same fit saves the same bytes.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from metacirc.io import atomic_path
from metacirc.surrogates.base import BatchedPredictor, Surrogate
from metacirc.surrogates.files import normalise_keras_archive, reading
from metacirc.surrogates.numpy_forward import dense_predictor
from metacirc.surrogates.scaling import OutputScaler
from metacirc.surrogates.tensorflow_setup import configure_tensorflow, keras, seed_everything, tf
from metacirc.surrogates.training import predict_in_batches, train_network

NETWORK_FILE = "network.keras"
SCALER_FILE = "output_scaler.npz"
ACTIVATIONS = ("relu", "silu", "tanh", "gelu")


def dense_network(n_inputs: int, n_outputs: int, hidden: list[int], activation: str) -> keras.Model:
    """A fully connected network ``n_inputs -> hidden... -> n_outputs`` (linear last layer).

    Layers carry fixed names (``hidden_1``, ..., ``outputs``), not Keras' per-process
    counters, so that equal networks save equal files."""
    if activation not in ACTIVATIONS:
        raise ValueError(f"setting activation: {activation!r} is not one of {list(ACTIVATIONS)}")
    layers = [keras.Input(shape=(n_inputs,), name="inputs")]
    layers += [keras.layers.Dense(width, activation=activation, name=f"hidden_{k}")
               for k, width in enumerate(hidden, start=1)]  # fmt: skip
    layers.append(keras.layers.Dense(n_outputs, name="outputs"))
    return keras.Sequential(layers, name="network")


def tensorflow_forward(surrogate: Surrogate):  # -> Callable[[tf.Tensor], tf.Tensor]
    """A differentiable TensorFlow function of a fitted network surrogate (``nn`` or
    ``lstm``): physical inputs (B, d) -> physical outputs (B, m).

    For gradient-based inverse problems: the scalers are TensorFlow ops around the
    network, so gradients flow from physical outputs to physical inputs.
    """
    inputs_scaler = surrogate.input_scaler.as_constants(lambda a: tf.constant(a, tf.float32))
    scaler = surrogate.output_scaler
    mean = tf.constant(scaler.mean, tf.float32)
    scale = tf.constant(scaler.scale, tf.float32)
    logged = tf.constant(scaler.logged)
    constant = tf.constant(scaler.constant)
    network = surrogate.network

    def forward(inputs: tf.Tensor) -> tf.Tensor:
        z = network(inputs_scaler.transform(tf.cast(inputs, tf.float32)), training=False)
        value = tf.where(constant, mean, z * scale + mean)
        return tf.where(logged, tf.exp(tf.where(logged, value, 0.0)), value)

    return forward


class NeuralNetworkSurrogate(Surrogate):
    """A multilayer perceptron from the model inputs to every output column at once."""

    method = "nn"
    #: the settings that shape the network (:meth:`_network`): with the input and output
    #: counts, the key under which fits of one architecture share their compiled training
    _architecture_settings: tuple[str, ...] = ("hidden_layers", "activation")

    def _fit(self, x: np.ndarray, y: np.ndarray) -> None:
        configure_tensorflow(self.threads)
        seed_everything(self.seed)
        self.output_scaler = OutputScaler.fit(
            y, log_positive=self._log_outputs, common_scale=self.signal
        )
        n_inputs, n_outputs = x.shape[1], y.shape[1]
        self.network = self._network(n_inputs, n_outputs)
        key = (type(self).__name__, n_inputs, n_outputs,
               *(json.dumps(self.settings[name]) for name in self._architecture_settings))
        report = train_network(
            self.network,
            self.input_scaler.transform(x),
            self.output_scaler.transform(y),
            self.settings,
            self.seed,
            architecture=(key, lambda: self._network(n_inputs, n_outputs)),
        )
        self.info = {
            **report.as_dict(),
            "logged_outputs": int(self.output_scaler.logged.sum()),
            "constant_outputs": [
                name for name, c in zip(self.output_names, self.output_scaler.constant,
                                        strict=True) if c
            ],
        }

    @property
    def _log_outputs(self) -> bool:
        """Whether positive outputs are learnt as logarithms (setting ``log_outputs``)."""
        return bool(self.settings["log_outputs"])

    def _network(self, n_inputs: int, n_outputs: int) -> keras.Model:
        """The untrained network: dense layers of the settings' widths and activation."""
        return dense_network(n_inputs, n_outputs, list(self.settings["hidden_layers"]),
                             self.settings["activation"])

    def _predict(self, x: np.ndarray) -> np.ndarray:
        z = predict_in_batches(self.network, self.input_scaler.transform(x))
        return self.output_scaler.inverse(z)

    def tensorflow_forward(self):  # -> Callable[[tf.Tensor], tf.Tensor]
        """See :func:`tensorflow_forward`."""
        return tensorflow_forward(self)

    def numpy_predictor(self, dtype: type = np.float64) -> BatchedPredictor | None:
        """The network in NumPy, computing in ``dtype`` (float64 or float32): mean
        ``(B, m)`` at physical inputs ``(B, d)``, physical units, with a zero standard
        deviation (one network has no spread; :func:`~metacirc.surrogates.numpy_forward.
        dense_predictor`, the numbers of :func:`tensorflow_forward` to float32 rounding).
        ``None`` before the fit, and for a subclass whose network is not a plain stack of
        Dense layers (``lstm``)."""
        if not self.fitted:
            return None
        try:
            return dense_predictor(self.network, self.input_scaler, self.output_scaler,
                                   self.method_name, dtype)
        except TypeError:  # layers other than Dense: no NumPy copy of this network
            return None

    def _save_state(self, directory: Path) -> None:
        with atomic_path(directory / NETWORK_FILE) as tmp:
            self.network.save(tmp)
            normalise_keras_archive(tmp)
        with atomic_path(directory / SCALER_FILE) as tmp:
            self.output_scaler.save(tmp)

    def _load_state(self, directory: Path) -> None:
        configure_tensorflow(self.threads)
        with reading(directory / NETWORK_FILE):
            self.network = keras.models.load_model(directory / NETWORK_FILE, compile=False)
        with reading(directory / SCALER_FILE):
            self.output_scaler = OutputScaler.load(directory / SCALER_FILE)
