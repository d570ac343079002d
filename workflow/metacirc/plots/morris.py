"""Figure of a Morris screening: normalised μ* of every parameter for every output."""

from __future__ import annotations

import os

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

from metacirc.analysis.morris import OVERALL
from metacirc.plots.figures import save_figure

#: Colour of the labels of the metamodel inputs (``sampled: true``).
SAMPLED_COLOUR = "#c44e52"


def plot_morris_ranking(
    table: pd.DataFrame, target: str | os.PathLike[str], title: str = "Morris screening"
) -> None:
    """Heat map of μ*/max μ* per output (columns) for each parameter (rows).

    ``table`` is :attr:`metacirc.analysis.morris.MorrisResult.table`. Rows are sorted by
    the overall rank (mean normalised μ* over outputs, last column); the metamodel inputs
    (``sampled``) are labelled in colour and bold with a marker. Written atomically.
    """
    outputs = [o for o in dict.fromkeys(table["output"]) if o != OVERALL] + [OVERALL]
    overall = table[table["output"] == OVERALL].sort_values("rank", kind="stable")
    parameters = list(overall["parameter"])
    grid = (table.pivot(index="parameter", columns="output", values="mu_star_normalised")
            .reindex(index=parameters, columns=outputs))
    sampled = dict(zip(overall["parameter"], overall["sampled"], strict=True))

    height = max(4.0, 0.22 * len(parameters) + 2.0)
    fig, ax = plt.subplots(figsize=(1.0 + 0.62 * len(outputs) + 3.2, height))
    image = ax.imshow(grid.to_numpy(), aspect="auto", cmap="viridis", vmin=0.0, vmax=1.0,
                      interpolation="nearest")
    ax.axvline(len(outputs) - 1.5, color="white", linewidth=3)
    ax.set_xticks(np.arange(len(outputs)))
    ax.set_xticklabels([o.replace("_", " ") for o in outputs], rotation=60, ha="right",
                       fontsize=8)
    ax.set_yticks(np.arange(len(parameters)))
    labels = [f"{'● ' if sampled[p] else ''}{p.replace('_', ' ')}" for p in parameters]
    ax.set_yticklabels(labels, fontsize=7)
    for label, parameter in zip(ax.get_yticklabels(), parameters, strict=True):
        if sampled[parameter]:
            label.set_color(SAMPLED_COLOUR)
            label.set_fontweight("bold")
    ax.set_title(title, fontsize=10)
    bar = fig.colorbar(image, ax=ax, fraction=0.04, pad=0.02)
    bar.set_label("μ* / largest μ* of the output")
    fig.text(0.01, 0.005, "● metamodel input (sampled: true); rows ordered by overall rank",
             fontsize=7, color=SAMPLED_COLOUR)
    fig.tight_layout()
    save_figure(fig, target, dpi=150)
    plt.close(fig)
