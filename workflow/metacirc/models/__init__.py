"""The 0D models and the one function that builds them: :func:`load_model`."""

from __future__ import annotations

import hashlib
import importlib
import os
from pathlib import Path
from typing import Any

from numba.core import config as numba_config

from metacirc.models.base import Model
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

#: Folder of the parameter-space files shipped with the workflow.
MODEL_CONFIG_DIR = Path(__file__).resolve().parents[3] / "config" / "models"

#: Model name -> (module, class). Modules load lazily, so one model's imports
#: (numba compilation, for instance) cost nothing to a study of another.
REGISTRY: dict[str, tuple[str, str]] = {
    "perfusion": ("metacirc.models.perfusion", "PerfusionModel"),
    "liver": ("metacirc.models.liver", "LiverModel"),
    "pah": ("metacirc.models.pah", "PahModel"),
}

#: Model name -> its variants, first the default (the class's ``variants``, which a test
#: checks), so that a study's variant is checked before any model is compiled.
VARIANTS: dict[str, tuple[str, ...]] = {
    "perfusion": ("default",),
    "liver": ("default",),
    "pah": ("post", "pre"),
}


def load_model(
    name: str,
    variant: str | None = None,
    space_file: str | Path | None = None,
    options: dict[str, Any] | None = None,
) -> Model:
    """Build model ``name`` from its parameter-space file.

    ``space_file`` defaults to ``config/models/<name>.yaml``; ``options`` overrides the
    file's ``options`` (an unknown key is an error); ``variant`` picks a model variant
    (for instance ``"pre"`` for the pre-intervention PAH model).
    """
    if name not in REGISTRY:
        raise ValueError(f"unknown model {name!r}; allowed models are {sorted(REGISTRY)}")
    module_name, class_name = REGISTRY[name]
    cls = getattr(importlib.import_module(module_name), class_name)
    path = Path(space_file) if space_file is not None else MODEL_CONFIG_DIR / f"{name}.yaml"
    space = load_parameter_space(path).with_options(options)
    return cls(space, variant=variant)


__all__ = ["MODEL_CONFIG_DIR", "REGISTRY", "VARIANTS", "Model", "load_model"]
