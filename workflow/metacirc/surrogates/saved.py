"""Finding the saved full-size metamodels of a study entry."""

from __future__ import annotations

import json
from pathlib import Path

from metacirc.surrogates.base import Surrogate
from metacirc.surrogates.registry import load_surrogate


def largest_fit(folder: str | Path) -> Path:
    """The folder of the largest training size a method's sweep fitted (its ``sweep.json``)."""
    folder = Path(folder)
    fitted = json.loads((folder / "sweep.json").read_text())["fitted_sizes"]
    if not fitted:
        raise FileNotFoundError(f"{folder}: the sweep fitted no training size")
    return folder / str(max(fitted))


def load_largest(folder: str | Path, threads: int = 1) -> Surrogate:
    """The surrogate of the largest training size of a method's sweep."""
    return load_surrogate(largest_fit(folder), threads=threads)
