"""Simulation of a design in shards, and the merge of shards back into one table.

A shard is a contiguous block of design rows. Inside it, samples are simulated in batches
(progress is logged per batch). Results depend on each sample alone, so the merged table is
the same bit for bit whatever the shard count, batch size or thread count.

If a model raises on a batch (a bug, not a failed sample: models report those with a
status), the batch is retried sample by sample and only the samples that raise are kept
with status ``simulation_error`` and the exception as reason. A run never crashes on one
bad sample.
"""

from __future__ import annotations

import logging
import re
import time

import numpy as np
import pandas as pd

from metacirc.models.base import SIMULATION_ERROR, Model, require_numbers
from metacirc.parameters import ParameterSpaceError

log = logging.getLogger(__name__)


def parse_scatteritem(item: str) -> tuple[int, int]:
    """``"3-of-8"`` (Snakemake's scatter item) -> ``(3, 8)``."""
    match = re.fullmatch(r"(\d+)-of-(\d+)", item)
    if not match:
        raise ValueError(f"scatter item must look like 'i-of-n', got {item!r}")
    index, count = int(match[1]), int(match[2])
    if not 1 <= index <= count:
        raise ValueError(f"scatter item {item!r}: index must be within 1..{count}")
    return index, count


def shard_rows(n_rows: int, index: int, count: int) -> slice:
    """Rows of shard ``index`` (1-based) of ``count`` over ``n_rows`` rows, as a slice."""
    bounds = np.linspace(0, n_rows, count + 1).round().astype(int)
    return slice(int(bounds[index - 1]), int(bounds[index]))


def _simulate_robust(model: Model, inputs: pd.DataFrame) -> pd.DataFrame:
    try:
        return model.simulate(inputs)
    except ParameterSpaceError:
        raise  # the design does not fit the model: no sample can run, say so now
    except Exception as batch_error:  # a model bug: isolate the samples that trigger it
        log.warning("batch of %d samples raised %r; retrying one by one", len(inputs), batch_error)
        rows, errors = [], 0
        for label in inputs.index:
            one = inputs.loc[[label]]
            try:
                rows.append(model.simulate(one))
            except Exception as error:
                errors += 1
                failed = pd.DataFrame(
                    {c: [np.nan] for c in model.space.output_columns}, index=one.index
                )
                failed["status"] = SIMULATION_ERROR
                failed["reason"] = f"{type(error).__name__}: {error}"
                rows.append(failed)
        if errors == len(inputs):
            raise RuntimeError(
                f"every one of {len(inputs)} samples raised; the model itself is broken"
            ) from batch_error
        return pd.concat(rows)


def simulate_design(
    model: Model, design: pd.DataFrame, batch_size: int = 2048, label: str = ""
) -> pd.DataFrame:
    """Simulate every row of ``design`` (``sample_id`` plus input columns).

    Returns ``design`` joined with the model's output columns, extra columns, ``status``
    and ``reason``, in the row order of ``design``. An input value that is not a number (a
    string) is a ``ParameterSpaceError`` naming its column and ``sample_id``, raised before
    any sample runs.
    """
    if batch_size < 1:
        raise ValueError(f"batch_size must be a positive integer, got {batch_size}")
    # indexed by sample_id: a model sees which samples it runs (a user model's program
    # gets them in its input table), and an error names the sample
    inputs = design.drop(columns=["sample_id"]).set_axis(design["sample_id"].to_numpy())
    # a value that is no number fails the shard before any batch runs, naming its sample
    require_numbers(model.space, inputs, "sample_id")
    parts = []
    start = time.perf_counter()
    for first in range(0, len(design), batch_size):
        batch = inputs.iloc[first : first + batch_size]
        parts.append(_simulate_robust(model, batch))
        done = first + len(batch)
        elapsed = time.perf_counter() - start
        log.info(
            "%s%d/%d samples (%.0f%%), %.1f s, %.1f runs/s",
            f"{label}: " if label else "",
            done,
            len(design),
            100.0 * done / len(design),
            elapsed,
            done / elapsed if elapsed > 0 else float("inf"),
        )
    if not parts:  # an empty shard (more shards than samples)
        empty = pd.DataFrame({c: pd.Series(dtype=float) for c in model.space.output_columns})
        empty["status"] = pd.Series(dtype=str)
        empty["reason"] = pd.Series(dtype=str)
        return pd.concat([design.reset_index(drop=True), empty], axis=1)
    results = pd.concat(parts)
    results.index = design.index
    return pd.concat([design, results], axis=1).reset_index(drop=True)


def merge_shards(shards: list[pd.DataFrame]) -> pd.DataFrame:
    """Concatenate shard tables in ``sample_id`` order; check none is missing or repeated."""
    if not shards:
        raise ValueError("no shard tables to merge")
    columns = max(shards, key=len).columns  # an empty shard may lack a model's extra columns
    table = pd.concat(shards, ignore_index=True)[columns]
    table = table.sort_values("sample_id", kind="stable")
    ids = table["sample_id"].to_numpy()
    expected = np.arange(len(ids))
    if not np.array_equal(ids, expected):
        missing = np.setdiff1d(expected, ids)
        raise ValueError(
            f"shards do not cover the design: {len(missing)} sample ids missing "
            f"(first {missing[:5].tolist()}) or repeated"
        )
    return table.reset_index(drop=True)


def status_counts(table: pd.DataFrame) -> pd.DataFrame:
    """Samples per status, with fractions, in descending count."""
    counts = table["status"].value_counts().rename_axis("status").reset_index(name="count")
    counts["fraction"] = counts["count"] / max(len(table), 1)
    return counts
