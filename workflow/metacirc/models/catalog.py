"""The built-in models: one catalog line each.

A built-in model is three things: its module (the equations, a :class:`metacirc.models.base.Model`
subclass), its shipped parameter-space file ``config/models/<name>.yaml`` and its line in
:data:`CATALOG`, which says where the class is, which variants the code implements (the
first is the default) and which function checks its option values. Everything else is
derived from these: the model names a study may use (the schema's lists, filled in at
validation time), the variants checked at parse time, the option defaults (the shipped
file's ``options``) and the input and output names a study's own parameter-space file
must keep (the shipped file's: the same names, each output the same kind, signal or
scalar).

Light on purpose (no numba, no model module): the study config is checked with it at
Snakemake's parse time, which every job repeats; the model class is imported only by
:meth:`BuiltIn.model_class`.
"""

from __future__ import annotations

import functools
import importlib
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from metacirc.models.option_checks import Problem
from metacirc.parameters import ParameterSpace, ParameterSpaceError, load_parameter_space

#: Folder of the parameter-space files shipped with the workflow (``<name>.yaml`` each).
MODEL_CONFIG_DIR = Path(__file__).resolve().parents[3] / "config" / "models"


@dataclass(frozen=True)
class BuiltIn:
    """One built-in model.

    ``target``: ``"module:Class"`` of its :class:`~metacirc.models.base.Model` subclass,
    imported on first use only (so that one model's numba compilation costs nothing to a
    study of another). ``variants``: the variants its code implements, first the default
    (the class reads its ``variants`` from here). ``option_checks``: the function (or its
    ``"module:function"``, in a light module such as :mod:`metacirc.models.option_checks`)
    of the settled options returning one ``(key path, value, what is allowed)`` per bad
    value; ``None`` checks nothing beyond the keys (those of the shipped file).
    """

    target: str
    variants: tuple[str, ...] = ("default",)
    option_checks: Callable[[dict[str, Any]], list[Problem]] | str | None = None

    def model_class(self) -> type:
        """The model's class (imports its module)."""
        return _resolve(self.target)

    def option_problems(self, options: dict[str, Any]) -> list[Problem]:
        """Every bad value of the settled ``options`` (empty without ``option_checks``)."""
        check = self.option_checks
        if check is None:
            return []
        return (_resolve(check) if isinstance(check, str) else check)(options)


def _resolve(target: str) -> Any:
    module, _, name = target.partition(":")
    return getattr(importlib.import_module(module), name)


#: Where the option checks of the shipped models are.
_CHECKS = "metacirc.models.option_checks"


#: Model name -> its catalog line. A new built-in model adds one line here, its module and
#: its config/models/<name>.yaml.
CATALOG: dict[str, BuiltIn] = {
    "perfusion": BuiltIn("metacirc.models.perfusion:PerfusionModel",
                         option_checks=f"{_CHECKS}:perfusion_problems"),
    "liver": BuiltIn("metacirc.models.liver:LiverModel",
                     option_checks=f"{_CHECKS}:liver_problems"),
    "pah": BuiltIn("metacirc.models.pah:PahModel", ("post", "pre"), f"{_CHECKS}:pah_problems"),
}


def model_names() -> list[str]:
    """The built-in models, in catalog order."""
    return list(CATALOG)


def builtin(name: str) -> BuiltIn:
    """The catalog line of model ``name``; a ``ValueError`` names the allowed models."""
    if name not in CATALOG:
        raise ValueError(f"unknown model {name!r}; allowed models are {sorted(CATALOG)}")
    return CATALOG[name]


def variants_of(name: str) -> tuple[str, ...]:
    """The variants of built-in model ``name``, first the default."""
    return builtin(name).variants


def shipped_space_file(name: str) -> Path:
    """The shipped parameter-space file of built-in model ``name``."""
    builtin(name)
    return MODEL_CONFIG_DIR / f"{name}.yaml"


@functools.cache
def _read_space(path: Path) -> ParameterSpace:
    return load_parameter_space(path)


def shipped_space(name: str) -> ParameterSpace:
    """The shipped parameter space of built-in model ``name`` (read once per process)."""
    return _read_space(shipped_space_file(name))


def _names(names: list[str]) -> str:
    return ", ".join(sorted(names)) if names else "none"


#: Up to this many expected names are listed in an error; more are referred to the file.
LISTED_NAMES = 12


def _expected(model: str, kind: str, names: list[str]) -> str:
    if len(names) <= LISTED_NAMES:
        return f"{len(names)} {kind}: {', '.join(names)}"
    return f"{len(names)} {kind}, those of the shipped config/models/{model}.yaml"


def interface_problems(model: str, space: ParameterSpace) -> list[str]:
    """What in ``space`` does not fit built-in model ``model`` (empty when it fits), one
    line per problem: its inputs and outputs must be those of the shipped file (the names
    the model's code reads and computes), each output of the same kind (signal or
    scalar)."""
    shipped = shipped_space(model)
    problems = []
    expected = shipped.input_names
    given = space.input_names
    missing = [n for n in expected if n not in given]
    unknown = [n for n in given if n not in expected]
    if missing or unknown:
        problems.append(
            f"inputs do not fit the {model} model: missing {_names(missing)}; "
            f"unknown {_names(unknown)}; the model reads exactly "
            f"{_expected(model, 'inputs', expected)}"
        )
    expected = [o.name for o in shipped.outputs]
    declared = [o.name for o in space.outputs]
    missing = [n for n in expected if n not in declared]
    unknown = [n for n in declared if n not in expected]
    if missing or unknown:
        problems.append(
            f"outputs do not fit the {model} model: missing {_names(missing)}; "
            f"unknown {_names(unknown)}; the model computes exactly "
            f"{_expected(model, 'outputs', expected)}"
        )
    signals = {o.name for o in shipped.signal_outputs}
    for output in space.outputs:
        if output.name not in expected:
            continue
        if output.name in signals and not output.is_signal:
            problems.append(
                f"output {output.name} is a signal of the {model} model: its size (the "
                f"number of time samples) must be at least 2, got {output.size}"
            )
        elif output.name not in signals and output.is_signal:
            problems.append(
                f"output {output.name} of the {model} model is a scalar: size must be "
                f"1 (or left out), got {output.size}"
            )
    return problems


def check_interface(model: str, space: ParameterSpace) -> None:
    """Raise a :class:`ParameterSpaceError` naming ``space``'s file and every problem of
    :func:`interface_problems`; nothing when it fits (or is the shipped file itself)."""
    problems = interface_problems(model, space)
    if problems:
        raise ParameterSpaceError(
            "\n  ".join(f"{space.source}: {problem}" for problem in problems)
        )
