"""Coverage of a metamodel's predictive intervals on the test set, before and after the
calibration of its spread.

For a method with a predictive standard deviation (the registry's ``predicts_std``: the
NN ensemble, the GP) and every output and level ``p`` (default 50, 90 and 95 %): the share
of test points inside the central interval

* *raw*: ``mean ± z_p·std`` with the method's own std and the Gaussian ``z_p``;
* *calibrated*: ``mean ± q_p·std``, ``q_p`` the split-conformal quantile of the scores
  ``|observed − mean| / std`` on held-out training rows
  (:class:`~metacirc.surrogates.calibration.SpreadCalibration`).

The held-out rows: the ensemble keeps its own (a seeded share of its training rows,
stored with it); for any other method they are the training rows after the ones it was
fitted on (the training set is in nested order, so the rows after the first ``n_train``
were never seen by a fit of size ``n_train``), at most ``max_calibration`` of them. A
method fitted on the whole training set has none, and its calibrated columns are NaN.
"""

from __future__ import annotations

import logging
from collections.abc import Sequence

import numpy as np
import pandas as pd

from metacirc.surrogates.base import Surrogate
from metacirc.surrogates.calibration import SpreadCalibration, gaussian_half_width

log = logging.getLogger(__name__)

LEVELS = (0.5, 0.9, 0.95)
#: Columns of the coverage table, in order.
COLUMNS = ("method", "output", "level", "coverage_raw", "coverage_calibrated",
           "half_width_raw", "half_width_calibrated", "n_test", "n_calibration")


def raw_spread(surrogate: Surrogate, X: pd.DataFrame) -> tuple[np.ndarray, np.ndarray]:
    """Mean and the method's own (uncalibrated) standard deviation at ``X``, (n, m) each."""
    mean = surrogate.predict(X).to_numpy()
    return mean, surrogate.predict_raw_std(X).to_numpy()


def held_out_calibration(
    surrogate: Surrogate, train: pd.DataFrame, max_calibration: int = 2500
) -> SpreadCalibration | None:
    """The calibration of ``surrogate``'s spread: its own stored one, else one fitted on
    the training rows after its first ``n_train`` (``None`` where there are none)."""
    stored = surrogate.spread_calibration()
    if stored is not None:
        return stored
    rows = train.iloc[surrogate.n_train : surrogate.n_train + max_calibration]
    if rows.empty:
        log.warning("%s: fitted on all %d training rows; no held-out rows to calibrate on",
                    surrogate.method_name, len(train))
        return None
    mean, std = raw_spread(surrogate, rows[surrogate.input_names])
    return SpreadCalibration.fit(mean, std, rows[surrogate.output_names].to_numpy())


def coverage_table(
    method: str,
    output_names: Sequence[str],
    observed: np.ndarray,
    mean: np.ndarray,
    std: np.ndarray,
    calibration: SpreadCalibration | None,
    levels: Sequence[float] = LEVELS,
) -> pd.DataFrame:
    """One row per (output, level): the test shares inside the raw and the calibrated
    interval (``coverage_*``, in [0, 1]) and their mean half-widths (physical units)."""
    observed, mean, std = (np.asarray(a, dtype=float) for a in (observed, mean, std))
    if not observed.shape == mean.shape == std.shape == (len(observed), len(output_names)):
        raise ValueError(
            f"coverage: observed {observed.shape}, mean {mean.shape} and std {std.shape} "
            f"must be (n, {len(output_names)})"
        )
    error = np.abs(observed - mean)
    rows = []
    for level in levels:
        raw = gaussian_half_width(level) * std
        calibrated = (calibration.half_width(std, level) if calibration is not None
                      else np.full_like(std, np.nan))  # fmt: skip
        raw_share = (error <= raw).mean(axis=0)
        calibrated_share = ((error <= calibrated).mean(axis=0) if calibration is not None
                            else np.full(len(output_names), np.nan))  # fmt: skip
        for k, output in enumerate(output_names):
            rows.append((method, output, float(level), float(raw_share[k]),
                         float(calibrated_share[k]), float(raw[:, k].mean()),
                         float(calibrated[:, k].mean()), len(observed),
                         calibration.n if calibration is not None else 0))
    return pd.DataFrame(rows, columns=list(COLUMNS))


def assess_coverage(
    surrogates: dict[str, Surrogate],
    train: pd.DataFrame,
    test: pd.DataFrame,
    levels: Sequence[float] = LEVELS,
    max_calibration: int = 2500,
) -> pd.DataFrame:
    """:func:`coverage_table` of every surrogate (method -> fitted surrogate) on ``test``."""
    tables = []
    for method, surrogate in surrogates.items():
        calibration = held_out_calibration(surrogate, train, max_calibration)
        mean, std = raw_spread(surrogate, test[surrogate.input_names])
        observed = test[surrogate.output_names].to_numpy()
        tables.append(coverage_table(method, surrogate.output_names, observed, mean, std,
                                     calibration, levels))  # fmt: skip
    if not tables:
        raise ValueError("coverage: no metamodel with a predictive std to assess")
    return pd.concat(tables, ignore_index=True)


def coverage_summary(table: pd.DataFrame, level: float = 0.9,
                     band: tuple[float, float] = (0.88, 0.92)) -> pd.DataFrame:
    """Per method at ``level``: the lowest and highest coverage over the outputs, raw and
    calibrated, and whether every calibrated one lies in ``band``."""
    rows = table[np.isclose(table["level"], level)]
    summary = rows.groupby("method", sort=False).agg(
        raw_min=("coverage_raw", "min"), raw_max=("coverage_raw", "max"),
        calibrated_min=("coverage_calibrated", "min"),
        calibrated_max=("coverage_calibrated", "max"),
    ).reset_index()  # fmt: skip
    summary["calibrated_in_band"] = (summary["calibrated_min"] >= band[0]) & (
        summary["calibrated_max"] <= band[1]
    )
    summary.insert(1, "level", level)
    return summary
