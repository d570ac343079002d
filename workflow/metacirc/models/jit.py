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

Inside that folder a model file's functions are cached by the file's path relative to the
model sources (:class:`SourceDigestLocator`), not numba's default of its absolute path and
modification time, which no two checkouts share: every copy of the workflow (a fresh clone,
each of the test suite's study copies) compiled Model 2 anew, about 20 s of CPU per process
(Model 1 about 7 s), in each of the first jobs that started side by side. The digest already
names the sources, so the compiled code of one checkout is valid in every other.
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path
from typing import Any

import numba
from numba.core import caching
from numba.core import config as numba_config

#: The model sources: this package (the solver, the components, the models).
MODELS_FOLDER = Path(__file__).resolve().parent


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
    numba_config.CACHE_DIR = str(cache_home / "metacirc" / "numba" / SOURCE_DIGEST)
    return numba_config.CACHE_DIR


class SourceDigestLocator(caching.UserProvidedCacheLocator):
    """numba's cache locator for the model sources, wherever the checkout lies: a function
    of ``<models>/components/valves.py`` is cached in ``<cache>/components/``, and its
    freshness stamp is the digest of all model sources (the folder's name already), not the
    file's modification time. Functions of any other file keep numba's own locators."""

    def __init__(self, py_func: Any, py_file: str) -> None:
        self._py_file = py_file
        self._lineno = py_func.__code__.co_firstlineno
        relative = Path(py_file).resolve().parent.relative_to(MODELS_FOLDER)
        self._cache_path = str(Path(numba_config.CACHE_DIR, "models", relative))

    def get_source_stamp(self) -> str:
        """The digest of the model sources (a changed file changes the cache folder)."""
        return SOURCE_DIGEST

    @classmethod
    def from_function(cls, py_func: Any, py_file: str) -> SourceDigestLocator | None:
        """This locator for a function of the model sources, else None (numba's own)."""
        if os.environ.get("NUMBA_CACHE_DIR") or not Path(py_file).resolve().is_relative_to(
            MODELS_FOLDER
        ):
            return None
        return super().from_function(py_func, py_file)


#: The digest of the model sources, which names their cache folder.
SOURCE_DIGEST = source_digest(MODELS_FOLDER)
#: Where numba keeps this version's compiled models (set before any model module loads).
NUMBA_CACHE_DIR = _source_keyed_numba_cache()
if SourceDigestLocator not in caching.CacheImpl._locator_classes:
    caching.CacheImpl._locator_classes.insert(0, SourceDigestLocator)

__all__ = ["NUMBA_CACHE_DIR", "SOURCE_DIGEST", "SourceDigestLocator", "numba", "source_digest"]
