"""The 0D models and the one function that builds a built-in one: :func:`load_model`.

The built-in models are listed in :mod:`metacirc.models.catalog`, one line each; a study's
own models (entries with ``simulator:``) are built by :mod:`metacirc.models.user`.
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path
from typing import Any

from numba.core import config as numba_config

from metacirc.models.base import Model
from metacirc.models.catalog import (
    CATALOG,
    MODEL_CONFIG_DIR,
    builtin,
    check_interface,
    shipped_space_file,
)
from metacirc.models.options import settle_space_options
from metacirc.parameters import load_parameter_space


def source_digest(folder: Path) -> str:
    """A short hash of every ``.py`` file below ``folder`` (names and contents)."""
    digest = hashlib.sha256()
    for path in sorted(folder.rglob("*.py")):
        digest.update(path.relative_to(folder).as_posix().encode())
        digest.update(path.read_bytes())
    return digest.hexdigest()[:16]


def _source_keyed_numba_cache() -> str | None:
    """Point numba's on-disk cache at a folder named by the digest of the model sources.

    numba invalidates a cached function only when its own file changes, not when a
    component it calls (in another file) does; keying the whole cache on all model sources
    means an edited component can never run stale compiled code. A ``NUMBA_CACHE_DIR`` set
    by the user wins. Returns the folder used.
    """
    if os.environ.get("NUMBA_CACHE_DIR"):
        return numba_config.CACHE_DIR
    cache_home = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
    digest = source_digest(Path(__file__).resolve().parent)
    numba_config.CACHE_DIR = str(cache_home / "metacirc" / "numba" / digest)
    return numba_config.CACHE_DIR


#: Where numba keeps this version's compiled models (set before any model module loads).
NUMBA_CACHE_DIR = _source_keyed_numba_cache()

def load_model(
    name: str,
    variant: str | None = None,
    space_file: str | Path | None = None,
    options: dict[str, Any] | None = None,
) -> Model:
    """Build built-in model ``name`` (a name of :data:`metacirc.models.catalog.CATALOG`)
    from its parameter-space file.

    ``space_file`` defaults to the shipped ``config/models/<name>.yaml``; another file must
    have the shipped file's inputs and outputs (a :class:`ParameterSpaceError` names the
    file and what does not fit). ``options`` overrides the file's ``options`` (an unknown
    key or a bad value is an error); ``variant`` picks a model variant (for instance
    ``"pre"`` for the pre-intervention PAH model).
    """
    entry = builtin(name)
    cls = entry.model_class()
    path = Path(space_file) if space_file is not None else shipped_space_file(name)
    space = load_parameter_space(path)
    check_interface(name, space)
    space = settle_space_options(space, options, builtin=name)
    return cls(space, variant=variant)


__all__ = ["CATALOG", "MODEL_CONFIG_DIR", "Model", "load_model"]
