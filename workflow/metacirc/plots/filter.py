"""Figure of what the data stages kept: samples by status, and samples each range removed."""

from __future__ import annotations

import os

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import pandas as pd
import seaborn as sns

from metacirc.filtering import runs_by_status
from metacirc.plots.figures import save_figure


def plot_filter_report(
    status: pd.DataFrame, report: pd.DataFrame, model: str, target: str | os.PathLike[str]
) -> None:
    """Two bar charts: runs per status, and ``ok`` runs removed by each physiological range.

    ``status`` is :func:`metacirc.simulation.status_counts`; every status a model can give
    gets a bar (:func:`metacirc.filtering.runs_by_status`, zeros included). ``report`` is
    the report of :func:`metacirc.filtering.apply_filter`.
    """
    status = runs_by_status(status)
    sns.set_theme(style="whitegrid", context="notebook")
    # Two-line range labels: about half an inch per range keeps them apart.
    height = max(4.0, 0.5 * len(report) + 1.5)
    fig, (ax_status, ax_ranges) = plt.subplots(
        1, 2, figsize=(11, height), gridspec_kw={"width_ratios": [1, 2]}
    )
    colours = ["#4c72b0" if s == "ok" else "#c44e52" for s in status["status"]]
    ax_status.bar(status["status"], status["count"], color=colours)
    ax_status.set_title(f"{model}: runs by status ({int(status['count'].sum())} runs)")
    ax_status.set_ylabel("runs")
    ax_status.tick_params(axis="x", rotation=45)
    for label in ax_status.get_xticklabels():
        label.set_horizontalalignment("right")
    for patch, count in zip(ax_status.patches, status["count"], strict=True):
        ax_status.annotate(
            f"{count}",
            (patch.get_x() + patch.get_width() / 2, patch.get_height()),
            ha="center",
            va="bottom",
            fontsize=9,
        )

    labels = [
        row.output
        if row.output == "all ranges"
        else f"{row.output}\n[{_fmt(row.low)}, {_fmt(row.high)}] {row.unit}"
        for row in report.itertuples()
    ]
    ax_ranges.barh(labels, report["removed"], color="#dd8452", label="outside this range")
    ax_ranges.barh(
        labels, report["removed_only_by_this"], color="#8c613c", label="removed by this range alone"
    )
    ax_ranges.invert_yaxis()
    widest = max(int(report["removed"].max()), 1)
    ax_ranges.set_xlim(0, widest * 1.15)
    for y, (removed, alone) in enumerate(
        zip(report["removed"], report["removed_only_by_this"], strict=True)
    ):
        ax_ranges.annotate(
            f"{removed} ({alone} alone)",
            (removed, y),
            xytext=(3, 0),
            textcoords="offset points",
            va="center",
            fontsize=8,
        )
    ax_ranges.set_xlabel("converged runs removed")
    ax_ranges.set_title("physiological filter")
    ax_ranges.legend(
        loc="upper center", bbox_to_anchor=(0.5, -0.2), ncol=2, fontsize=8, frameon=False
    )
    fig.tight_layout()
    save_figure(fig, target, dpi=120)
    plt.close(fig)


def _fmt(value: float | None) -> str:
    return "–" if value is None or pd.isna(value) else f"{value:g}"
