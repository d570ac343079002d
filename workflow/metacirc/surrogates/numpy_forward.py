"""NumPy forward pass of fitted dense networks (``nn``, and the members of ``nn_ensemble``),
for callers that evaluate small batches thousands of times (the posterior's sampler).

A TensorFlow call costs most of a millisecond of dispatch whatever its size; the same
networks in NumPy, all members stacked on a leading axis so that one call is a few batched
matrix products, cost about a third of the compiled call on the sampler's batches of 32
rows in float32 (in float64 about as much as it: the activations' exponentials and the
matrix products then take twice as long; ``benchmarks/bench_posterior.py``). The maps
are those of :func:`metacirc.surrogates.nn.tensorflow_forward`, in float64 by default
(the networks compute in float32, so the two agree to about 1e-6 relative): inputs from
their bounds to ``[-1, 1]``, the Dense layers with the network's activation as Keras
defines it, outputs de-standardised, exponentiated where learnt as logarithms, and
constant outputs at their training mean. Not differentiable: gradients stay with the
TensorFlow forward maps.

Which surrogate has one is said by the hook
:meth:`~metacirc.surrogates.base.Surrogate.numpy_predictor`: a fitted plain ``nn`` answers
with a :class:`NetworkPredictor` (built here by :func:`dense_predictor` from the Keras
network and the scalers it hands over), an ensemble of them with all members in one pass
(:func:`ensemble_forward`), any other method with ``None``. The functions below ask a
surrogate that hook and nothing else.
Units: the surrogate's physical inputs and outputs.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.special import erf

from metacirc.surrogates.base import Surrogate
from metacirc.surrogates.scaling import InputScaler, OutputScaler


def _silu(a: np.ndarray) -> np.ndarray:  # in place: a·sigmoid(a) = a / (1 + exp(−a))
    e = np.negative(a)
    with np.errstate(over="ignore"):  # exp(−a) = inf for a ≪ 0: a / inf = −0, the limit
        np.exp(e, out=e)
    e += 1.0
    return np.divide(a, e, out=a)


def _relu(a: np.ndarray) -> np.ndarray:
    return np.maximum(a, 0.0, out=a)


def _tanh(a: np.ndarray) -> np.ndarray:
    return np.tanh(a, out=a)


def _gelu(a: np.ndarray) -> np.ndarray:  # Keras' default: exact, approximate=False
    return 0.5 * a * (1.0 + erf(a / np.sqrt(2.0)))


#: Keras' activations of the Dense layers (:data:`metacirc.surrogates.nn.ACTIVATIONS`;
#: ``linear``: the output layer), each on a fresh pre-activation array, in place where it can.
ACTIVATION_FUNCTIONS: dict[str, Callable[[np.ndarray], np.ndarray]] = {
    "silu": _silu, "swish": _silu, "relu": _relu, "tanh": _tanh, "gelu": _gelu,
    "linear": lambda a: a,
}  # fmt: skip


def _dense_layers(network: Any, method: str) -> list[tuple[np.ndarray, np.ndarray, str]]:
    """``(kernel, bias, activation)`` of each Dense layer of the Keras ``network`` of a
    surrogate of ``method``, in order (float64); ``TypeError`` where it is not a plain
    stack of Dense layers with biases and activations of :data:`ACTIVATION_FUNCTIONS`."""
    layers = []
    for layer in network.layers:
        config = layer.get_config()
        if type(layer).__name__ != "Dense" or not config.get("use_bias", True):
            raise TypeError(f"{method}: layer {layer.name!r} "
                            f"({type(layer).__name__}) is not a Dense layer with a bias")
        activation = config["activation"]
        if not isinstance(activation, str) or activation not in ACTIVATION_FUNCTIONS:
            raise TypeError(f"{method}: activation {activation!r} of layer "
                            f"{layer.name!r} is not one of {sorted(ACTIVATION_FUNCTIONS)}")
        kernel, bias = (np.asarray(w, dtype=float) for w in layer.get_weights())
        layers.append((kernel, bias, activation))
    if not layers:
        raise TypeError(f"{method}: the network has no Dense layers")
    return layers


def _checked_dtype(dtype: type, caller: str) -> None:
    if dtype not in (np.float64, np.float32):
        raise ValueError(f"{caller}: dtype must be float64 or float32, got {dtype}")


@dataclass(frozen=True)
class StackedNetworks:
    """``M`` dense networks of one architecture, stacked on a leading member axis.

    ``low``, ``high`` ``(M, 1, d)``: the input bounds mapped to ``[-1, 1]``; ``kernels``
    ``(M, a, b)`` and ``biases`` ``(M, 1, b)`` per layer with ``activations`` (the last
    layer's ``linear``); ``mean``, ``scale``, ``logged``, ``constant`` ``(M, 1, m)``: each
    member's output scaler; ``dtype``: the floating type of the Dense layers' arithmetic
    (float64, or float32 as the networks were trained: about 3x faster where the
    activations' exponentials dominate; the scalings are float64 either way).
    """

    low: np.ndarray
    high: np.ndarray
    kernels: tuple[np.ndarray, ...]
    biases: tuple[np.ndarray, ...]
    activations: tuple[str, ...]
    mean: np.ndarray
    scale: np.ndarray
    logged: np.ndarray
    constant: np.ndarray
    dtype: type = np.float64

    @property
    def members(self) -> int:
        return int(self.low.shape[0])

    def __call__(self, x: np.ndarray) -> np.ndarray:
        """Every member's physical outputs ``(M, B, m)`` at physical inputs ``(B, d)``."""
        x = np.asarray(x, dtype=float)
        if x.ndim != 2 or x.shape[1] != self.low.shape[2]:
            raise ValueError(f"inputs must be (B, {self.low.shape[2]}), got {x.shape}")
        a = (2.0 * (x[None, :, :] - self.low) / (self.high - self.low) - 1.0).astype(
            self.dtype, copy=False)
        for kernel, bias, activation in zip(self.kernels, self.biases, self.activations,
                                            strict=True):  # fmt: skip
            pre = np.matmul(a, kernel)
            pre += bias
            a = ACTIVATION_FUNCTIONS[activation](pre)
        z = a.astype(float, copy=False)
        value = np.where(self.constant, self.mean, z * self.scale + self.mean)
        return np.where(self.logged, np.exp(np.where(self.logged, value, 0.0)), value)


@dataclass(frozen=True)
class NetworkPredictor:
    """One plain dense network's NumPy forward pass, as the
    :meth:`~metacirc.surrogates.base.Surrogate.numpy_predictor` of an ``nn`` gives it:
    called at physical inputs ``(B, d)``, its mean ``(B, m)`` (physical units) and a zero
    standard deviation (a single network has no spread of its own). ``networks``: the
    network as a :class:`StackedNetworks` of one member, which an ensemble stacks with its
    other members' (:func:`stacked_networks`)."""

    networks: StackedNetworks

    def __call__(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        mean = self.networks(x)[0]
        return mean, np.zeros_like(mean)


def dense_predictor(network: Any, input_scaler: InputScaler, output_scaler: OutputScaler,
                    method: str, dtype: type = np.float64) -> NetworkPredictor:
    """The :class:`NetworkPredictor` of a fitted Keras ``network`` (a plain stack of Dense
    layers) between ``input_scaler`` (its inputs' bounds to ``[-1, 1]``) and
    ``output_scaler`` (its fitted output standardisation), computing in ``dtype``;
    ``method`` names the surrogate in errors. ``TypeError`` where the network is not a
    plain Dense stack."""
    _checked_dtype(dtype, "dense_predictor")
    layers = _dense_layers(network, method)

    def one(value: Any, kind: type = float) -> np.ndarray:  # (1, 1, n) from a vector
        return np.asarray(value, dtype=kind).reshape(1, 1, -1)

    return NetworkPredictor(StackedNetworks(
        low=one(input_scaler.low),
        high=one(input_scaler.high),
        kernels=tuple(kernel[None].astype(dtype) for kernel, _, _ in layers),
        biases=tuple(one(bias).astype(dtype) for _, bias, _ in layers),
        activations=tuple(activation for _, _, activation in layers),
        mean=one(output_scaler.mean),
        scale=one(output_scaler.scale),
        logged=one(output_scaler.logged, bool),
        constant=one(output_scaler.constant, bool),
        dtype=dtype,
    ))


def _network_predictor(surrogate: Surrogate, dtype: type) -> NetworkPredictor:
    """The surrogate's :meth:`~metacirc.surrogates.base.Surrogate.numpy_predictor`, which
    must be one plain network's; ``TypeError`` naming the surrogate where it is not."""
    predictor = surrogate.numpy_predictor(dtype)
    if not isinstance(predictor, NetworkPredictor):
        raise TypeError(f"{surrogate.method_name}: no fitted Keras network of plain Dense "
                        "layers for a NumPy forward pass (a fitted nn has one)")
    return predictor


def supports_numpy_forward(surrogate: Surrogate) -> bool:
    """Whether :func:`stacked_networks` can run ``surrogate``: its
    :meth:`~metacirc.surrogates.base.Surrogate.numpy_predictor` is one plain network's (a
    fitted ``nn`` of Dense layers)."""
    return isinstance(surrogate.numpy_predictor(), NetworkPredictor)


def stacked_networks(surrogates: Sequence[Surrogate], dtype: type = np.float64
                     ) -> StackedNetworks:
    """The fitted ``nn`` surrogates ``surrogates`` (one, or an ensemble's members) as one
    :class:`StackedNetworks` computing in ``dtype``, from their
    :meth:`~metacirc.surrogates.base.Surrogate.numpy_predictor`; ``TypeError`` where one
    has no plain network's (:func:`supports_numpy_forward`) or the architectures differ."""
    _checked_dtype(dtype, "stacked_networks")
    if not surrogates:
        raise ValueError("stacked_networks: no networks given")
    members = [_network_predictor(s, dtype).networks for s in surrogates]
    shapes = [[(k.shape, a) for k, a in zip(m.kernels, m.activations, strict=True)]
              for m in members]
    if any(s != shapes[0] for s in shapes[1:]):
        raise TypeError("stacked_networks: the networks differ in layer shapes or activations")
    if len(members) == 1:
        return members[0]

    def stack(arrays: list[np.ndarray]) -> np.ndarray:  # on the member axis
        return np.concatenate(arrays, axis=0)

    layers = range(len(shapes[0]))
    return StackedNetworks(
        low=stack([m.low for m in members]),
        high=stack([m.high for m in members]),
        kernels=tuple(stack([m.kernels[k] for m in members]) for k in layers),
        biases=tuple(stack([m.biases[k] for m in members]) for k in layers),
        activations=members[0].activations,
        mean=stack([m.mean for m in members]),
        scale=stack([m.scale for m in members]),
        logged=stack([m.logged for m in members]),
        constant=stack([m.constant for m in members]),
        dtype=dtype,
    )


def network_forward(surrogate: Surrogate, dtype: type = np.float64
                    ) -> Callable[[np.ndarray], np.ndarray]:
    """Physical outputs ``(B, m)`` of a fitted ``nn`` surrogate at physical inputs
    ``(B, d)``, in NumPy (what :func:`metacirc.surrogates.nn.tensorflow_forward` computes;
    ``dtype``: see :class:`StackedNetworks`); ``TypeError`` where it has no NumPy forward
    pass (:func:`supports_numpy_forward`)."""
    _checked_dtype(dtype, "network_forward")
    stacked = _network_predictor(surrogate, dtype).networks
    return lambda x: stacked(x)[0]


def ensemble_forward(surrogate: Surrogate, dtype: type = np.float64
                     ) -> Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]]:
    """Mean and calibrated standard deviation ``(B, m)`` of a fitted ``nn_ensemble`` at
    physical inputs ``(B, d)``, all members in one NumPy pass: the numbers of the
    ensemble's ``compiled_predictor`` (members' mean; their ``ddof = 1`` spread through
    the ensemble's split-conformal calibration, its
    :meth:`~metacirc.surrogates.base.Surrogate.spread_calibration`; ``dtype``: see
    :class:`StackedNetworks`)."""
    members = surrogate.member_surrogates()
    calibration = surrogate.spread_calibration()
    if not members or calibration is None:
        raise RuntimeError(f"{surrogate.method}: the surrogate has not been fitted")
    stacked = stacked_networks(members, dtype)
    raw_std = surrogate._raw_std

    def predict(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        outputs = stacked(x)
        return outputs.mean(axis=0), calibration.calibrated_std(raw_std(outputs))

    return predict
