"""Parameter spaces: the inputs and outputs of a model, read from its YAML file.

A parameter-space file (``config/models/<model>.yaml``) is the whole truth about a model's
interface: every input with its unit, bounds, default and description, every output with
its unit, description and physiological range, and the model's named options. This module
reads such a file and checks it, so that a mistake is reported with the file, the entry and
what is allowed, before any simulation runs.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

#: libyaml's safe loader where PyYAML has it (the same documents, about 8 times faster: a
#: study's files are read again at every Snakemake job's parse), else the pure-Python one.
SAFE_LOADER = getattr(yaml, "CSafeLoader", yaml.SafeLoader)


class ParameterSpaceError(ValueError):
    """A parameter-space file or an input table breaks the rules of its model."""


@dataclass(frozen=True)
class Parameter:
    """One model input: ``low <= default <= high``, in ``unit``."""

    name: str
    unit: str
    low: float
    high: float
    default: float
    description: str
    symbol: str = ""
    sampled: bool = True

    @property
    def width(self) -> float:
        """Width of the sampling range, in ``unit``."""
        return self.high - self.low


@dataclass(frozen=True)
class Output:
    """One model output. ``size > 1`` marks a signal stored as ``size`` columns.

    ``physiological_range`` is ``(low, high)`` in ``unit`` (either end may be ``None``),
    or ``None`` when the output is not filtered.
    """

    name: str
    unit: str
    description: str
    physiological_range: tuple[float | None, float | None] | None = None
    size: int = 1

    @property
    def columns(self) -> list[str]:
        """Column names of this output in a dataset table."""
        if self.size == 1:
            return [self.name]
        width = len(str(self.size - 1))
        return [f"{self.name}_{k:0{width}d}" for k in range(self.size)]


@dataclass(frozen=True)
class ParameterSpace:
    """Inputs, outputs and options of one model, as read from its parameter-space file."""

    name: str
    title: str
    inputs: tuple[Parameter, ...]
    outputs: tuple[Output, ...]
    options: dict[str, Any] = field(default_factory=dict)
    source: str = "<memory>"

    @property
    def sampled_inputs(self) -> tuple[Parameter, ...]:
        """The inputs a study samples (``sampled: true``); the rest stay at defaults."""
        return tuple(p for p in self.inputs if p.sampled)

    @property
    def input_names(self) -> list[str]:
        return [p.name for p in self.inputs]

    @property
    def output_columns(self) -> list[str]:
        """All output columns, signals expanded, in file order."""
        return [c for o in self.outputs for c in o.columns]

    @property
    def scalar_outputs(self) -> tuple[Output, ...]:
        return tuple(o for o in self.outputs if o.size == 1)

    def input(self, name: str) -> Parameter:
        for p in self.inputs:
            if p.name == name:
                return p
        raise KeyError(f"{self.source}: no input named {name!r}; inputs are {self.input_names}")

    def defaults(self) -> dict[str, float]:
        return {p.name: p.default for p in self.inputs}

    def salib_problem(self, names: list[str] | None = None) -> dict[str, Any]:
        """The SALib ``problem`` dict for the sampled inputs (or the named ones)."""
        chosen = self.sampled_inputs if names is None else tuple(self.input(n) for n in names)
        return {
            "num_vars": len(chosen),
            "names": [p.name for p in chosen],
            "bounds": [[p.low, p.high] for p in chosen],
        }

    def with_options(
        self, overrides: dict[str, Any] | None, where: str | None = None
    ) -> ParameterSpace:
        """A copy whose options are settled: for a model of the workflow, the shipped
        file's options completed by this file's and then by ``overrides``, key by key at
        every level, and every value checked (:func:`metacirc.models.options.settle_options`);
        for any other space, this file's options completed by ``overrides``.

        ``where`` names the overrides in errors (``"config field models.<entry>.options"``).
        An unknown key or a bad value is an ``OptionError`` (a :class:`ParameterSpaceError`)
        naming its origin, key path and what is allowed.
        """
        from metacirc.models.interfaces import INTERFACES
        from metacirc.models.options import complete_options, settle_options

        if self.name in INTERFACES:
            merged = settle_options(self.name, self.options, self.source, overrides, where)
        elif overrides:
            merged = complete_options(self.options, overrides, where or "options overrides")
        else:
            return self
        return ParameterSpace(self.name, self.title, self.inputs, self.outputs, merged, self.source)

    def with_ranges(self, ranges: dict[str, list[float | None]] | None) -> ParameterSpace:
        """A copy whose outputs' physiological ranges are replaced by ``ranges``."""
        if not ranges:
            return self
        names = [o.name for o in self.scalar_outputs]
        unknown = sorted(set(ranges) - set(names))
        if unknown:
            raise ParameterSpaceError(
                f"{self.source}: filter range for unknown output(s) {unknown}; "
                f"scalar outputs are {names}"
            )
        outputs = []
        for o in self.outputs:
            if o.name in ranges:
                low, high = _parse_range(ranges[o.name], f"{self.source}: output {o.name}")
                o = Output(o.name, o.unit, o.description, (low, high), o.size)
            outputs.append(o)
        return ParameterSpace(
            self.name, self.title, self.inputs, tuple(outputs), self.options, self.source
        )


