"""Figures are written byte-identical between runs (no writing time in a PDF), and the
Sobol' figures name the sources the study computes."""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
from metacirc.plots.figures import fixed_metadata, save_figure
from metacirc.plots.sensitivity import (
    SOURCE_ORDER,
    heatmap_panels,
    ordered_sources,
    plot_sobol_heatmaps,
)

#: A script that draws one figure and saves it as PNG and PDF at argv[1] (in a fresh process,
#: so nothing of this one's state is shared).
DRAW = """
import sys
import matplotlib
matplotlib.use("Agg")
import matplotlib.pyplot as plt
from metacirc.plots.figures import save_png_and_pdf
fig, ax = plt.subplots()
ax.plot([0, 1, 2], [1.0, 0.5, 2.0], label="p_ao [mmHg]")
ax.set_title("Sobol' indices: μ*")
ax.legend()
save_png_and_pdf(fig, sys.argv[1])
"""


def _draw(target: Path, **env: str) -> tuple[bytes, bytes]:
    environment = {key: value for key, value in os.environ.items() if key != "SOURCE_DATE_EPOCH"}
    subprocess.run([sys.executable, "-c", DRAW, str(target)], check=True, timeout=120,
                   env={**environment, **env})
    return target.read_bytes(), target.with_suffix(".pdf").read_bytes()


def test_the_same_figure_saved_twice_gives_the_same_bytes(tmp_path):
    first_png, first_pdf = _draw(tmp_path / "first" / "figure.png")
    time.sleep(1.1)  # a PDF date has whole seconds: the second run is written a second later
    second_png, second_pdf = _draw(tmp_path / "second" / "figure.png")
    assert first_pdf[:5] == b"%PDF-" and first_png[:8] == b"\x89PNG\r\n\x1a\n"
    assert b"CreationDate" not in first_pdf
    assert first_png == second_png
    assert first_pdf == second_pdf


def test_source_date_epoch_gives_that_date_in_the_pdf(tmp_path):
    assert fixed_metadata("pdf") == {"CreationDate": None} and fixed_metadata("png") == {}
    _, first = _draw(tmp_path / "first" / "figure.png", SOURCE_DATE_EPOCH="1700000000")
    time.sleep(1.1)
    _, second = _draw(tmp_path / "second" / "figure.png", SOURCE_DATE_EPOCH="1700000000")
    assert b"/CreationDate (D:20231114221320Z)" in first
    assert first == second


def test_save_figure_writes_the_format_of_the_suffix_and_keeps_the_figure_open(tmp_path):
    fig, ax = plt.subplots()
    ax.plot([0, 1], [0, 1])
    for name in ("figure.png", "figure.pdf", "figure.svg"):
        save_figure(fig, tmp_path / name, dpi=50)
    assert plt.fignum_exists(fig.number)
    svg = (tmp_path / "figure.svg").read_text()
    save_figure(fig, tmp_path / "again.svg", dpi=50)
    plt.close(fig)
    assert (tmp_path / "figure.pdf").read_bytes()[:5] == b"%PDF-"
    assert "<dc:date>" not in svg and svg == (tmp_path / "again.svg").read_text()
    assert sorted(p.name for p in tmp_path.iterdir()) == [  # no temporary file left
        "again.svg", "figure.pdf", "figure.png", "figure.svg"]


def test_sobol_sources_are_those_the_study_computes_and_a_gp_is_none_of_them(tmp_path):
    assert "gp" not in SOURCE_ORDER
    assert ordered_sources(["lstm", "pce", "nn_paper", "0d", "other"]) == [
        "0d", "nn_paper", "pce", "lstm", "other"]
    rng = np.random.default_rng(1)
    rows = [(source, output, name, s1, 0.01, s1 + 0.1, 0.02)
            for source in ("0d", "nn_paper", "pce") for output in ("p_ao_mean", "sv_lv")
            for name in ("pvr", "svr") for s1 in [rng.uniform(0.0, 0.5)]]
    table = pd.DataFrame(rows, columns=["source", "output", "input", "S1", "S1_conf", "ST",
                                        "ST_conf"])
    titles = [title for title, _, _ in heatmap_panels(table)]
    assert titles == ["0D model", "NN (paper)", "PCE", "|0D − NN (paper)|"]
    _, difference, is_difference = heatmap_panels(table)[-1]
    zero_d = table[table["source"] == "0d"].set_index(["output", "input"])["ST"]
    paper = table[table["source"] == "nn_paper"].set_index(["output", "input"])["ST"]
    assert is_difference
    assert difference.loc["sv_lv", "svr"] == abs(zero_d["sv_lv", "svr"] - paper["sv_lv", "svr"])
    # with nn too, the panel compares nn
    both = pd.concat([table, table[table["source"] == "nn_paper"].assign(source="nn")])
    assert heatmap_panels(both)[-1][0] == "|0D − NN|"
    target = tmp_path / "heat.png"
    plot_sobol_heatmaps(table, "pah", target)
    first = target.with_suffix(".pdf").read_bytes()
    plot_sobol_heatmaps(table, "pah", target)
    assert target.with_suffix(".pdf").read_bytes() == first
