"""One way to read a model's options: the shipped file's options, completed key by key.

A model's options (``options:`` of its parameter-space file, e.g. the liver's resection or
Model 3's dose) come in three layers: the shipped file ``config/models/<model>.yaml``,
which holds every option with its default; the study's own parameter-space file, if
``space_file`` names one; and the study's overrides (``models.<entry>.options``). Each
layer is merged into the one below key by key at every level, so that
``{"solver": {"max_cycles": 80}}`` keeps the other solver settings. A key the shipped
file does not have, or a mapping where the shipped file has a single value (and the
reverse), is an error naming where it came from (the file, or the study config field),
the key path and the allowed keys. The settled options are then checked value by value
(the function its catalog line names, :mod:`metacirc.models.catalog`), every problem
listed at once. A user model (a study entry with ``simulator:``) has no shipped file: its
own file's options are the defaults, completed by the study's overrides.

An option that moved (Model 2's solver settings, now in its ``solver`` section like every
model's: :data:`MOVED_OPTIONS`) is an error naming its old and its new key path, in a file
or in the study's overrides.

Light on purpose (no numba, no model module): the study config is checked with it at
Snakemake's parse time, which every job repeats; :func:`metacirc.models.load_model`
settles a model's options with the same functions before it builds the model, which
takes them as they are: one reading and one check.
"""

from __future__ import annotations

import copy
import functools
from pathlib import Path
from typing import Any

import yaml

from metacirc.models.catalog import CATALOG, Problem, shipped_space_file
from metacirc.parameters import (
    SAFE_LOADER,
    OptionError,
    ParameterSpace,
    ParameterSpaceError,
    complete_options,
)

__all__ = [
    "MOVED_OPTIONS", "OptionError", "check_options", "complete_options", "option_problems",
    "settle_options", "settle_space_options", "shipped_options",
]

#: Options that moved, per built-in model: old key -> its key path now. Model 2's solver
#: settings sat at the top level of its options; they are in its ``solver`` section, the
#: layout of every model's (:mod:`metacirc.models.solver`).
MOVED_OPTIONS: dict[str, dict[str, str]] = {
    "pah": {key: f"solver.{key}" for key in (
        "max_cycles", "tolerance", "steps_per_cycle", "samples_per_cycle", "stiffness_limit",
        "max_steps_per_cycle", "flow_balance_tolerance")},
}


@functools.cache
def _shipped(path: Path) -> dict[str, Any]:
    with path.open() as handle:
        options = (yaml.load(handle, Loader=SAFE_LOADER) or {}).get("options") or {}
    if not isinstance(options, dict):
        raise ParameterSpaceError(f"{path}: options must be a mapping")
    return options


def shipped_options(model: str) -> dict[str, Any]:
    """Every option of built-in ``model`` with its default: the ``options`` of the shipped
    ``config/models/<model>.yaml`` (a fresh copy; the file is read once per process)."""
    return copy.deepcopy(_shipped(shipped_space_file(model)))


def option_problems(model: str, options: dict[str, Any]) -> list[Problem]:
    """Every bad value of built-in ``model``'s settled ``options`` (its catalog line's
    ``option_checks``); empty for a model without checks."""
    return CATALOG[model].option_problems(options) if model in CATALOG else []


def _lookup(options: dict[str, Any], path: str) -> bool:
    """Whether the dotted ``path`` is a key (at its level) of ``options``."""
    node: Any = options
    for part in path.split("."):
        if not isinstance(node, dict) or part not in node:
            return False
        node = node[part]
    return True


def settle_options(
    model: str,
    file_options: dict[str, Any] | None,
    source: str,
    overrides: dict[str, Any] | None = None,
    overrides_where: str | None = None,
) -> dict[str, Any]:
    """The options a ``model`` runs with: shipped defaults, then the options of the
    parameter-space file ``source``, then ``overrides``, each completing the one before
    (:func:`complete_options`), then every value checked (:func:`option_problems`).

    ``overrides_where`` names the overrides in errors (default ``"<model> options"``; the
    study check passes ``"config field models.<entry>.options"``). A bad value is reported
    at the overrides when they set it, else at the file. Raises :class:`OptionError`.
    """
    overrides_where = overrides_where or f"{model} options"
    moved = [*_moved_keys(model, file_options, f"{source}: options"),
             *_moved_keys(model, overrides, overrides_where)]
    if moved:
        raise OptionError(moved)
    settled = complete_options(shipped_options(model), file_options, f"{source}: options")
    settled = complete_options(settled, overrides, overrides_where)
    problems = []
    for path, value, allowed in option_problems(model, settled):
        where = overrides_where if overrides and _lookup(overrides, path) else (
            f"{source}: options")
        problems.append(_problem(where, path, value, allowed))
    if problems:
        raise OptionError(problems)
    return settled


def _moved_keys(model: str, options: dict[str, Any] | None, where: str) -> list[str]:
    """One line per key of ``options`` (given at ``where``) that has moved
    (:data:`MOVED_OPTIONS`), naming its old and its new key path."""
    moved = MOVED_OPTIONS.get(model, {})
    lines = []
    for old, new in moved.items():
        if isinstance(options, dict) and old in options:
            section, _, key = new.rpartition(".")
            lines.append(f"{where}.{old}: this option has moved to {where}.{new}; write "
                         f"{section}: {{{key}: {options[old]!r}}}")
    return lines


def _problem(where: str, path: str, value: Any, allowed: str) -> str:
    return f"{where}.{path}: {value!r} is not allowed; it must be {allowed}"


def check_options(model: str, options: dict[str, Any], where: str) -> None:
    """Check every value of ``model``'s settled ``options`` (:func:`option_problems`);
    ``where`` is the root of the key paths in errors. Raises :class:`OptionError` listing
    every bad value."""
    problems = [_problem(where, *problem) for problem in option_problems(model, options)]
    if problems:
        raise OptionError(problems)


def settle_space_options(
    space: ParameterSpace,
    overrides: dict[str, Any] | None,
    where: str | None = None,
    builtin: str | None = None,
) -> ParameterSpace:
    """A copy of ``space`` whose options are settled.

    For a ``builtin`` model (its catalog name): the shipped file's options completed by
    ``space``'s and then by ``overrides``, and every value checked
    (:func:`settle_options`). For a user model (``builtin`` None): ``space``'s own options
    completed by ``overrides`` (:func:`complete_options`), no value check. ``where`` names
    the overrides in errors (``"config field models.<entry>.options"``). An unknown key or
    a bad value is an :class:`OptionError` naming its origin, key path and what is allowed.
    """
    if builtin is None:
        return space.with_options(overrides, where)
    merged = settle_options(builtin, space.options, space.source, overrides, where)
    return space.with_options_replaced(merged)
