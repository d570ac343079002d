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
Units: the surrogate's physical inputs and outputs.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from scipy.special import erf

from metacirc.surrogates.base import Surrogate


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


def _dense_layers(surrogate: Surrogate) -> list[tuple[np.ndarray, np.ndarray, str]]:
    """``(kernel, bias, activation)`` of each Dense layer of the surrogate's network, in
    order (float64); ``TypeError`` where it is not a plain stack of Dense layers."""
    network = getattr(surrogate, "network", None)
    if network is None:
        raise TypeError(f"{surrogate.method}: no fitted Keras network for a NumPy forward pass")
    layers = []
    for layer in network.layers:
        config = layer.get_config()
        if type(layer).__name__ != "Dense" or not config.get("use_bias", True):
            raise TypeError(f"{surrogate.method}: layer {layer.name!r} "
                            f"({type(layer).__name__}) is not a Dense layer with a bias")
        activation = config["activation"]
        if not isinstance(activation, str) or activation not in ACTIVATION_FUNCTIONS:
            raise TypeError(f"{surrogate.method}: activation {activation!r} of layer "
                            f"{layer.name!r} is not one of {sorted(ACTIVATION_FUNCTIONS)}")
        kernel, bias = (np.asarray(w, dtype=float) for w in layer.get_weights())
        layers.append((kernel, bias, activation))
    if not layers:
        raise TypeError(f"{surrogate.method}: the network has no Dense layers")
    return layers


def supports_numpy_forward(surrogate: Surrogate) -> bool:
    """Whether :func:`stacked_networks` can run ``surrogate`` (a fitted plain Dense
    network with an output scaler)."""
    try:
        _dense_layers(surrogate)
    except TypeError:
        return False
    return getattr(surrogate, "output_scaler", None) is not None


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


def stacked_networks(surrogates: Sequence[Surrogate], dtype: type = np.float64
                     ) -> StackedNetworks:
    """The fitted ``nn`` surrogates ``surrogates`` (one, or an ensemble's members) as one
    :class:`StackedNetworks` computing in ``dtype``; ``TypeError`` where one is not a plain
    Dense network or the architectures differ."""
    if dtype not in (np.float64, np.float32):
        raise ValueError(f"stacked_networks: dtype must be float64 or float32, got {dtype}")
    if not surrogates:
        raise ValueError("stacked_networks: no networks given")
    layers = [_dense_layers(s) for s in surrogates]
    shapes = [[(k.shape, a) for k, _, a in member] for member in layers]
    if any(s != shapes[0] for s in shapes[1:]):
        raise TypeError("stacked_networks: the networks differ in layer shapes or activations")
    scalers = [s.output_scaler for s in surrogates]
    if any(s is None for s in scalers):
        raise TypeError("stacked_networks: a network has no output scaler (not fitted)")

    def stack(values) -> np.ndarray:  # (M, 1, n) from M vectors of length n
        return np.stack([np.asarray(v).reshape(1, -1) for v in values])

    return StackedNetworks(
        low=stack(np.asarray(s.input_scaler.low, float) for s in surrogates),
        high=stack(np.asarray(s.input_scaler.high, float) for s in surrogates),
        kernels=tuple(np.stack([m[k][0] for m in layers]).astype(dtype)
                      for k in range(len(layers[0]))),
        biases=tuple(stack(m[k][1] for m in layers).astype(dtype)
                     for k in range(len(layers[0]))),
        activations=tuple(a for _, _, a in layers[0]),
        mean=stack(np.asarray(s.mean, float) for s in scalers),
        scale=stack(np.asarray(s.scale, float) for s in scalers),
        logged=stack(np.asarray(s.logged, bool) for s in scalers),
        constant=stack(np.asarray(s.constant, bool) for s in scalers),
        dtype=dtype,
    )


def network_forward(surrogate: Surrogate, dtype: type = np.float64
                    ) -> Callable[[np.ndarray], np.ndarray]:
    """Physical outputs ``(B, m)`` of a fitted ``nn`` surrogate at physical inputs
    ``(B, d)``, in NumPy (what :func:`metacirc.surrogates.nn.tensorflow_forward` computes;
    ``dtype``: see :class:`StackedNetworks`)."""
    stacked = stacked_networks([surrogate], dtype)
    return lambda x: stacked(x)[0]


def ensemble_forward(surrogate: Surrogate, dtype: type = np.float64
                     ) -> Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]]:
    """Mean and calibrated standard deviation ``(B, m)`` of a fitted ``nn_ensemble`` at
    physical inputs ``(B, d)``, all members in one NumPy pass: the numbers of the
    ensemble's ``compiled_predictor`` (members' mean; their ``ddof = 1`` spread through
    the ensemble's split-conformal calibration; ``dtype``: see :class:`StackedNetworks`)."""
    members = surrogate.member_surrogates()
    if not members:
        raise RuntimeError(f"{surrogate.method}: the surrogate has not been fitted")
    stacked = stacked_networks(members, dtype)
    calibration = surrogate._ready_calibration()
    raw_std = surrogate._raw_std

    def predict(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        outputs = stacked(x)
        return outputs.mean(axis=0), calibration.calibrated_std(raw_std(outputs))

    return predict
