"""The assessment tables: all methods' metrics in one CSV and LaTeX table, their timings
in another, the inputs of each output's worst test sample, and what each method's cap
(``max_train``) left out."""

from __future__ import annotations

import os
from typing import Any

import pandas as pd

from metacirc.io import write_latex

#: The columns of the combined timings table (seconds; they vary between identical runs).
TIMING_COLUMNS = ["method", "n_train", "fit_seconds", "predict_seconds"]

LATEX_COLUMNS = {
    "method": "method",
    "n_train": "$n$",
    "output": "output",
    "q2": "$Q^2$",
    "p99_rel_error": "99 \\% rel. err.",
    "max_rel_error": "max rel. err.",
    "max_range_error": "max err./range",
    "signal_rel_l2": "signal rel. $L_2$",
}


def combine_metrics(tables: list[pd.DataFrame]) -> pd.DataFrame:
    """The metrics (or timings) of every method, ordered by method (as given), size and
    output; a method that fitted no size adds no row."""
    tables = [t for t in tables if not t.empty] or tables[:1]
    combined = pd.concat(tables, ignore_index=True)
    order = {m: k for k, m in enumerate(dict.fromkeys(combined["method"]))}
    key = combined["method"].map(order)
    combined = combined.assign(_order=key).sort_values(["_order", "n_train"], kind="stable")
    return combined.drop(columns="_order").reset_index(drop=True)


def write_metrics_latex(
    metrics: pd.DataFrame, target: str | os.PathLike[str], caption: str
) -> None:
    """A LaTeX ``longtable`` of the main metrics (booktabs), written atomically."""
    table = metrics[[c for c in LATEX_COLUMNS if c in metrics.columns]].rename(
        columns=LATEX_COLUMNS
    )
    table["output"] = table["output"].str.replace("_", "\\_")
    table["method"] = table["method"].str.replace("_", "\\_")
    write_latex(table, target, longtable=True, caption=caption,
                float_format=lambda value: f"{value:.4g}", na_rep="--")


def worst_samples(metrics: pd.DataFrame, test: pd.DataFrame, inputs: list[str]) -> pd.DataFrame:
    """For each method at its largest size and each output: the worst test sample's inputs,
    observed value and error."""
    largest = metrics.groupby("method")["n_train"].transform("max")
    rows = metrics.loc[metrics["n_train"] == largest, ["method", "n_train", "output",
                                                       "max_rel_error", "max_range_error",
                                                       "worst_sample_id"]]
    rows = rows.dropna(subset=["worst_sample_id"])
    rows = rows.astype({"worst_sample_id": "int64"})
    samples = test.set_index("sample_id")[inputs]
    return rows.join(samples, on="worst_sample_id").reset_index(drop=True)


def cap_notes(sweeps: dict[str, dict[str, Any]]) -> dict[str, str]:
    """Method -> what its cap left out, for every method whose sweep skipped a size.

    ``sweeps``: method -> its ``sweep.json`` (``fitted_sizes``, ``skipped_sizes``,
    ``max_train``)."""
    notes = {}
    for method, sweep in sweeps.items():
        skipped = list(sweep.get("skipped_sizes") or [])
        if not skipped:
            continue
        cap = sweep.get("max_train")
        fitted = list(sweep.get("fitted_sizes") or [])
        sizes = ", ".join(str(n) for n in skipped)
        if fitted:
            notes[method] = (f"{method}: capped at max_train = {cap}, fitted up to "
                             f"n = {max(fitted)}, not at n = {sizes}")
        else:
            notes[method] = (f"{method}: capped, no size fitted: max_train = {cap} is below "
                             f"every training size ({sizes})")
    return notes


def caption_with_caps(caption: str, notes: dict[str, str]) -> str:
    """``caption`` followed by the methods' cap notes (unchanged without any)."""
    if not notes:
        return caption
    return caption + ". " + "; ".join(notes.values()).replace("_", "\\_")


#: The columns of :func:`test_set_comparison`'s table.
TEST_SET_COLUMNS = ["method", "n_train", "test_set", "test_samples", "lowest_q2",
                    "worst_p99_rel_error", "worst_max_rel_error"]


def _worst(metrics: pd.DataFrame) -> dict[str, float]:
    """Lowest Q² over the outputs that vary, and the worst relative errors over those
    that neither cross zero nor stay constant (a relative error means nothing there)."""
    varying = metrics[~metrics["constant"].fillna(False).astype(bool)]
    relative = varying[~varying["crosses_zero"].fillna(False).astype(bool)]
    return {"lowest_q2": float(varying["q2"].min()),
            "worst_p99_rel_error": float(relative["p99_rel_error"].max()),
            "worst_max_rel_error": float(relative["max_rel_error"].max())}


def test_set_comparison(
    sets: dict[str, tuple[pd.DataFrame, int]],
) -> pd.DataFrame:
    """Each method at its largest fitted size on each test set, side by side.

    ``sets``: test-set name (``independent``, ``design_rows``) -> (its metrics table, its
    number of samples). Where the design rows score better than an independent set, their
    metrics were optimistic."""
    rows = []
    for name, (metrics, samples) in sets.items():
        for method, of_method in metrics.groupby("method", sort=False):
            largest = int(of_method["n_train"].max())
            rows.append({"method": method, "n_train": largest, "test_set": name,
                         "test_samples": samples,
                         **_worst(of_method[of_method["n_train"] == largest])})
    table = pd.DataFrame(rows, columns=TEST_SET_COLUMNS)
    order = {m: k for k, m in enumerate(dict.fromkeys(table["method"]))}
    return (table.assign(_order=table["method"].map(order))
            .sort_values(["_order", "test_set"], kind="stable")
            .drop(columns="_order").reset_index(drop=True))
