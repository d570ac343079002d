"""Figures of emulator uncertainty: the reliability diagram of predictive intervals, and
the NN ensemble's Sobol' intervals beside the 0D indices.

Every figure is written as PNG at ``target`` (which must end in ``.png``) and as PDF
beside it, both atomically.
"""

from __future__ import annotations

import os
from collections.abc import Mapping

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
import seaborn as sns

from metacirc.plots.figures import save_png_and_pdf


def plot_reliability(
    table: pd.DataFrame,
    entry: str,
    labels: Mapping[str, str],
    target: str | os.PathLike[str],
) -> None:
    """Observed against nominal coverage, a panel per method, a line per output: raw
    spread dashed, calibrated solid (``table``: the columns of
    :data:`metacirc.stages.assess_coverage.COLUMNS`, several levels)."""
    methods = list(dict.fromkeys(table["method"]))
    outputs = list(dict.fromkeys(table["output"]))
    palette = dict(zip(outputs, sns.color_palette("husl", len(outputs)), strict=True))
    sns.set_theme(style="whitegrid", context="notebook")
    fig, axes = plt.subplots(1, len(methods), figsize=(4.6 * len(methods) + 2.2, 4.6),
                             squeeze=False, layout="constrained")  # fmt: skip
    for ax, method in zip(axes[0], methods, strict=True):
        rows = table[table["method"] == method]
        ax.plot([0, 1], [0, 1], color="black", lw=1, label="_nominal")
        for output in outputs:
            curve = rows[rows["output"] == output].sort_values("level")
            if curve.empty:
                continue
            ax.plot(curve["level"], curve["coverage_raw"], ls="--", lw=1.1,
                    color=palette[output], label="_raw")  # fmt: skip
            if curve["coverage_calibrated"].notna().any():
                ax.plot(curve["level"], curve["coverage_calibrated"], ls="-", lw=1.6,
                        marker="o", ms=2.5, color=palette[output], label=output)  # fmt: skip
        ax.axhspan(0.88, 0.92, xmin=0.85, xmax=0.95, color="grey", alpha=0.25, lw=0)
        ax.set_xlim(0, 1)
        ax.set_ylim(0, 1.01)
        ax.set_aspect("equal")
        ax.set_title(f"{entry}: {labels.get(method, method)}", fontsize=10)
        ax.set_xlabel("nominal level of the central interval")
    axes[0][0].set_ylabel("share of test points inside")
    handles = [plt.Line2D([], [], color=palette[o], lw=1.6) for o in outputs]
    handles += [plt.Line2D([], [], color="grey", ls="--"), plt.Line2D([], [], color="grey")]
    fig.legend(handles, [*outputs, "raw spread (dashed)", "calibrated (solid)"],
               loc="outside right center", fontsize=7, frameon=False)  # fmt: skip
    save_png_and_pdf(fig, target)


def plot_ensemble_sobol(
    table: pd.DataFrame, entry: str, target: str | os.PathLike[str], columns: int = 4
) -> None:
    """Per output, the ensemble's ST interval (bar) and mean (dot) of every input beside
    the 0D ST with its bootstrap half-width (black), ``table`` from
    :func:`metacirc.stages.ensemble_sensitivity.ensemble_sensitivity`."""
    outputs = list(dict.fromkeys(table["output"]))
    inputs = list(dict.fromkeys(table["input"]))
    rows = int(np.ceil(len(outputs) / columns))
    columns = min(columns, len(outputs))
    sns.set_theme(style="whitegrid", context="notebook")
    fig, axes = plt.subplots(rows, columns, figsize=(3.6 * columns, 2.9 * rows + 0.6),
                             squeeze=False, sharey=True, layout="constrained")  # fmt: skip
    position = np.arange(len(inputs))
    for ax, output in zip(axes.flat, outputs, strict=False):
        part = table[table["output"] == output].set_index("input").reindex(inputs)
        inside = part["inside_widened"].fillna(False).to_numpy(dtype=bool)
        colour = np.where(inside, "tab:blue", "tab:red")
        ax.vlines(position - 0.12, part["ST_low"], part["ST_high"], colors=colour, lw=3.5,
                  alpha=0.6)  # fmt: skip
        ax.scatter(position - 0.12, part["ST"], s=9, color=colour, zorder=3)
        ax.errorbar(position + 0.12, part["ST_0d"], yerr=part["ST_0d_conf"], fmt="o", ms=3,
                    color="black", lw=0.8, capsize=1.5)  # fmt: skip
        share = inside.mean() if len(inside) else np.nan
        ax.set_title(f"{output} ({100 * share:.0f} % covered)", fontsize=8)
        ax.set_xticks(position, inputs, rotation=90, fontsize=6)
        ax.tick_params(axis="y", labelsize=7)
    for ax in list(axes.flat)[len(outputs):]:
        ax.set_visible(False)
    for ax in axes[:, 0]:
        ax.set_ylabel("total index ST", fontsize=8)
    fig.suptitle(f"{entry}: ST of the NN ensemble's members (bar: interval, blue: holds the "
                 f"0D ST within its half-width, red: misses) and of the 0D design (black)",
                 fontsize=9)  # fmt: skip
    save_png_and_pdf(fig, target)
