"""Figures of Sobol' indices: heat maps by source (paper fig "test"), bars, signal indices.

The tables are those of :mod:`metacirc.analysis.sobol` (columns ``output``, ``input``,
``S1``, ``S1_conf``, ``ST``, ``ST_conf``) with a ``source`` column naming where the indices
come from, as the rule sensitivity_analysis computes them: ``0d`` (the simulated Saltelli
design of the 0D model), the network the study's first (``nn`` or ``nn_paper``: sampled on a
larger Saltelli design), ``pce`` (read from its coefficients) and, for a signal, ``lstm`` or
``nn_signal``. A GP is never a source (it has neither gradients nor analytic indices, and
the study does not sample it). Every figure is written as PNG at ``target`` (which must end
in ``.png``) and as PDF beside it, both atomically.
"""

from __future__ import annotations

import os
import re
from collections.abc import Sequence

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
import seaborn as sns

from metacirc.plots.figures import save_png_and_pdf

#: Display order of the sources the Sobol' study computes; others follow in the order
#: they appear.
SOURCE_ORDER = ("0d", "nn", "nn_paper", "pce", "lstm", "nn_signal")
#: Labels of the sources in legends and titles.
SOURCE_LABELS = {"0d": "0D model", "nn": "NN", "nn_paper": "NN (paper)", "pce": "PCE",
                 "lstm": "LSTM", "nn_signal": "NN (signal)"}
#: The network sources, one of which the |0D − network| panel of the heat maps compares.
NETWORK_SOURCES = ("nn", "nn_paper")


def source_label(source: str) -> str:
    """Display name of a source (``0d`` → ``0D model``)."""
    return SOURCE_LABELS.get(source, source)


def ordered_sources(sources: Sequence[str]) -> list[str]:
    """The distinct ``sources`` in display order (:data:`SOURCE_ORDER` first)."""
    present = list(dict.fromkeys(sources))
    return [s for s in SOURCE_ORDER if s in present] + [s for s in present
                                                         if s not in SOURCE_ORDER]


