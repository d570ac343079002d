"""Physiological filter: flag samples whose outputs leave the ranges of the parameter space.

Each scalar output may carry a physiological range ``[low, high]`` (``config/models``, or
overridden per study). A sample is physiological when its status is ``ok`` and every
ranged output lies inside its range. The report counts, per range, the ``ok`` samples it
removes (a sample outside several ranges counts for each) and those it alone removes;
:func:`runs_by_status` counts the runs of every status a model can give (the failed ones
never reach the ranges), so that a status no run got shows as zero.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from metacirc.models.base import OK, STATUSES
from metacirc.parameters import ParameterSpace


def runs_by_status(counts: pd.DataFrame) -> pd.DataFrame:
    """Runs per status (``status, count, fraction``) for every status of
    :data:`metacirc.models.base.STATUSES`, in that order and zeros included, then any
    other status found in ``counts`` (a table of :func:`metacirc.simulation.status_counts`).
    """
    found = dict(zip(counts["status"].astype(str), counts["count"].astype(int), strict=True))
    order = [*STATUSES, *sorted(set(found) - set(STATUSES))]
    total = sum(found.values())
    return pd.DataFrame(
        {
            "status": order,
            "count": [found.get(s, 0) for s in order],
            "fraction": [found.get(s, 0) / total if total else 0.0 for s in order],
        }
    )


def outside_ranges(table: pd.DataFrame, space: ParameterSpace) -> pd.DataFrame:
    """Boolean table, one column per ranged output: ``ok`` sample outside that range."""
    ok = (table["status"] == OK).to_numpy()
    flags = {}
    for output in space.scalar_outputs:
        if output.physiological_range is None:
            continue
        low, high = output.physiological_range
        values = table[output.name].to_numpy(dtype=float)
        outside = np.zeros(len(table), dtype=bool)
        if low is not None:
            outside |= values < low
        if high is not None:
            outside |= values > high
        flags[output.name] = outside & ok
    return pd.DataFrame(flags, index=table.index)


def apply_filter(table: pd.DataFrame, space: ParameterSpace) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Return ``(dataset, report)``.

    ``dataset`` is ``table`` with a boolean ``physiological`` column; ``report`` has one
    row per ranged output (``output, unit, low, high, removed, removed_only_by_this,
    removed_fraction``) and a last row ``all ranges`` with the union.
    """
    flags = outside_ranges(table, space)
    ok = (table["status"] == OK).to_numpy()
    any_outside = flags.to_numpy().any(axis=1) if flags.shape[1] else np.zeros(len(table), bool)
    n_ok = int(ok.sum())
    rows = []
    for output in space.scalar_outputs:
        if output.name not in flags:
            continue
        low, high = output.physiological_range
        column = flags[output.name].to_numpy()
        others = flags.drop(columns=output.name).to_numpy().any(axis=1)
        removed = int(column.sum())
        rows.append(
            {
                "output": output.name,
                "unit": output.unit,
                "low": low,
                "high": high,
                "removed": removed,
                "removed_only_by_this": int((column & ~others).sum()),
                "removed_fraction": removed / n_ok if n_ok else 0.0,
            }
        )
    removed_total = int(any_outside.sum())
    rows.append(
        {
            "output": "all ranges",
            "unit": "",
            "low": None,
            "high": None,
            "removed": removed_total,
            "removed_only_by_this": removed_total,
            "removed_fraction": removed_total / n_ok if n_ok else 0.0,
        }
    )
    dataset = table.copy()
    dataset["physiological"] = ok & ~any_outside
    return dataset, pd.DataFrame(rows)
