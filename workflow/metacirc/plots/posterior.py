"""Figures of the patient posterior and of identifiability: a pair plot of the posterior
draws (beside the two-step Monte Carlo's estimates), the posterior predictive of the shunt's
outcomes beside the two-step Monte Carlo, and profile likelihoods. Each is written as PNG at
``target`` and PDF beside it."""

from __future__ import annotations

import math
import os
from collections.abc import Mapping, Sequence

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
import seaborn as sns

from metacirc.analysis.identifiability import CHI2_95
from metacirc.plots.figures import save_png_and_pdf

_LABELS = {"qp_qs_ratio": "Qp:Qs", "lv_output_change_percent": "LV output change (%)",
           "rv_output_change_percent": "RV output change (%)"}


def plot_pairs(draws: pd.DataFrame, target: str | os.PathLike[str],
               reference: pd.DataFrame | None = None, max_points: int = 2000) -> None:
    """Lower-triangle pair plot of the posterior draws (histograms on the diagonal);
    ``reference`` (the two-step Monte Carlo's estimates, same columns) in grey beneath."""
    names = list(draws.columns)
    d = len(names)
    sns.set_theme(style="white", context="paper")
    fig, axes = plt.subplots(d, d, figsize=(1.7 * d + 1, 1.7 * d + 1), squeeze=False)
    rng = np.random.default_rng(0)
    shown = draws.iloc[rng.permutation(len(draws))[:max_points]]
    ref = None
    if reference is not None:
        ref = reference.iloc[rng.permutation(len(reference))[:max_points]]
    for i, row in enumerate(names):
        for j, col in enumerate(names):
            ax = axes[i, j]
            if j > i:
                ax.set_visible(False)
                continue
            if i == j:
                if ref is not None:
                    ax.hist(ref[col], bins=30, density=True, color="0.75", label="two-step MC")
                ax.hist(draws[col], bins=30, density=True, histtype="step", color="C0",
                        linewidth=1.3, label="posterior")
            else:
                if ref is not None:
                    ax.scatter(ref[col], ref[row], s=2, color="0.75", rasterized=True)
                ax.scatter(shown[col], shown[row], s=2, color="C0", alpha=0.4, rasterized=True)
            if i == d - 1:
                ax.set_xlabel(col.replace("_", " "), fontsize=7)
            else:
                ax.set_xticklabels([])
            if j == 0 and i > 0:
                ax.set_ylabel(row.replace("_", " "), fontsize=7)
            elif j > 0 or i == 0:
                ax.set_yticklabels([])
            ax.tick_params(labelsize=6)
    if ref is not None:
        axes[0, 0].legend(fontsize=6, loc="upper left", bbox_to_anchor=(1.05, 1.0))
    fig.suptitle("Posterior of the PAH patient's inputs (emcee) and the two-step Monte Carlo")
    fig.tight_layout()
    save_png_and_pdf(fig, target)


def plot_predictive(samples: Mapping[str, pd.DataFrame], target: str | os.PathLike[str],
                    pant: Mapping[str, float] | None = None) -> None:
    """One panel per outcome: the distribution of each method (label -> per-sample outcomes)
    as a density histogram; Pant et al.'s value as a dashed line."""
    quantities = list(next(iter(samples.values())).columns)
    sns.set_theme(style="whitegrid", context="notebook")
    fig, axes = plt.subplots(1, len(quantities), figsize=(5 * len(quantities), 4.2),
                             squeeze=False)
    palette = sns.color_palette("tab10", len(samples))
    for ax, quantity in zip(axes[0], quantities, strict=True):
        values = [t[quantity].to_numpy(float) for t in samples.values()]
        finite = np.concatenate([v[np.isfinite(v)] for v in values])
        bins = np.linspace(*np.quantile(finite, [0.002, 0.998]), 40)
        for color, (label, v) in zip(palette, zip(samples, values, strict=True), strict=True):
            ax.hist(v[np.isfinite(v)], bins=bins, density=True, histtype="step", linewidth=1.5,
                    color=color, label=label)
        if pant and quantity in pant:
            ax.axvline(pant[quantity], color="k", linestyle="--", linewidth=1,
                       label="Pant et al. 2022")
        ax.set_xlabel(_LABELS.get(quantity, quantity))
        ax.set_ylabel("density")
    axes[0, -1].legend(fontsize=8, loc="center left", bbox_to_anchor=(1.01, 0.5))
    fig.suptitle("Outcomes of the shunt: posterior predictive against the two-step Monte Carlo")
    fig.tight_layout()
    save_png_and_pdf(fig, target)


def plot_profiles(grid: np.ndarray, delta: np.ndarray, names: Sequence[str],
                  lower: np.ndarray, upper: np.ndarray, target: str | os.PathLike[str],
                  profiled: np.ndarray | None = None, title: str = "profile likelihoods",
                  labels: Sequence[str] | None = None) -> None:
    """One panel per profiled input: ``Δχ²`` ``(P, d, G)`` of every problem against the
    input in % of its range (``grid`` ``(d, G)``), the 95 % threshold dashed; the axis is
    clipped at 5x the threshold."""
    delta = np.atleast_3d(delta)
    inputs = [k for k in range(len(names)) if (profiled is None or profiled[k])
              and np.isfinite(grid[k]).all()]
    cols = min(4, len(inputs))
    rows = math.ceil(len(inputs) / cols)
    sns.set_theme(style="whitegrid", context="notebook")
    single = len(inputs) == 1  # one wide panel, the legend beside it
    fig, axes = plt.subplots(rows, cols, figsize=(8.5, 4.2) if single else
                             (3.6 * cols, 2.9 * rows), squeeze=False)
    palette = sns.color_palette("viridis", delta.shape[0])
    for ax, k in zip(axes.ravel(), inputs, strict=False):
        percent = 100 * (grid[k] - lower[k]) / (upper[k] - lower[k])
        for p in range(delta.shape[0]):
            ax.plot(percent, np.minimum(delta[p, k], 5 * CHI2_95), color=palette[p],
                    linewidth=1.1, marker=".", markersize=3,
                    label=None if labels is None else labels[p])
        ax.axhline(CHI2_95, color="k", linestyle="--", linewidth=0.8)
        ax.set_ylim(0, 5 * CHI2_95 * 1.02)
        ax.set_title(names[k].replace("_", " "), fontsize=9)
        ax.set_xlabel("% of range", fontsize=8)
        ax.set_ylabel("Δχ²", fontsize=8)
    for ax in axes.ravel()[len(inputs):]:
        ax.set_visible(False)
    if labels is not None:
        axes.ravel()[len(inputs) - 1].legend(fontsize=7, loc="center left",
                                             bbox_to_anchor=(1.01, 0.5))
    fig.suptitle(title)
    fig.tight_layout()
    save_png_and_pdf(fig, target)
