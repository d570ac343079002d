"""Split-conformal calibration of a metamodel's predictive spread, one output at a time.

A metamodel with a spread (the NN ensemble's member standard deviation, the GP's
posterior standard deviation) gives a central interval ``mean ± z·std`` that holds the
nominal share of new points only if the spread is right in size *and* the standardised
errors are Gaussian. Neither holds in general: five members give a noisy spread whose
standardised errors are heavy-tailed, and a GP's kernel is fitted to the likelihood, not
to coverage. The calibration here is split-conformal: on held-out data (training rows the
metamodel was not fitted on) it keeps the scores ``|observed − mean| / std`` of every
output; the half-width of the central interval of level ``p`` is then the
``⌈(n + 1)·p⌉``-th smallest score times the point's std. For data exchangeable with the
held-out rows (the test set: both are random parts of the same pool) this holds at
least the share ``p`` in expectation at *every* level at once, with no assumption on the
shape of the errors; a single variance scale per output would match one level only.

``calibrated_std`` is the half-width of the central 68.27 % interval (one Gaussian sigma):
the one standard deviation to use where a Gaussian error model is needed (a likelihood).
A spread that is exactly zero (an output the metamodel holds constant) is floored, per
output, at ``1e-3`` of its median held-out spread, or ``1e-12`` of its scale where that is
zero too, so that every score is finite.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from metacirc.surrogates.files import reading, write_npz

#: the central level of one Gaussian standard deviation, erf(1/sqrt(2))
ONE_SIGMA_LEVEL = math.erf(1.0 / math.sqrt(2.0))


def gaussian_half_width(level: float) -> float:
    """``z`` with ``P(|Z| <= z) = level`` for a standard normal ``Z`` (0.90 -> 1.645)."""
    from scipy.stats import norm

    _check_level(level)
    return float(norm.ppf(0.5 + level / 2.0))


def _check_level(level: float) -> None:
    if not 0.0 < level < 1.0:
        raise ValueError(f"interval level must lie strictly between 0 and 1, got {level}")


@dataclass
class SpreadCalibration:
    """Conformal scores of every output: ``scores`` (n, m) sorted down each column,
    ``floor`` (m,) the std floor, in the output's physical unit."""

    scores: np.ndarray
    floor: np.ndarray

    @classmethod
    def fit(cls, mean: np.ndarray, std: np.ndarray, observed: np.ndarray) -> SpreadCalibration:
        """Scores of held-out rows: predicted ``mean`` and ``std`` and the ``observed``
        outputs, each (n, m) in physical units."""
        mean, std, observed = (np.asarray(a, dtype=float) for a in (mean, std, observed))
        if not (mean.shape == std.shape == observed.shape) or mean.ndim != 2:
            raise ValueError(
                f"calibration: mean {mean.shape}, std {std.shape} and observed "
                f"{observed.shape} must be (n, m) arrays of one shape"
            )
        if len(mean) < 1:
            raise ValueError("calibration: at least one held-out row is needed")
        if (std < 0).any() or not np.isfinite(std).all():
            raise ValueError("calibration: std must be finite and >= 0")
        scale = np.maximum(np.abs(observed).max(axis=0), 1.0)
        floor = np.maximum(1e-3 * np.median(std, axis=0), 1e-12 * scale)
        calibration = cls(np.empty((0, mean.shape[1])), floor)
        scores = np.abs(observed - mean) / calibration.effective_std(std)
        calibration.scores = np.sort(scores, axis=0)
        return calibration

    @property
    def n(self) -> int:
        """Held-out rows behind the scores."""
        return int(self.scores.shape[0])

    def effective_std(self, std: np.ndarray) -> np.ndarray:
        """``sqrt(std² + floor²)``: the spread the scores are relative to."""
        return np.sqrt(np.square(np.asarray(std, dtype=float)) + np.square(self.floor))

    def quantile(self, level: float) -> np.ndarray:
        """The conformal multiplier of every output at central ``level``: the
        ``⌈(n + 1)·level⌉``-th smallest score; infinite where that rank exceeds ``n`` (too
        few calibration samples to bound the interval at that level: split-conformal then
        gives the whole line, rather than an interval that under-covers)."""
        _check_level(level)
        rank = math.ceil((self.n + 1) * level)
        if rank > self.n:
            return np.full(self.scores.shape[1:], np.inf)
        return self.scores[rank - 1]

    def half_width(self, std: np.ndarray, level: float) -> np.ndarray:
        """Half-width of the calibrated central interval of ``level`` (physical units)."""
        return self.quantile(level) * self.effective_std(std)

    def calibrated_std(self, std: np.ndarray) -> np.ndarray:
        """The calibrated standard deviation: the half-width at one sigma (68.27 %)."""
        return self.half_width(std, ONE_SIGMA_LEVEL)

    def variance_scale(self) -> np.ndarray:
        """The factor on the raw std at the 90 % level, relative to a Gaussian's (1: the
        raw spread was right there; 2: it was half as wide as it should be)."""
        return self.quantile(0.9) / gaussian_half_width(0.9)

    def save(self, path: Path) -> None:
        write_npz(path, scores=self.scores, floor=self.floor)

    @classmethod
    def load(cls, path: Path) -> SpreadCalibration:
        with reading(path), np.load(path) as data:
            return cls(np.array(data["scores"]), np.array(data["floor"]))
