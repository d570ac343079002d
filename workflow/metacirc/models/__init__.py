"""The 0D models and the one function that builds a built-in one: :func:`load_model`.

The built-in models are listed in :mod:`metacirc.models.catalog`, one line each; a study's
own models (entries with ``simulator:``) are built by :mod:`metacirc.models.user`.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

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
    ``"pre"`` for the pre-intervention PAH model). The options are settled here, once
    (:func:`metacirc.models.options.settle_space_options`: the shipped defaults completed
    by the file's and by ``options``, every value checked); the model takes them as they
    are.
    """
    entry = builtin(name)
    cls = entry.model_class()
    path = Path(space_file) if space_file is not None else shipped_space_file(name)
    space = load_parameter_space(path)
    check_interface(name, space)
    space = settle_space_options(space, options, builtin=name)
    return cls(space, variant=variant)


__all__ = ["CATALOG", "MODEL_CONFIG_DIR", "Model", "load_model"]
