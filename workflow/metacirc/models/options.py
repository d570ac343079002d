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
(:mod:`metacirc.models.option_checks`), every problem listed at once.

Light on purpose (no numba, no model module): the study config is checked with it at
Snakemake's parse time, which every job repeats; the model modules call the same
functions when they are built, so there is one reading and one check.
"""

from __future__ import annotations

import copy
import functools
from typing import Any

import yaml

from metacirc.parameters import SAFE_LOADER, ParameterSpaceError


class OptionError(ParameterSpaceError):
    """Options that do not fit their model: ``problems`` holds one line per problem, each
    naming where the value came from, its key path and what is allowed."""

    def __init__(self, problems: list[str]) -> None:
        self.problems = list(problems)
        super().__init__("invalid model options:\n  " + "\n  ".join(self.problems))


@functools.cache
def _shipped(model: str) -> dict[str, Any]:
    from metacirc.models import MODEL_CONFIG_DIR

    path = MODEL_CONFIG_DIR / f"{model}.yaml"
    with path.open() as handle:
        options = (yaml.load(handle, Loader=SAFE_LOADER) or {}).get("options") or {}
    if not isinstance(options, dict):
        raise ParameterSpaceError(f"{path}: options must be a mapping")
    return options


def shipped_options(model: str) -> dict[str, Any]:
    """Every option of ``model`` with its default: the ``options`` of the shipped
    ``config/models/<model>.yaml`` (a fresh copy; the file is read once per process)."""
    return copy.deepcopy(_shipped(model))


def _join(where: str, path: tuple[str, ...]) -> str:
    return ".".join((where, *path)) if path else where


def _merge(default: Any, given: Any, where: str, path: tuple[str, ...], problems: list[str]):
    if isinstance(default, dict):
        if not isinstance(given, dict):
            problems.append(
                f"{_join(where, path)}: must be a mapping with the keys {sorted(default)}, "
                f"got {given!r}"
            )
            return copy.deepcopy(default)
        unknown = sorted(str(k) for k in set(given) - set(default))
        if unknown:
            problems.append(
                f"{_join(where, path)}: unknown key(s) {unknown}; allowed keys are "
                f"{sorted(default)}"
            )
        return {
            key: _merge(value, given[key], where, (*path, key), problems)
            if key in given else copy.deepcopy(value)
            for key, value in default.items()
        }
    if isinstance(given, dict):
        problems.append(
            f"{_join(where, path)}: must be a single value (default {default!r}), not a "
            f"mapping"
        )
        return copy.deepcopy(default)
    return copy.deepcopy(given)


def complete_options(
    defaults: dict[str, Any], given: dict[str, Any] | None, where: str
) -> dict[str, Any]:
    """``given`` completed key by key, at every level, from ``defaults``.

    ``where`` names the origin of ``given`` and is the root of every key path in an error
    (``"config/models/my_liver.yaml: options"``, ``"config field models.liver.options"``).
    Raises :class:`OptionError` listing every unknown key and every mapping given for a
    single value (or the reverse).
    """
    problems: list[str] = []
    merged = _merge(defaults, given if given is not None else {}, where, (), problems)
    if problems:
        raise OptionError(problems)
    return merged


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
    (:func:`complete_options`), then every value checked
    (:func:`metacirc.models.option_checks.option_problems`).

    ``overrides_where`` names the overrides in errors (default ``"<model> options"``; the
    study check passes ``"config field models.<entry>.options"``). A bad value is reported
    at the overrides when they set it, else at the file. Raises :class:`OptionError`.
    """
    from metacirc.models.option_checks import option_problems

    overrides_where = overrides_where or f"{model} options"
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


def _problem(where: str, path: str, value: Any, allowed: str) -> str:
    return f"{where}.{path}: {value!r} is not allowed; it must be {allowed}"


def check_options(model: str, options: dict[str, Any], where: str) -> None:
    """Check every value of ``model``'s settled ``options``
    (:func:`metacirc.models.option_checks.option_problems`); ``where`` is the root of the
    key paths in errors. Raises :class:`OptionError` listing every bad value."""
    from metacirc.models.option_checks import option_problems

    problems = [_problem(where, *problem) for problem in option_problems(model, options)]
    if problems:
        raise OptionError(problems)
