"""Figures of the metamodel assessment: Q² and worst-case error against training size
(the paper's figs q2_* and max_err_*), and Model 3's signals (fig rnn_results)."""

from __future__ import annotations

import os

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
import seaborn as sns
from matplotlib.lines import Line2D

from metacirc.plots.figures import save_png_and_pdf


def _panels(n: int, width: float = 3.4, height: float = 2.7) -> tuple[plt.Figure, np.ndarray]:
    columns = min(4, n)
    rows = int(np.ceil(n / columns))
    fig, axes = plt.subplots(
        rows, columns, figsize=(width * columns, height * rows), squeeze=False,
        constrained_layout=True,
    )
    for ax in axes.flat[n:]:
        ax.set_visible(False)
    return fig, axes.flat


def plot_metric_curves(
    metrics: pd.DataFrame,
    metric: str,
    target: str | os.PathLike[str],
    title: str,
    labels: dict[str, str],
    caps: dict[str, int],
    full_size: int,
    unfitted: dict[str, str] | None = None,
) -> None:
    """A panel per output, a line per method: ``metric`` against the training size.

    ``metric`` is ``"q2"`` (plotted as 1 − Q², log scale, so that 0.99 and 0.9999 are
    told apart) or ``"max_error"`` (the maximum relative error, or the maximum error over
    the output's range for outputs that cross zero). ``caps`` marks where a method's
    sweep stopped (``max_train``) below ``full_size``; ``unfitted`` (method -> note) lists
    the methods whose cap is below every size, shown in the legend as capped.
    """
    sns.set_theme(style="whitegrid", context="notebook")
    scalars = metrics[metrics["signal_rel_l2"].isna()]
    outputs = list(dict.fromkeys(scalars["output"]))
    unfitted = {m: note for m, note in (unfitted or {}).items()
                if m not in set(metrics["method"])}  # fmt: skip
    methods = list(dict.fromkeys([*metrics["method"], *unfitted]))
    palette = dict(zip(methods, sns.color_palette("colorblind", len(methods)), strict=True))
    fig, axes = _panels(len(outputs))
    for ax, output in zip(axes, outputs, strict=False):
        rows = scalars[scalars["output"] == output]
        crosses = bool(rows["crosses_zero"].astype(bool).any())
        if metric == "q2" and "constant" in rows and rows["constant"].astype(bool).all():
            ax.text(0.5, 0.5, "constant on the test set:\nQ² undefined (see max error)",
                    transform=ax.transAxes, ha="center", va="center", fontsize=8)
            ax.set_title(output.replace("_", " "), fontsize=9)
            ax.set_xticks([])
            ax.set_yticks([])
            continue
        for method in methods:
            curve = rows[rows["method"] == method].sort_values("n_train")
            if curve.empty:
                continue
            if metric == "q2":
                values = np.clip(1.0 - curve["q2"].to_numpy(), 1e-7, None)
            else:
                column = "max_range_error" if crosses else "max_rel_error"
                values = 100.0 * curve[column].to_numpy()
            ax.plot(curve["n_train"], values, marker="o", ms=3.5, lw=1.4,
                    color=palette[method], label=labels.get(method, method))
            if method in caps and caps[method] < full_size:
                ax.annotate("cap", (curve["n_train"].iloc[-1], values[-1]),
                            textcoords="offset points", xytext=(4, 4), fontsize=7,
                            color=palette[method])
        ax.set_xscale("log")
        ax.set_yscale("log")
        suffix = " (÷ range)" if crosses and metric != "q2" else ""
        ax.set_title(output.replace("_", " ") + suffix, fontsize=9)
        ax.tick_params(labelsize=8)
    axes[0].set_ylabel("1 − Q²" if metric == "q2" else "max error (%)")
    handles, names = next((ax.get_legend_handles_labels() for ax in axes
                           if ax.get_legend_handles_labels()[0]), ([], []))
    for method, note in unfitted.items():  # capped below every size: no curve, say so
        handles = [*handles, Line2D([], [], color=palette[method], ls=":", lw=1.4)]
        names = [*names, f"{labels.get(method, method)}: capped, no size fitted ({note})"]
    fig.legend(handles, names, loc="outside lower center", ncols=min(len(methods), 4),
               fontsize=9, frameon=False)
    fig.suptitle(title + " — x: training samples", fontsize=11)
    save_png_and_pdf(fig, target)


def plot_signal_examples(
    times_s: np.ndarray,
    observed: pd.DataFrame,
    predictions: dict[str, pd.DataFrame],
    cases: dict[str, int],
    labels: dict[str, str],
    target: str | os.PathLike[str],
    unit: str,
    signal: str = "concentration",
    time_label: str = "time (s)",
) -> None:
    """Test signals against their predictions, one panel per case (e.g. healthy and
    diseased): ``cases`` maps a title to a row position of ``observed``. ``signal`` and
    ``unit`` label the y axis, ``time_label`` the x axis."""
    sns.set_theme(style="whitegrid", context="notebook")
    fig, axes = plt.subplots(1, len(cases), figsize=(6 * len(cases), 3.8), squeeze=False,
                             constrained_layout=True)
    colours = sns.color_palette("colorblind", len(predictions) + 1)
    for ax, (title, row) in zip(axes.flat, cases.items(), strict=True):
        ax.plot(times_s, observed.iloc[row].to_numpy(), color="black", lw=2.2, label="0D model")
        for colour, (method, table) in zip(colours[1:], predictions.items(), strict=False):
            ax.plot(times_s, table.iloc[row].to_numpy(), lw=1.4, ls="--", color=colour,
                    label=labels.get(method, method))
        ax.set_title(title, fontsize=10)
        ax.set_xlabel(time_label)
        ax.set_ylabel(f"{signal.replace('_', ' ')} ({unit})")
    axes.flat[0].legend(fontsize=9)
    save_png_and_pdf(fig, target)


def plot_signal_error(
    metrics: pd.DataFrame, labels: dict[str, str], target: str | os.PathLike[str]
) -> None:
    """Mean relative L2 error of the test signals against training size, per method."""
    sns.set_theme(style="whitegrid", context="notebook")
    rows = metrics.dropna(subset=["signal_rel_l2"])
    fig, ax = plt.subplots(figsize=(6, 4), constrained_layout=True)
    for method, curve in rows.groupby("method", sort=False):
        curve = curve.sort_values("n_train")
        ax.plot(curve["n_train"], 100 * curve["signal_rel_l2"], marker="o",
                label=labels.get(method, method))
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("training samples")
    ax.set_ylabel("mean relative L2 error of the signal (%)")
    ax.legend()
    save_png_and_pdf(fig, target)
