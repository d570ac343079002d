"""numba, set up for the compiled model code: the one module that imports it.

Every module with compiled (``numba``) functions, the solver, the components, the models,
imports ``numba`` from here (``from metacirc.models.jit import numba``), so that the set-up
below runs before any of their functions is decorated; the numba-free modules (the catalog,
the options and their checks, a study's own models' specs) never import this one, so
Snakemake's parse of a study loads no numba.

Set-up: numba's on-disk cache is pointed at a folder named by the digest of the model
sources (:func:`source_digest`). numba invalidates a cached function only when its own file
changes, not when a component it calls (in another file) does; keying the whole cache on
all model sources means an edited component can never run stale compiled code. A
``NUMBA_CACHE_DIR`` set by the user wins.
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

import numba
from numba.core import config as numba_config


def source_digest(folder: Path) -> str:
    """A short hash (16 hex digits) of every ``.py`` file below ``folder`` (names, contents)."""
    digest = hashlib.sha256()
    for path in sorted(folder.rglob("*.py")):
        digest.update(path.relative_to(folder).as_posix().encode())
        digest.update(path.read_bytes())
    return digest.hexdigest()[:16]


def _source_keyed_numba_cache() -> str:
    """Point numba's on-disk cache at a folder named by the digest of the model sources.

    Returns the folder used: ``$XDG_CACHE_HOME/metacirc/numba/<digest>`` (``~/.cache`` when
    ``XDG_CACHE_HOME`` is unset), or the user's ``NUMBA_CACHE_DIR`` when set.
    """
    if os.environ.get("NUMBA_CACHE_DIR"):
        return str(numba_config.CACHE_DIR)
    cache_home = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
    digest = source_digest(Path(__file__).resolve().parent)
    numba_config.CACHE_DIR = str(cache_home / "metacirc" / "numba" / digest)
    return numba_config.CACHE_DIR


#: Where numba keeps this version's compiled models (set before any model module loads).
NUMBA_CACHE_DIR = _source_keyed_numba_cache()

__all__ = ["NUMBA_CACHE_DIR", "numba", "source_digest"]
