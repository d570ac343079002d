"""Parameter spaces: the inputs and outputs of a model, read from its YAML file.

A parameter-space file (``config/models/<model>.yaml``) is the whole truth about a model's
interface: every input with its unit, bounds, default and description, every output with
its unit, description and physiological range (a signal also its time grid, the scalar
outputs its features stand for and the input whose low and high make its examples), and
the model's named options. This module reads such a file and checks it, so that a mistake
is reported with the file, the entry and what is allowed, before any simulation runs.

It knows no model: whether a file fits a built-in model's code is checked against the
shipped file by :mod:`metacirc.models.catalog`, and a model's options are settled by
:mod:`metacirc.models.options`.
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
import yaml

#: libyaml's safe loader where PyYAML has it (the same documents, about 8 times faster: a
#: study's files are read again at every Snakemake job's parse), else the pure-Python one.
SAFE_LOADER = getattr(yaml, "CSafeLoader", yaml.SafeLoader)


class ParameterSpaceError(ValueError):
    """A parameter-space file or an input table breaks the rules of its model."""


class OptionError(ParameterSpaceError):
    """Options that do not fit their model: ``problems`` holds one line per problem, each
    naming where the value came from, its key path and what is allowed."""

    def __init__(self, problems: list[str]) -> None:
        self.problems = list(problems)
        super().__init__("invalid model options:\n  " + "\n  ".join(self.problems))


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


#: The scalar features of a signal that a signal output's ``features`` may name (those of
#: :func:`metacirc.analysis.features.signal_features`): the time of the maximum, the
#: maximum and the area under the curve.
SIGNAL_FEATURES: tuple[str, ...] = ("peak_time", "peak", "area")


def _option_value(options: dict[str, Any], path: str) -> Any:
    """The value at the dotted key ``path`` of ``options``; ``KeyError`` if it has none."""
    node: Any = options
    for part in path.split("."):
        if not isinstance(node, dict) or part not in node:
            raise KeyError(path)
        node = node[part]
    return node


@dataclass(frozen=True)
class SignalTime:
    """The time grid of a signal output: its ``size`` samples equispaced from ``start`` to
    ``end``, both included, in ``unit``.

    ``start`` and ``end`` are numbers, or the dotted name of a number among the model's
    options (``window_end_s``), so that the grid follows the option the model samples
    with, overrides included: one source of truth.
    """

    start: float | str
    end: float | str
    unit: str

    def bounds(self, options: dict[str, Any], where: str) -> tuple[float, float]:
        """``(start, end)`` as numbers, option names read from the settled ``options``;
        ``where`` (file and entry) starts every error."""
        values = []
        for key, given in (("start", self.start), ("end", self.end)):
            if isinstance(given, str):
                try:
                    found = _option_value(options, given)
                except KeyError:
                    raise ParameterSpaceError(
                        f"{where}: time.{key} names the option {given!r}, which the model's "
                        f"options do not have; options are {sorted(options)}"
                    ) from None
                values.append(_number(found, where, f"time.{key} (option {given})"))
            else:
                values.append(float(given))
        start, end = values
        if not start < end:
            raise ParameterSpaceError(
                f"{where}: time.start {start} must be below time.end {end}"
            )
        return start, end


@dataclass(frozen=True)
class Output:
    """One model output. ``size > 1`` marks a signal stored as ``size`` columns.

    ``physiological_range`` is ``(low, high)`` in ``unit`` (either end may be ``None``),
    or ``None`` when the output is not filtered. A signal may also declare its ``time``
    grid, its ``features`` (feature of :data:`SIGNAL_FEATURES` -> the scalar output of the
    same file it stands for, e.g. ``{"peak": "peak_concentration"}``) and
    ``examples_input``, the input whose low and high values make its healthy and diseased
    examples in the figures.
    """

    name: str
    unit: str
    description: str
    physiological_range: tuple[float | None, float | None] | None = None
    size: int = 1
    time: SignalTime | None = None
    features: dict[str, str] = field(default_factory=dict)
    examples_input: str | None = None

    @property
    def columns(self) -> list[str]:
        """Column names of this output in a dataset table."""
        if self.size == 1:
            return [self.name]
        width = len(str(self.size - 1))
        return [f"{self.name}_{k:0{width}d}" for k in range(self.size)]

    @property
    def is_signal(self) -> bool:
        """Whether the output is a signal (``size`` > 1 columns)."""
        return self.size > 1

    @property
    def signal_features(self) -> dict[str, str]:
        """Feature -> scalar output it stands for (empty for a scalar or when undeclared)."""
        return dict(self.features)

    def times(self, options: dict[str, Any] | None = None, where: str | None = None
              ) -> np.ndarray | None:
        """The ``size`` sample times of a signal, in ``time.unit``, or ``None`` when the
        output declares no ``time``. Option names in the grid are read from ``options``
        (the model's settled options); ``where`` names the output in errors."""
        if self.time is None:
            return None
        start, end = self.time.bounds(options or {}, where or f"output {self.name}")
        return np.linspace(start, end, self.size)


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

    @property
    def signal_outputs(self) -> tuple[Output, ...]:
        """The outputs that are signals (``size`` > 1), in file order."""
        return tuple(o for o in self.outputs if o.is_signal)

    def output(self, name: str) -> Output:
        for o in self.outputs:
            if o.name == name:
                return o
        raise KeyError(
            f"{self.source}: no output named {name!r}; outputs are {[o.name for o in self.outputs]}"
        )

    def signal_times(self, name: str) -> np.ndarray | None:
        """Sample times of the signal output ``name`` (its ``time`` grid, option names read
        from this space's options), or ``None`` if it declares no grid."""
        output = self.output(name)
        return output.times(self.options, f"{self.source}: output {name}")

    def with_options(
        self, overrides: dict[str, Any] | None, where: str | None = None
    ) -> ParameterSpace:
        """A copy whose options are this file's completed by ``overrides``, key by key at
        every level (:func:`complete_options`; ``where`` names the overrides in errors).

        This file's options are the defaults: right for a user model. A built-in model's
        options are settled against its shipped file and checked value by value by
        :func:`metacirc.models.options.settle_space_options` instead.
        """
        if not overrides:
            return self
        return self.with_options_replaced(
            complete_options(self.options, overrides, where or "options overrides")
        )

    def with_options_replaced(self, options: dict[str, Any]) -> ParameterSpace:
        """A copy holding ``options`` as they are (settling them is
        :func:`metacirc.models.options.settle_space_options`'s job)."""
        return replace(self, options=dict(options))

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
                o = replace(o, physiological_range=(low, high))
            outputs.append(o)
        return replace(self, outputs=tuple(outputs))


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
    allowed = {"name", "unit", "description", "range", "size", *SIGNAL_FIELDS}
    extra = sorted(set(entry) - allowed)
    if extra:
        raise ParameterSpaceError(
            f"{where}: unknown field(s) {extra}; allowed fields are {sorted(allowed)}"
        )
    given = [key for key in SIGNAL_FIELDS if entry.get(key) is not None]
    if given and size == 1:
        raise ParameterSpaceError(
            f"{where}: {', '.join(given)} describe a signal; only an output with size > 1 "
            f"may have them"
        )
    time = _parse_time(entry.get("time"), where)
    features = _parse_features(entry.get("features"), where)
    if features and time is None:
        raise ParameterSpaceError(
            f"{where}: features need the signal's time grid; give time: {{start: ..., end: "
            f"..., unit: ...}}"
        )
    examples_input = entry.get("examples_input")
    if examples_input is not None and (
        not isinstance(examples_input, str) or not examples_input.strip()
    ):
        raise ParameterSpaceError(
            f"{where}: examples_input must be the name of an input, got {examples_input!r}"
        )
    return Output(
        name, unit, description, physiological_range, size, time, features, examples_input
    )


#: The fields only a signal output may have.
SIGNAL_FIELDS: tuple[str, ...] = ("time", "features", "examples_input")

#: The keys of a signal output's ``time``.
TIME_FIELDS: tuple[str, ...] = ("start", "end", "unit")


def _parse_time(value: Any, where: str) -> SignalTime | None:
    if value is None:
        return None
    if not isinstance(value, dict):
        raise ParameterSpaceError(
            f"{where}: time must be a mapping {{start: ..., end: ..., unit: ...}}, got {value!r}"
        )
    missing = [key for key in TIME_FIELDS if value.get(key) is None]
    extra = sorted(str(key) for key in set(value) - set(TIME_FIELDS))
    if missing or extra:
        raise ParameterSpaceError(
            f"{where}: time needs exactly the keys {list(TIME_FIELDS)}; missing "
            f"{missing or 'none'}, unknown {extra or 'none'}"
        )
    bounds: dict[str, float | str] = {}
    for key in ("start", "end"):
        given = value[key]
        if isinstance(given, str):
            if not given.strip():
                raise ParameterSpaceError(f"{where}: time.{key} must not be empty")
            bounds[key] = given
        else:
            bounds[key] = _number(given, where, f"time.{key}")
    unit = value["unit"]
    if not isinstance(unit, str) or not unit.strip():
        raise ParameterSpaceError(f"{where}: time.unit must be a non-empty string ('s')")
    time = SignalTime(bounds["start"], bounds["end"], unit)
    if not any(isinstance(b, str) for b in bounds.values()):
        time.bounds({}, where)  # two numbers: start below end, checked now
    return time


def _parse_features(value: Any, where: str) -> dict[str, str]:
    if value is None:
        return {}
    if not isinstance(value, dict) or not value:
        raise ParameterSpaceError(
            f"{where}: features must be a non-empty mapping feature -> scalar output "
            f"(features are {', '.join(SIGNAL_FEATURES)}), got {value!r}"
        )
    unknown = sorted(str(key) for key in set(value) - set(SIGNAL_FEATURES))
    if unknown:
        raise ParameterSpaceError(
            f"{where}: unknown feature(s) {unknown}; allowed features are "
            f"{', '.join(SIGNAL_FEATURES)}"
        )
    for key, target in value.items():
        if not isinstance(target, str) or not target.strip():
            raise ParameterSpaceError(
                f"{where}: features.{key} must name a scalar output, got {target!r}"
            )
    return {key: value[key] for key in SIGNAL_FEATURES if key in value}


def _check_signal_names(space_outputs: tuple[Output, ...], input_names: list[str],
                        source: str) -> None:
    """Every feature of a signal names a scalar output of the file, and its examples
    input an input of the file."""
    scalars = [o.name for o in space_outputs if not o.is_signal]
    for k, output in enumerate(space_outputs):
        where = f"{source}: outputs[{k}] ({output.name})"
        for feature, target in output.features.items():
            if target not in scalars:
                raise ParameterSpaceError(
                    f"{where}: features.{feature} names {target!r}, which is no scalar "
                    f"output of this file; scalar outputs are {scalars}"
                )
        if output.examples_input is not None and output.examples_input not in input_names:
            raise ParameterSpaceError(
                f"{where}: examples_input names {output.examples_input!r}, which is no input "
                f"of this file; inputs are {input_names}"
            )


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
    _check_signal_names(outputs, [p.name for p in inputs], source)
    return ParameterSpace(
        name, str(data.get("title", name)), inputs, outputs, dict(options), source
    )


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
