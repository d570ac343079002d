"""Figures of a history matching (the patient's or another entry's): the runs of each wave
in the inputs the measurements pin down most, and each wave's 0D outputs against the
measurements."""

from __future__ import annotations

import os

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
import seaborn as sns

from metacirc.plots.figures import save_png_and_pdf


def most_constrained(runs: pd.DataFrame, inputs: list[str], bounds: dict[str, tuple],
                     count: int = 4) -> list[str]:
    """The ``count`` inputs whose last wave's runs spread least over their prior range."""
    last = runs[runs["wave"] == runs["wave"].max()]
    width = {name: float(last[name].std()) / (bounds[name][1] - bounds[name][0])
             for name in inputs}
    return sorted(inputs, key=lambda name: width[name])[:count]


def plot_nroy_pairs(runs: pd.DataFrame, inputs: list[str], bounds: dict[str, tuple],
                    target: str | os.PathLike[str]) -> None:
    """Lower-triangle pairs of the most constrained inputs: every 0D run, coloured by its
    wave, on the prior box (the NROY space shrinks wave by wave). With one estimated input,
    its runs against their wave."""
    chosen = most_constrained(runs, inputs, bounds)
    sns.set_theme(style="whitegrid", context="notebook")
    k = len(chosen)
    if k == 1:
        (name,) = chosen
        fig, ax = plt.subplots(figsize=(5.0, 3.2))
        ax.scatter(runs[name], runs["wave"], s=6, alpha=0.7, color="#4c72b0")
        ax.set_xlim(bounds[name])
        ax.set_xlabel(name.replace("_", " "))
        ax.set_ylabel("wave")
        ax.set_title("0D runs by wave on the prior range")
        fig.tight_layout()
        save_png_and_pdf(fig, target)
        return
    fig, axes = plt.subplots(k - 1, k - 1, figsize=(3.0 * (k - 1), 3.0 * (k - 1)),
                             squeeze=False)
    waves = sorted(runs["wave"].unique())
    colours = sns.color_palette("viridis", len(waves))
    for row in range(1, k):
        for column in range(k - 1):
            ax = axes[row - 1][column]
            if column >= row:
                ax.set_visible(False)
                continue
            x, y = chosen[column], chosen[row]
            for wave, colour in zip(waves, colours, strict=True):
                part = runs[runs["wave"] == wave]
                ax.scatter(part[x], part[y], s=6, color=colour, alpha=0.7,
                           label=f"wave {wave} ({len(part)})")
            ax.set_xlim(bounds[x])
            ax.set_ylim(bounds[y])
            if row == k - 1:
                ax.set_xlabel(x.replace("_", " "), fontsize="small")
            if column == 0:
                ax.set_ylabel(y.replace("_", " "), fontsize="small")
    handles, labels = axes[0][0].get_legend_handles_labels()
    fig.suptitle("0D runs by wave on the prior box, in the inputs the measurements pin down most")
    fig.tight_layout()
    fig.legend(handles, labels, loc="upper right", bbox_to_anchor=(0.98, 0.9),
               fontsize="small", markerscale=2)
    save_png_and_pdf(fig, target)


def plot_outputs_by_wave(runs: pd.DataFrame, measurements: pd.DataFrame, threshold: float,
                         target: str | os.PathLike[str]) -> None:
    """One panel per measured output: each wave's 0D outputs (relative to the measurement)
    beside the measurement's ±``threshold`` σ_obs band."""
    sns.set_theme(style="whitegrid", context="notebook")
    n = len(measurements)
    columns = min(4, n)
    rows = int(np.ceil(n / columns))
    fig, axes = plt.subplots(rows, columns, figsize=(3.2 * columns, 2.9 * rows), squeeze=False)
    ok = runs[runs["status"] == "ok"]
    waves = np.sort(ok["wave"].unique())
    # the runs spread sideways within their wave by a seeded jitter (seaborn's stripplot
    # draws it from numpy's global generator: the same runs gave other bytes every time)
    jitter = np.random.default_rng(0).uniform(-0.3, 0.3, len(ok))
    for ax, (_, measured) in zip(axes.flat, measurements.iterrows(), strict=False):
        name, value, sd = measured["output"], measured["value"], measured["observation_sd"]
        relative = 100.0 * (ok[name] - value) / abs(value)
        ax.scatter(ok["wave"].to_numpy() + jitter, relative, s=4, alpha=0.5, color="#4c72b0",
                   linewidths=0)
        ax.set_xticks(waves)
        ax.grid(False, axis="x")
        if len(waves):
            ax.set_xlim(waves[0] - 0.5, waves[-1] + 0.5)
        band = 100.0 * threshold * sd / abs(value)
        ax.axhspan(-band, band, color="#55a868", alpha=0.25)
        ax.axhline(0.0, color="#2d6a4f", linewidth=1)
        ax.set_title(name.replace("_", " "), fontsize="small")
        ax.set_xlabel("wave")
        ax.set_ylabel("% off the measurement")
        ax.set_ylim(-max(4 * band, 5.0), max(4 * band, 5.0))
    for ax in list(axes.flat)[n:]:
        ax.set_visible(False)
    fig.suptitle(f"0D outputs by wave against the measurements (band: ±{threshold:g} σ_obs)")
    fig.tight_layout()
    save_png_and_pdf(fig, target)
