"""Scalar features of a sampled signal: peak time, peak value and area under the curve.

Used to turn a predicted concentration signal (Model 3) into the model's scalar outputs,
the way the model computes them on its fine grid: the discrete maximum refined by the
parabola through it and its two neighbours, and the area by trapezoids.
"""

from __future__ import annotations

import numpy as np


def signal_features(times_s: np.ndarray, signals: np.ndarray) -> dict[str, np.ndarray]:
    """``peak_time`` (s), ``peak`` (signal unit) and ``area`` (unit·s) of each row of
    ``signals`` (n, k) sampled at ``times_s`` (k,), equispaced."""
    signals = np.asarray(signals, dtype=float)
    n, k = signals.shape
    step = float(times_s[1] - times_s[0])
    best = np.argmax(signals, axis=1)
    rows = np.arange(n)
    peak_time = times_s[best].astype(float)
    peak = signals[rows, best].copy()
    inner = (best > 0) & (best < k - 1)
    left = signals[rows[inner], best[inner] - 1]
    centre = signals[rows[inner], best[inner]]
    right = signals[rows[inner], best[inner] + 1]
    curvature = left - 2.0 * centre + right
    concave = curvature < 0.0
    shift = np.where(concave, 0.5 * (left - right) / np.where(concave, curvature, 1.0), 0.0)
    peak_time[inner] += shift * step
    peak[inner] = centre - 0.25 * (left - right) * shift
    area = np.trapezoid(signals, times_s, axis=1)
    return {"peak_time": peak_time, "peak": peak, "area": area}