def _require(entry: dict[str, Any], key: str, where: str) -> Any:
    if key not in entry or entry[key] is None:
        raise ParameterSpaceError(f"{where}: missing field {key!r}")
    return entry[key]


def _number(value: Any, where: str, key: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ParameterSpaceError(f"{where}: {key} must be a number, got {value!r}")
    if not math.isfinite(value):
        raise ParameterSpaceError(f"{where}: {key} must be finite, got {value!r}")
    return float(value)


def _parse_range(value: Any, where: str) -> tuple[float | None, float | None]:
    if not isinstance(value, (list, tuple)) or len(value) != 2:
        raise ParameterSpaceError(
            f"{where}: range must be a list [low, high] (null for an open end), got {value!r}"
        )
    low = None if value[0] is None else _number(value[0], where, "range low")
    high = None if value[1] is None else _number(value[1], where, "range high")
    if low is not None and high is not None and not low < high:
        raise ParameterSpaceError(f"{where}: range low {low} must be below high {high}")
    return low, high


def _parse_input(entry: Any, where: str) -> Parameter:
    if not isinstance(entry, dict):
        raise ParameterSpaceError(f"{where}: each input must be a mapping, got {entry!r}")
    name = str(_require(entry, "name", where))
    where = f"{where} ({name})"
    unit = _require(entry, "unit", where)
    if not isinstance(unit, str) or not unit.strip():
        raise ParameterSpaceError(
            f"{where}: unit must be a non-empty string ('1' for dimensionless)"
        )
    low = _number(_require(entry, "low", where), where, "low")
    high = _number(_require(entry, "high", where), where, "high")
    default = _number(_require(entry, "default", where), where, "default")
    if not low < high:
        raise ParameterSpaceError(f"{where}: low {low} must be below high {high}")
    if not low <= default <= high:
        raise ParameterSpaceError(
            f"{where}: default {default} lies outside [low, high] = [{low}, {high}]"
        )
    description = str(_require(entry, "description", where))
    sampled = entry.get("sampled", True)
    if not isinstance(sampled, bool):
        raise ParameterSpaceError(f"{where}: sampled must be true or false, got {sampled!r}")
    allowed = {"name", "unit", "low", "high", "default", "description", "symbol", "sampled"}
    extra = sorted(set(entry) - allowed)
    if extra:
        raise ParameterSpaceError(
            f"{where}: unknown field(s) {extra}; allowed fields are {sorted(allowed)}"
        )
    return Parameter(
        name, unit, low, high, default, description, str(entry.get("symbol", "")), sampled
    )


def _parse_output(entry: Any, where: str) -> Output:
    if not isinstance(entry, dict):
        raise ParameterSpaceError(f"{where}: each output must be a mapping, got {entry!r}")
    name = str(_require(entry, "name", where))
    where = f"{where} ({name})"
    unit = _require(entry, "unit", where)
    if not isinstance(unit, str) or not unit.strip():
        raise ParameterSpaceError(
            f"{where}: unit must be a non-empty string ('1' for dimensionless)"
        )
    description = str(_require(entry, "description", where))
    size = entry.get("size", 1)
    if isinstance(size, bool) or not isinstance(size, int) or size < 1:
        raise ParameterSpaceError(f"{where}: size must be a positive integer, got {size!r}")
    phys = entry.get("range")
    physiological_range = None if phys is None else _parse_range(phys, where)
    if physiological_range is not None and size > 1:
        raise ParameterSpaceError(f"{where}: a signal output (size > 1) cannot have a range")
    allowed = {"name", "unit", "description", "range", "size"}
    extra = sorted(set(entry) - allowed)
    if extra:
        raise ParameterSpaceError(
            f"{where}: unknown field(s) {extra}; allowed fields are {sorted(allowed)}"
        )
    return Output(name, unit, description, physiological_range, size)


def _unique(names: list[str], where: str, kind: str) -> None:
    seen: set[str] = set()
    for n in names:
        if n in seen:
            raise ParameterSpaceError(f"{where}: {kind} name {n!r} appears more than once")
        seen.add(n)


def parse_parameter_space(data: Any, source: str = "<memory>") -> ParameterSpace:
    """Build and check a :class:`ParameterSpace` from the mapping of a YAML file."""
    if not isinstance(data, dict):
        raise ParameterSpaceError(f"{source}: the file must hold a mapping at top level")
    name = str(_require(data, "name", source))
    inputs_raw = _require(data, "inputs", source)
    outputs_raw = _require(data, "outputs", source)
    if not isinstance(inputs_raw, list) or not inputs_raw:
        raise ParameterSpaceError(f"{source}: inputs must be a non-empty list")
    if not isinstance(outputs_raw, list) or not outputs_raw:
        raise ParameterSpaceError(f"{source}: outputs must be a non-empty list")
    inputs = tuple(_parse_input(e, f"{source}: inputs[{i}]") for i, e in enumerate(inputs_raw))
    outputs = tuple(_parse_output(e, f"{source}: outputs[{i}]") for i, e in enumerate(outputs_raw))
    _unique([p.name for p in inputs], source, "input")
    _unique([o.name for o in outputs], source, "output")
    if not any(p.sampled for p in inputs):
        raise ParameterSpaceError(f"{source}: at least one input must have sampled: true")
    options = data.get("options") or {}
    if not isinstance(options, dict):
        raise ParameterSpaceError(f"{source}: options must be a mapping")
    allowed = {"name", "title", "description", "inputs", "outputs", "options"}
    extra = sorted(set(data) - allowed)
    if extra:
        raise ParameterSpaceError(
            f"{source}: unknown top-level field(s) {extra}; allowed are {sorted(allowed)}"
        )
    space = ParameterSpace(
        name, str(data.get("title", name)), inputs, outputs, dict(options), source
    )
    from metacirc.models.interfaces import interface_problems

    problems = interface_problems(space)
    if problems:
        raise ParameterSpaceError("\n  ".join(f"{source}: {problem}" for problem in problems))
    return space


def load_parameter_space(path: str | Path) -> ParameterSpace:
    """Read and check a parameter-space YAML file."""
    path = Path(path)
    if not path.is_file():
        raise ParameterSpaceError(f"parameter-space file {path} does not exist")
    with path.open() as handle:
        data = yaml.load(handle, Loader=SAFE_LOADER)
    return parse_parameter_space(data, str(path))


def full_inputs(space: ParameterSpace, table: Any) -> dict[str, np.ndarray]:
    """Every input of ``space`` as a float array, taken from ``table`` or its default.

    ``table`` is a DataFrame (or mapping of arrays) holding some inputs by name. A column
    that is not an input of the model is an error naming it and the allowed names.
    """
    columns = list(table.keys())
    unknown = [c for c in columns if c not in space.input_names]
    if unknown:
        raise ParameterSpaceError(
            f"{space.name}: unknown input column(s) {unknown}; "
            f"inputs of this model are {space.input_names}"
        )
    n = len(table[columns[0]]) if columns else 0
    if n == 0:
        raise ParameterSpaceError(f"{space.name}: the input table has no rows or columns")
    values: dict[str, np.ndarray] = {}
    for p in space.inputs:
        if p.name in table:
            values[p.name] = np.asarray(table[p.name], dtype=float)
        else:
            values[p.name] = np.full(n, p.default)
    return values
