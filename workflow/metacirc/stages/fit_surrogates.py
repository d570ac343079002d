"""The training-size sweep of one metamodel method on one model.

For every nested training size ``n`` (the first ``n`` rows of ``train.parquet``, which is
stored in nested order), fit the method from its own seed, save it under
``<surrogates>/<n>/``, predict the whole test set, and record the metrics of every output
(:mod:`metacirc.analysis.metrics`); the fit and predict times go to a table of their
own (timings vary between identical runs, the metrics do not). Sizes are independent:
the surrogate of size ``n`` depends on the first ``n`` training rows, the method's
settings and its seed alone, never on the other sizes of the sweep. A method with
``max_train`` stops there (the exact GP costs O(n³)); the sizes it skipped are listed in
the result so that figures and tables can show the cap, and a cap below every size
fits nothing and says so (an empty metrics table, every size skipped).

What a method predicts comes from its registry entry (``targets``) and the model's
outputs: a signal method predicts the columns of the model's signal (an output of size
> 1), whose scalar features (the output's own ``features``) are assessed as the scalar
outputs they stand for.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from metacirc.analysis.features import signal_features
from metacirc.analysis.metrics import METRIC_COLUMNS, metrics_table, signal_relative_l2
from metacirc.io import write_table
from metacirc.parameters import ParameterSpace
from metacirc.surrogates.registry import METHODS, build_surrogate, method_settings

log = logging.getLogger(__name__)

#: The columns of a sweep's metrics table.
SWEEP_COLUMNS = ["method", "n_train", "output", *METRIC_COLUMNS, "signal_rel_l2"]
#: The columns of a sweep's timings table (seconds of the fit and of the test prediction).
TIMING_COLUMNS = ["method", "n_train", "fit_seconds", "predict_seconds"]


@dataclass
class SweepTargets:
    """What a method predicts on a model: the output columns, and the signal if any
    (its name, and feature -> scalar output its features stand for)."""

    columns: list[str]
    signal: str | None = None
    features: dict[str, str] = field(default_factory=dict)


def sweep_targets(space: ParameterSpace, method: str) -> SweepTargets | None:
    """The columns ``method`` predicts on ``space``; ``None`` if it does not apply there."""
    targets = METHODS[method].targets
    if targets == "signal":
        signals = [o for o in space.outputs if o.size > 1]
        if not signals:
            return None
        return SweepTargets(signals[0].columns, signals[0].name, dict(signals[0].features))
    scalars = [o.name for o in space.scalar_outputs]
    return SweepTargets(scalars) if scalars else None


@dataclass
class SweepResult:
    """Metrics of every (size, output), the timings of every size, the sizes fitted and
    those the cap skipped (``max_train``, ``None`` without a cap)."""

    metrics: pd.DataFrame
    fitted_sizes: list[int]
    skipped_sizes: list[int] = field(default_factory=list)
    timings: pd.DataFrame = field(default_factory=lambda: pd.DataFrame(columns=TIMING_COLUMNS))
    max_train: int | None = None
    #: the same metrics on the held-out design rows (the paper's protocol), where asked
    design_metrics: pd.DataFrame | None = None

    @property
    def capped(self) -> bool:
        """Whether the cap skipped some size (every size, where none was fitted)."""
        return bool(self.skipped_sizes)

    def summary(self) -> dict[str, Any]:
        """What ``sweep.json`` records: the sizes fitted and skipped, and the cap."""
        return {"fitted_sizes": self.fitted_sizes, "skipped_sizes": self.skipped_sizes,
                "max_train": self.max_train}


def run_sweep(
    space: ParameterSpace,
    method: str,
    train: pd.DataFrame,
    test: pd.DataFrame,
    sizes: list[int],
    overrides: Mapping[str, Any] | None,
    seed_of_size,  # Callable[[int], int]
    directory: str | Path,
    threads: int = 1,
    times_s: np.ndarray | None = None,
    design_test: pd.DataFrame | None = None,
) -> SweepResult:
    """Fit ``method`` at every size of ``sizes`` and assess it on ``test``.

    ``seed_of_size(n)`` gives the seed of the fit at size ``n``. ``times_s`` are the
    sample times of the signal (for its scalar features), when the method predicts one;
    ``None``: the signal's own time grid in ``space`` (if it declares one).
    ``design_test``: the held-out rows of the design, assessed too (the paper's protocol,
    beside an independent ``test``), in :attr:`SweepResult.design_metrics`.
    """
    targets = sweep_targets(space, method)
    if targets is None:
        raise ValueError(f"method {method!r} does not apply to model {space.name!r}")
    if targets.signal is not None and times_s is None:
        times_s = space.signal_times(targets.signal)
    settings = method_settings(method, overrides)
    cap = settings.get("max_train")
    inputs = list(space.sampled_inputs)
    names = [p.name for p in inputs]
    directory = Path(directory)
    frames = []
    design_frames = []
    timings = []
    fitted: list[int] = []
    if settings.get("sizes") == "largest" and sizes:  # e.g. nn_ensemble: the full size only
        sizes = [max(sizes)]
    skipped = [n for n in sizes if cap is not None and n > cap]
    for n in sizes:
        if n in skipped:
            continue
        start = time.perf_counter()
        rows = train.iloc[:n]
        surrogate = build_surrogate(
            method, inputs, targets.columns, overrides, seed=seed_of_size(n), threads=threads
        )
        surrogate.fit(rows[names], rows[targets.columns])
        surrogate.save(directory / str(n))
        predicted = surrogate.predict(test[names])
        table = _assess(space, test, predicted, targets, times_s)
        table.insert(0, "n_train", n)
        table.insert(0, "method", method)
        frames.append(table.reindex(columns=SWEEP_COLUMNS))
        if design_test is not None:
            design_table = _assess(space, design_test, surrogate.predict(design_test[names]),
                                   targets, times_s)
            design_table.insert(0, "n_train", n)
            design_table.insert(0, "method", method)
            design_frames.append(design_table.reindex(columns=SWEEP_COLUMNS))
        timings.append({"method": method, "n_train": n, "fit_seconds": surrogate.fit_seconds,
                        "predict_seconds": surrogate.predict_seconds})
        fitted.append(n)
        write_table(
            pd.concat([test[["sample_id"]].reset_index(drop=True),
                       predicted.reset_index(drop=True)], axis=1),
            directory / str(n) / "test_predictions.parquet",
        )
        worst = table.loc[table["output"] != (targets.signal or ""), "q2"].min()
        log.info(
            "%s n=%d: fit %.1f s, predict %.2f s, lowest Q2 %.5f, %s (%.0f s in all)",
            method, n, surrogate.fit_seconds, surrogate.predict_seconds, worst,
            surrogate.info, time.perf_counter() - start,
        )  # fmt: skip
    if skipped and not fitted:
        log.warning("%s: no training size fitted: every size %s exceeds its max_train = %s",
                    method, skipped, cap)
    elif skipped:
        log.info("%s: sizes %s skipped (max_train %s)", method, skipped, cap)
    def combined(parts: list[pd.DataFrame]) -> pd.DataFrame:
        return (pd.concat(parts, ignore_index=True) if parts
                else pd.DataFrame(columns=SWEEP_COLUMNS))

    return SweepResult(combined(frames), fitted, skipped,
                       pd.DataFrame(timings, columns=TIMING_COLUMNS),
                       None if cap is None else int(cap),
                       combined(design_frames) if design_test is not None else None)


def _assess(
    space: ParameterSpace,
    test: pd.DataFrame,
    predicted: pd.DataFrame,
    targets: SweepTargets,
    times_s: np.ndarray | None,
) -> pd.DataFrame:
    ids = test["sample_id"].to_numpy()
    if targets.signal is None:
        table = metrics_table(test, predicted, ids)
        table["signal_rel_l2"] = np.nan
        return table
    observed = test[targets.columns].to_numpy()
    errors = signal_relative_l2(observed, predicted.to_numpy())
    rows = [
        {
            "output": targets.signal,
            "signal_rel_l2": float(np.nanmean(errors)),
            "worst_sample_id": int(ids[int(np.nanargmax(errors))]),
            "q2": 1.0 - float(np.sum((observed - predicted.to_numpy()) ** 2))
            / float(np.sum((observed - observed.mean(axis=0)) ** 2)),
        }
    ]
    table = pd.DataFrame(rows)
    features = targets.features
    scalar_names = {o.name for o in space.scalar_outputs}
    if features and times_s is not None:
        derived = signal_features(times_s, predicted.to_numpy())
        chosen = {out: derived[f] for f, out in features.items() if out in scalar_names}
        feature_table = metrics_table(test, pd.DataFrame(chosen, index=test.index), ids)
        table = pd.concat([table, feature_table], ignore_index=True)
    return table
