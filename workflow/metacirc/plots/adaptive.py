"""Figure of an adaptive design: runs per wave, and its emulator's error estimate per wave."""

from __future__ import annotations

import os

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
import seaborn as sns
from matplotlib.ticker import MaxNLocator

from metacirc.plots.figures import save_figure


def plot_waves(waves: pd.DataFrame, target: float | None, model: str,
               path: str | os.PathLike[str]) -> None:
    """Two panels from ``waves.csv``: the 0D runs so far (all and in the training pool)
    after each wave, and the GP emulator's spread-estimated 99th-percentile relative error
    beside its measured one on the independent test set (where there is one), against
    the runs it was fitted on; the target as a line."""
    sns.set_theme(style="whitegrid", context="notebook")
    fig, (ax_runs, ax_error) = plt.subplots(1, 2, figsize=(11, 4.2))
    total = waves["runs_before"] + waves["runs"]
    ax_runs.bar(waves["wave"], waves["runs"], bottom=waves["runs_before"], color="#4c72b0",
                label="runs of the wave")
    ax_runs.plot(waves["wave"], total, "k.-", label="runs so far")
    pool = waves["pool_runs"].astype(float)
    if pool.notna().any():
        ax_runs.plot(waves["wave"], pool, "o--", color="#55a868",
                     label="in the training pool before the wave")
    ax_runs.xaxis.set_major_locator(MaxNLocator(integer=True))
    ax_runs.set_xlabel("wave")
    ax_runs.set_ylabel("0D runs")
    ax_runs.set_title(f"{model}: {int(total.iloc[-1])} runs in {len(waves)} waves")
    ax_runs.legend(fontsize="small")
    fitted = waves[waves["wave"] > 0]
    estimated = fitted["estimated_p99_rel_error"].astype(float) * 100
    measured = fitted["test_p99_rel_error"].astype(float) * 100
    if estimated.notna().any():
        ax_error.plot(fitted["runs_before"], estimated, "o-", color="#4c72b0",
                      label="spread-estimated (candidates)")
    if measured.notna().any():
        ax_error.plot(fitted["runs_before"], measured, "s-", color="#c44e52",
                      label="measured (independent test set)")
    if target is not None:
        ax_error.axhline(target * 100, color="grey", linestyle=":", label="target")
    if estimated.notna().any() or measured.notna().any():
        ax_error.set_yscale("log")
        ax_error.legend(fontsize="small")
    else:
        ax_error.text(0.5, 0.5, "no wave after wave 0 fitted an emulator",
                      ha="center", va="center", transform=ax_error.transAxes)
    ax_error.set_xlabel("0D runs the wave's emulator saw")
    ax_error.set_ylabel("99th-percentile relative error, worst output (%)")
    ax_error.set_title("GP emulator of the waves")
    finite = np.isfinite(estimated.to_numpy()) | np.isfinite(measured.to_numpy())
    if finite.any():
        ax_error.set_xlim(left=0)
    fig.tight_layout()
    save_figure(fig, path, dpi=150)
    plt.close(fig)
