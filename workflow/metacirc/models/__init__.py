"""The 0D models and the one function that builds them: :func:`load_model`."""

from __future__ import annotations

import importlib
from pathlib import Path
from typing import Any

from metacirc.models.base import Model
from metacirc.parameters import load_parameter_space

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
