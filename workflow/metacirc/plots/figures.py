"""Writing a figure: PNG for reading, PDF beside it for papers, both atomically and
byte-identical between runs.

Matplotlib stamps a PDF (and SVG, PostScript) with the time it was written, so two runs that
draw the same figure would write different files. :func:`save_figure` leaves the date out,
unless ``SOURCE_DATE_EPOCH`` is set (the reproducible-builds convention: Matplotlib then
writes that fixed date instead); a PNG carries no date. The same figure saved twice, in one
environment (the same Matplotlib and fonts), gives the same bytes.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt

from metacirc.io import atomic_path

#: The metadata key of the writing time, per file format (where Matplotlib writes one).
DATE_KEYS = {"pdf": "CreationDate", "svg": "Date", "ps": "CreationDate", "eps": "CreationDate"}


def fixed_metadata(file_format: str) -> dict[str, Any]:
    """The ``savefig(metadata=...)`` that keeps the writing time out of a ``file_format``
    file (``{}`` where the format has none, or where ``SOURCE_DATE_EPOCH`` fixes it)."""
    key = DATE_KEYS.get(file_format.lower())
    if key is None or os.environ.get("SOURCE_DATE_EPOCH"):
        return {}
    return {key: None}


def save_figure(fig: plt.Figure, target: str | os.PathLike[str], **savefig: Any) -> None:
    """Write ``fig`` to ``target`` atomically, in the format its suffix names, with no
    writing time in it (:func:`fixed_metadata`). ``savefig`` are further keyword arguments
    of ``Figure.savefig`` (``dpi``, ``bbox_inches``). The figure stays open."""
    target = Path(target)
    file_format = target.suffix.lstrip(".").lower()
    with plt.rc_context({"svg.hashsalt": "metacirc"}), atomic_path(target) as tmp:
        fig.savefig(tmp, format=file_format, metadata=fixed_metadata(file_format), **savefig)


def save_png_and_pdf(fig: plt.Figure, target: str | os.PathLike[str], dpi: int = 150) -> None:
    """Write ``fig`` to ``target`` (``.png``) and the ``.pdf`` beside it, atomically; close it."""
    target = Path(target)
    if target.suffix != ".png":
        plt.close(fig)
        raise ValueError(f"figure target {target} must end in .png (the .pdf is written beside it)")
    save_figure(fig, target, dpi=dpi, bbox_inches="tight")
    save_figure(fig, target.with_suffix(".pdf"), bbox_inches="tight")
    plt.close(fig)