def plot_sobol_heatmaps(
    table: pd.DataFrame, model: str, target: str | os.PathLike[str], index: str = "ST"
) -> None:
    """Heat maps of ``index`` (outputs × inputs), one per source, plus |0D − network| where
    the table has the 0D indices and a network's (``nn``, else ``nn_paper``).

    Sources share the colour scale [0, 1]; the difference panel has its own. Cells are
    annotated with the value. Outputs and inputs keep their order of first appearance.
    """
    _require_columns(table, ["source", "output", "input", index], "plot_sobol_heatmaps")
    outputs = list(dict.fromkeys(table["output"]))
    inputs = list(dict.fromkeys(table["input"]))
    panels = heatmap_panels(table, index)

    sns.set_theme(style="whitegrid", context="notebook")
    width = 3.5 + 0.55 * len(inputs)
    height = 2.2 + 0.36 * len(outputs)
    columns = min(2, len(panels))
    rows = -(-len(panels) // columns)
    fig, axes = plt.subplots(rows, columns, figsize=(width * columns, height * rows),
                             squeeze=False)
    for ax in axes.flat[len(panels):]:
        ax.set_visible(False)
    annotate = len(inputs) * len(outputs) <= 600
    for k, (ax, (title, grid, is_difference)) in enumerate(zip(axes.flat, panels, strict=False)):
        sns.heatmap(
            grid, ax=ax, annot=annotate, fmt=".3f" if is_difference else ".2f",
            annot_kws={"fontsize": 7}, cmap="rocket_r" if is_difference else "viridis",
            vmin=0.0, vmax=None if is_difference else 1.0, linewidths=0.4, linecolor="white",
            cbar_kws={"shrink": 0.8, "label": f"|Δ{index}|" if is_difference else index},
            xticklabels=[_label(i) for i in inputs],
            yticklabels=[_label(o) for o in outputs],
        )
        ax.set_title(title)
        ax.set_xlabel("input")
        ax.tick_params(axis="x", rotation=60, labelsize=8)
        ax.tick_params(axis="y", rotation=0, labelsize=8)
        ax.set_ylabel("output" if k % columns == 0 else "")
    fig.suptitle(f"{model}: {'total' if index == 'ST' else 'first-order'} Sobol' indices")
    fig.tight_layout()
    save_png_and_pdf(fig, target)


def heatmap_panels(table: pd.DataFrame, index: str = "ST") -> list[tuple[str, pd.DataFrame, bool]]:
    """The panels of :func:`plot_sobol_heatmaps`: ``(title, outputs × inputs grid of index,
    whether it is a difference)``, one per source in display order, then |0D − network|
    where the table has the 0D indices and a network's (``nn``, else ``nn_paper``)."""
    sources = ordered_sources(table["source"])
    outputs = list(dict.fromkeys(table["output"]))
    inputs = list(dict.fromkeys(table["input"]))
    grids = {s: _grid(table[table["source"] == s], index, outputs, inputs) for s in sources}
    panels = [(source_label(s), grids[s], False) for s in sources]
    network = next((s for s in NETWORK_SOURCES if s in grids), None)
    if "0d" in grids and network is not None:
        panels.append((f"|0D − {source_label(network)}|",
                       (grids["0d"] - grids[network]).abs(), True))
    return panels


def plot_sobol_bars(table: pd.DataFrame, output: str, target: str | os.PathLike[str]) -> None:
    """Bars of S1 and ST of every input for one ``output``, sources side by side.

    Error bars are the confidence half-widths ``S1_conf``/``ST_conf`` (none where NaN, as for
    a PCE).
    """
    _require_columns(table, ["source", "output", "input", "S1", "ST"], "plot_sobol_bars")
    rows = table[table["output"] == output]
    if rows.empty:
        raise ValueError(f"plot_sobol_bars: no rows for output {output!r}; outputs are "
                         f"{list(dict.fromkeys(table['output']))}")
    sources = ordered_sources(rows["source"])
    inputs = list(dict.fromkeys(rows["input"]))
    palette = sns.color_palette("deep", len(sources))
    sns.set_theme(style="whitegrid", context="notebook")
    fig, axes = plt.subplots(1, 2, figsize=(2.0 + 0.7 * len(inputs) * 2, 4.2), sharey=True)
    step = 0.8 / len(sources)
    positions = np.arange(len(inputs))
    for ax, index in zip(axes, ("S1", "ST"), strict=True):
        for k, source in enumerate(sources):
            part = rows[rows["source"] == source].set_index("input").reindex(inputs)
            conf = part[f"{index}_conf"] if f"{index}_conf" in part else None
            error = None if conf is None or conf.isna().all() else conf.fillna(0.0).to_numpy()
            ax.bar(positions - 0.4 + step * (k + 0.5), part[index].to_numpy(), width=step,
                   yerr=error, capsize=2, color=palette[k], label=source_label(source))
        ax.set_xticks(positions)
        ax.set_xticklabels([_label(i) for i in inputs], rotation=45, ha="right", fontsize=8)
        ax.set_title({"S1": "first order S1", "ST": "total ST"}[index])
        ax.axhline(0.0, color="0.3", linewidth=0.8)
    axes[0].set_ylabel("Sobol' index")
    axes[1].legend(fontsize=8)
    fig.suptitle(f"Sobol' indices of {_label(output)}")
    fig.tight_layout()
    save_png_and_pdf(fig, target)


def plot_signal_indices(
    table: pd.DataFrame,
    times: Sequence[float] | np.ndarray,
    target: str | os.PathLike[str],
    signal: str | None = None,
    time_unit: str = "s",
) -> None:
    """S1 and ST of every input against time for a signal output (columns ``name_000``...).

    The rows used are the outputs ``{signal}_<k>``; ``k`` indexes ``times`` (in
    ``time_unit``). With ``signal`` None the table must hold one such signal only. A line
    per input, a line style per source.
    """
    _require_columns(table, ["output", "input", "S1", "ST"], "plot_signal_indices")
    parsed = table["output"].astype(str).str.extract(r"^(?P<signal>.+)_(?P<k>\d+)$")
    names = sorted(set(parsed["signal"].dropna()))
    if signal is None:
        if len(names) != 1:
            raise ValueError(f"plot_signal_indices: give signal=; the table holds signals {names}")
        signal = names[0]
    chosen = (parsed["signal"] == signal).to_numpy()
    if not chosen.any():
        raise ValueError(f"plot_signal_indices: no outputs named {signal}_<k>; signals are {names}")
    rows = table[chosen].assign(k=parsed.loc[chosen, "k"].astype(int).to_numpy())
    times = np.asarray(times, dtype=float)
    if rows["k"].max() >= times.size:
        raise ValueError(f"plot_signal_indices: output index {rows['k'].max()} is beyond the "
                         f"{times.size} times given")
    rows = rows.assign(time=times[rows["k"].to_numpy()])
    if "source" not in rows:
        rows = rows.assign(source="")
    sources = ordered_sources(rows["source"])
    inputs = list(dict.fromkeys(rows["input"]))
    palette = dict(zip(inputs, sns.color_palette("tab10", len(inputs)), strict=True))
    styles = dict(zip(sources, ["-", "--", ":", "-."] * len(sources), strict=False))
    sns.set_theme(style="whitegrid", context="notebook")
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.2), sharey=True)
    for ax, index in zip(axes, ("S1", "ST"), strict=True):
        for source in sources:
            for name in inputs:
                line = rows[(rows["source"] == source) & (rows["input"] == name)]
                line = line.sort_values("time")
                label = _label(name) if len(sources) == 1 else f"{_label(name)} ({source})"
                ax.plot(line["time"], line[index], styles[source], color=palette[name],
                        label=label, linewidth=1.3)
        ax.set_xlabel(f"time [{time_unit}]")
        ax.set_title({"S1": "first order S1", "ST": "total ST"}[index])
    axes[0].set_ylabel("Sobol' index")
    axes[1].legend(fontsize=7, ncol=2 if len(inputs) * len(sources) > 8 else 1,
                   loc="center left", bbox_to_anchor=(1.01, 0.5))
    fig.suptitle(f"Sobol' indices of {_label(signal)} against time")
    fig.tight_layout()
    save_png_and_pdf(fig, target)


def _grid(rows: pd.DataFrame, index: str, outputs: list[str], inputs: list[str]) -> pd.DataFrame:
    return rows.pivot_table(index="output", columns="input", values=index, aggfunc="mean",
                            dropna=False).reindex(index=outputs, columns=inputs)


def _label(name: str) -> str:
    return re.sub(r"_+", " ", str(name))


def _require_columns(table: pd.DataFrame, columns: list[str], where: str) -> None:
    missing = [c for c in columns if c not in table.columns]
    if missing:
        raise ValueError(f"{where}: the table lacks column(s) {missing}; it has "
                         f"{list(table.columns)}")
