"""Figures of uncertainty quantification: convergence of the moments of the estimated
parameters (paper fig UQ_inputs) and histograms of predicted outputs (fig UQ_predictions).
Each is written as PNG at ``target`` and PDF beside it."""

from __future__ import annotations

import math
import os

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
import seaborn as sns

from metacirc.plots.figures import save_png_and_pdf


def plot_running_moments(
    moments: pd.DataFrame, target: str | os.PathLike[str], title: str = "inverse UQ"
) -> None:
    """Running mean (left) and variance (right) of every parameter against the sample count.

    ``moments`` is :func:`metacirc.analysis.uq.running_moments` (long: ``quantity``,
    ``samples``, ``mean``, ``variance``). So that parameters of different units share an
    axis, each curve is divided by its value at the largest sample count (converged curves
    flatten at 1); the sample axis is logarithmic.
    """
    needed = ["quantity", "samples", "mean", "variance"]
    missing = [c for c in needed if c not in moments.columns]
    if missing:
        raise ValueError(f"plot_running_moments: the table lacks column(s) {missing}")
    quantities = list(dict.fromkeys(moments["quantity"]))
    palette = dict(zip(quantities, sns.color_palette("tab10" if len(quantities) <= 10
                                                     else "husl", len(quantities)), strict=True))
    sns.set_theme(style="whitegrid", context="notebook")
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.4), sharex=True)
    for ax, moment in zip(axes, ("mean", "variance"), strict=True):
        for name in quantities:
            rows = moments[moments["quantity"] == name].sort_values("samples")
            final = rows[moment].iloc[-1]
            scale = final if np.isfinite(final) and final != 0 else 1.0
            ax.plot(rows["samples"], rows[moment] / scale, color=palette[name], linewidth=1.2,
                    label=str(name).replace("_", " "))
        ax.axhline(1.0, color="0.3", linewidth=0.8, linestyle="--")
        ax.set_xscale("log")
        ax.set_xlabel("number of samples")
        ax.set_ylabel(f"running {moment} / final {moment}")
        ax.set_title(f"convergence of the {moment}")
    axes[1].legend(fontsize=7, loc="center left", bbox_to_anchor=(1.01, 0.5))
    fig.suptitle(title)
    fig.tight_layout()
    save_png_and_pdf(fig, target)


def plot_prediction_histograms(
    nn: pd.DataFrame,
    zero_d: pd.DataFrame | None,
    target: str | os.PathLike[str],
    labels: tuple[str, str] = ("NN", "0D model"),
    bins: int = 40,
    title: str = "forward UQ: predicted outputs",
) -> None:
    """Histograms of every output column of ``nn``, with ``zero_d`` overlaid where it has it.

    ``nn`` and ``zero_d`` hold one row per sample and one column per output (physical
    units; non-finite values are left out); ``zero_d`` may be None. Both sources of a panel
    share its bins (``nn`` filled, ``zero_d`` as an outline); the heights are densities, so
    samples of different sizes compare.
    """
    outputs = [c for c in nn.columns if pd.api.types.is_numeric_dtype(nn[c])]
    if not outputs:
        raise ValueError("plot_prediction_histograms: nn has no numeric output column")
    columns = min(len(outputs), 4)
    rows = math.ceil(len(outputs) / columns)
    colours = sns.color_palette("deep", 2)
    sns.set_theme(style="whitegrid", context="notebook")
    fig, axes = plt.subplots(rows, columns, figsize=(3.3 * columns, 2.7 * rows + 0.6),
                             squeeze=False)
    for k, ax in enumerate(axes.flat):
        if k >= len(outputs):
            ax.set_visible(False)
            continue
        name = outputs[k]
        samples = [_finite(nn[name])]
        if zero_d is not None and name in zero_d.columns:
            samples.append(_finite(zero_d[name]))
        every = np.concatenate(samples)
        edges = np.histogram_bin_edges(every, bins=bins) if every.size else bins
        ax.hist(samples[0], bins=edges, density=True, alpha=0.55, color=colours[0],
                label=labels[0])
        if len(samples) > 1:
            ax.hist(samples[1], bins=edges, density=True, histtype="step", linewidth=1.6,
                    color=colours[1], label=labels[1])
        ax.set_title(str(name).replace("_", " "), fontsize=9)
        ax.tick_params(labelsize=8)
    handles, legend_labels = axes.flat[0].get_legend_handles_labels()
    fig.legend(handles, legend_labels, loc="lower center", ncol=2, fontsize=9, frameon=False)
    fig.suptitle(title)
    fig.tight_layout(rect=(0, 0.05, 1, 1))
    save_png_and_pdf(fig, target)


def _finite(column: pd.Series) -> np.ndarray:
    values = column.to_numpy(dtype=float)
    return values[np.isfinite(values)]
