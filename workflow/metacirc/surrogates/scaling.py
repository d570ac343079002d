"""Input and output scaling shared by the surrogates (callers see physical units only).

Inputs map linearly from their sampling bounds to [-1, 1], for every method
(:class:`InputScaler`, also on TensorFlow tensors for the differentiable forward maps).
Outputs are standardised
(z-score) after an optional log transform of the columns that are positive on the
training set: the 0D outputs are mostly positive quantities spanning an order of
magnitude, for which relative errors matter, and a log makes their errors relative.

An output that is constant on the training set up to solver noise (relative spread below
:data:`CONSTANT_SPREAD`, such as Qp:Qs = 1 of the model without a shunt) is not learnt:
its z-score would be pure noise, which a network can only overfit (and its validation
loss then stops the training of every other output early). Its prediction is its
training mean.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from metacirc.surrogates.files import write_npz

#: Relative spread (std / |mean|) below which a training output counts as constant.
CONSTANT_SPREAD = 1e-3


@dataclass
class InputScaler:
    """Linear map of each input from ``[low, high]`` to ``[-1, 1]``.

    ``transform`` is plain arithmetic, so it also maps TensorFlow tensors (see
    :meth:`as_constants`)."""

    low: np.ndarray
    high: np.ndarray

    def transform(self, x):  # np.ndarray or tf.Tensor -> the same
        return 2.0 * (x - self.low) / (self.high - self.low) - 1.0

    def as_constants(self, convert) -> InputScaler:  # convert: array -> tensor
        """The same map with bounds converted by ``convert`` (e.g. to float32 tensors)."""
        return InputScaler(convert(self.low), convert(self.high))


@dataclass
class OutputScaler:
    """Per column: ``log`` where ``logged``, then ``(value - mean) / scale``; a ``constant``
    column transforms to 0 and comes back as its mean."""

    logged: np.ndarray
    mean: np.ndarray
    scale: np.ndarray
    constant: np.ndarray | None = None

    def __post_init__(self) -> None:
        if self.constant is None:
            self.constant = np.zeros(self.mean.shape, dtype=bool)

    @classmethod
    def fit(cls, y: np.ndarray, log_positive: bool, common_scale: bool = False) -> OutputScaler:
        """Scaler for training outputs ``y`` (n, m).

        ``log_positive``: log-transform the columns whose training values are all > 0.
        ``common_scale``: one scale for all columns (the columns of a signal, some of
        which are nearly constant), instead of one per column.
        """
        logged = np.all(y > 0.0, axis=0) if log_positive else np.zeros(y.shape[1], dtype=bool)
        z = np.where(logged, np.log(np.where(logged, y, 1.0)), y)
        mean = z.mean(axis=0)
        if common_scale:
            scale = np.full(y.shape[1], float(np.std(z - mean)) or 1.0)
            constant = np.zeros(y.shape[1], dtype=bool)
        else:
            scale = z.std(axis=0)
            spread = y.std(axis=0) / np.maximum(np.abs(y.mean(axis=0)), 1e-300)
            constant = spread < CONSTANT_SPREAD
            scale = np.where((scale > 0.0) & ~constant, scale, 1.0)
        return cls(logged, mean, scale, constant)

    def transform(self, y: np.ndarray) -> np.ndarray:
        z = np.where(self.logged, np.log(np.where(self.logged, y, 1.0)), y)
        return np.where(self.constant, 0.0, (z - self.mean) / self.scale)

    def inverse(self, z: np.ndarray) -> np.ndarray:
        value = np.where(self.constant, self.mean, z * self.scale + self.mean)
        return np.where(self.logged, np.exp(np.where(self.logged, value, 0.0)), value)

    def save(self, path: Path) -> None:
        write_npz(path, logged=self.logged, mean=self.mean, scale=self.scale,
                  constant=self.constant)

    @classmethod
    def load(cls, path: Path) -> OutputScaler:
        with np.load(path) as data:
            constant = data["constant"] if "constant" in data.files else None
            return cls(data["logged"], data["mean"], data["scale"], constant)
