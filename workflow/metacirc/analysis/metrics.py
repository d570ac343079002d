"""Test-set metrics of a metamodel, per output column (the paper's section "Metamodel
building and assessment").

For observations ``y`` and predictions ``ŷ`` of one output over the test set:

- ``q2`` = 1 − Σ(y − ŷ)² / Σ(y − ȳ)² (the paper's eq. q2; 1 is perfect);
- ``max_rel_error`` = max |y − ŷ| / |y| and ``p99_rel_error`` its 99th percentile;
- ``max_abs_error`` = max |y − ŷ| (the output's unit), ``rmse``;
- ``max_range_error`` = max |y − ŷ| / (max y − min y): the relative error that stays
  meaningful for outputs that cross or touch zero (``mean_shunt_gradient``), where
  ``max_rel_error`` is dominated by the samples with y ≈ 0;
- ``worst_sample_id``: the test sample of the largest ``|y − ŷ|/|y|`` (or of the largest
  absolute error for outputs that cross zero), so that a reader can look at its inputs;
- ``constant``: the output is constant on the test set up to solver noise (relative
  spread std/|mean| below :data:`~metacirc.surrogates.scaling.CONSTANT_SPREAD`, such as
  Qp:Qs = 1 without a shunt). Its Q² compares the error with that noise and says nothing
  about the metamodel, so it is NaN; the relative errors still judge it.

For a signal (a block of columns of one output), ``signal_rel_l2`` = mean over test
samples of ‖y − ŷ‖₂ / ‖y‖₂.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from metacirc.surrogates.scaling import CONSTANT_SPREAD

METRIC_COLUMNS = [
    "q2",
    "max_rel_error",
    "p99_rel_error",
    "max_abs_error",
    "max_range_error",
    "rmse",
    "crosses_zero",
    "constant",
    "worst_sample_id",
]


def q2_score(observed: np.ndarray, predicted: np.ndarray) -> float:
    """Q² of predictions of one output (1 − residual sum of squares / total)."""
    residual = float(np.sum((observed - predicted) ** 2))
    total = float(np.sum((observed - observed.mean()) ** 2))
    if total == 0.0:
        return 1.0 if residual == 0.0 else float("-inf")
    return 1.0 - residual / total


def output_metrics(
    observed: np.ndarray, predicted: np.ndarray, sample_ids: np.ndarray
) -> dict[str, float]:
    """Every metric of :data:`METRIC_COLUMNS` for one output over the test set."""
    observed = np.asarray(observed, dtype=float)
    predicted = np.asarray(predicted, dtype=float)
    if observed.shape != predicted.shape or observed.ndim != 1:
        raise ValueError(
            f"observed {observed.shape} and predicted {predicted.shape} must be equal 1-D shapes"
        )
    error = np.abs(observed - predicted)
    crosses_zero = bool(observed.min() <= 0.0 <= observed.max())
    with np.errstate(divide="ignore", invalid="ignore"):
        relative = error / np.abs(observed)
    spread = float(observed.max() - observed.min())
    worst = int(np.argmax(error)) if crosses_zero else int(np.nanargmax(relative))
    mean = abs(float(observed.mean()))
    constant = bool(mean > 0.0 and float(observed.std()) < CONSTANT_SPREAD * mean)
    return {
        "q2": float("nan") if constant else q2_score(observed, predicted),
        "max_rel_error": float(np.nanmax(relative)),
        "p99_rel_error": float(np.nanquantile(relative, 0.99)),
        "max_abs_error": float(error.max()),
        "max_range_error": float(error.max() / spread) if spread > 0 else float("nan"),
        "rmse": float(np.sqrt(np.mean(error**2))),
        "crosses_zero": crosses_zero,
        "constant": constant,
        "worst_sample_id": int(sample_ids[worst]),
    }


def metrics_table(
    observed: pd.DataFrame, predicted: pd.DataFrame, sample_ids: np.ndarray
) -> pd.DataFrame:
    """One row per output column of ``predicted``: ``output`` and :data:`METRIC_COLUMNS`."""
    rows = [
        {"output": column, **output_metrics(observed[column].to_numpy(),
                                            predicted[column].to_numpy(), sample_ids)}
        for column in predicted.columns
    ]
    return pd.DataFrame(rows, columns=["output", *METRIC_COLUMNS])


def signal_relative_l2(observed: np.ndarray, predicted: np.ndarray) -> np.ndarray:
    """‖y − ŷ‖₂ / ‖y‖₂ of every signal (rows of ``observed`` and ``predicted``)."""
    norm = np.linalg.norm(observed, axis=1)
    return np.linalg.norm(observed - predicted, axis=1) / np.where(norm > 0, norm, np.nan)
