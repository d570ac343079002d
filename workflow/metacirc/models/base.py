"""The interface every 0D model shares: inputs in, outputs plus a status per sample out.

A model is built from its parameter space (``config/models/<model>.yaml``). Its
``simulate`` takes a table of inputs (one row per sample; inputs not given keep their
defaults) and returns a table of outputs with a ``status`` and a ``reason`` per sample.
A sample that fails (bad input, no periodic state, non-finite values, broken constraint)
is kept with its status and NaN outputs; it never fails the batch.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np
import pandas as pd

from metacirc.parameters import (
    Output,
    Parameter,
    ParameterSpace,
    ParameterSpaceError,
    full_inputs,
)

OK = "ok"
INVALID_INPUT = "invalid_input"
NOT_CONVERGED = "not_converged"
NON_FINITE = "non_finite"
CONSTRAINT_VIOLATED = "constraint_violated"
CALIBRATION_FAILED = "calibration_failed"
#: Still stiffer than the explicit step resolves at the model's step cap (its reason names
#: the fastest time constant and the step it would need).
TOO_STIFF = "too_stiff"
#: The model raised on the sample (a built-in model's bug, or a user model's callable or
#: program that failed on it); the reason says how.
SIMULATION_ERROR = "simulation_error"
#: A user model's program did not finish within its ``timeout_s``.
TIMEOUT = "timeout"
STATUSES = (OK, INVALID_INPUT, NOT_CONVERGED, NON_FINITE, CONSTRAINT_VIOLATED, CALIBRATION_FAILED,
            TOO_STIFF, SIMULATION_ERROR, TIMEOUT)


@dataclass
class SimulationResult:
    """Raw result of a model on a batch of valid samples.

    ``outputs`` maps each declared output name to an array of shape ``(B,)`` (scalar) or
    ``(B, size)`` (signal). ``extras`` holds further named ``(B,)`` columns a model keeps
    for its users (for instance pre-intervention values). ``status`` and ``reason`` are
    ``(B,)`` string arrays; outputs of a sample whose status is not ``ok`` are ignored.
    """

    outputs: dict[str, np.ndarray]
    status: np.ndarray
    reason: np.ndarray
    extras: dict[str, np.ndarray] = field(default_factory=dict)


def ok_status(n: int) -> tuple[np.ndarray, np.ndarray]:
    """Arrays of ``n`` ``ok`` statuses and empty reasons, to be filled in by a model."""
    return np.full(n, OK, dtype=object), np.full(n, "", dtype=object)


def require_numbers(space: ParameterSpace, table: Any, row_label: str = "row") -> None:
    """Check that each input column of ``table`` holds numbers (strings such as ``"1.5"``
    convert); a :class:`ParameterSpaceError` names the column, its first value that is not a
    number and that value's row (its index label, called ``row_label``)."""
    for column in table.keys():
        if column not in space.input_names:
            continue  # full_inputs names unknown columns
        try:
            np.asarray(table[column], dtype=float)
        except (TypeError, ValueError):
            for row, value in pd.Series(table[column]).items():
                try:
                    float(value)
                except (TypeError, ValueError):
                    raise ParameterSpaceError(
                        f"{space.name}: input column {column!r} holds {value!r} in "
                        f"{row_label} {row!r}, which is not a number"
                    ) from None
            raise


def invalid_input_reason(parameter: Parameter, value: float) -> str:
    """Why ``value`` of an input is rejected: not a number (NaN), or outside its bounds."""
    bounds = f"[{parameter.low}, {parameter.high}] {parameter.unit}"
    if np.isnan(value):
        return f"input {parameter.name}=nan is not a number; allowed are {bounds}"
    return f"input {parameter.name}={value!r} outside its bounds {bounds}"


class Model(ABC):
    """Base class of the 0D models. Subclasses implement :meth:`_simulate`.

    ``space``: the model's parameter space, its options settled (every key present, every
    value checked): :func:`metacirc.models.load_model` settles a built-in model's, the
    model reads them as they are."""

    name: ClassVar[str]
    variants: ClassVar[tuple[str, ...]] = ("default",)

    def __init__(self, space: ParameterSpace, variant: str | None = None) -> None:
        if space.name != self.name:
            raise ValueError(
                f"{space.source}: parameter space is for model {space.name!r}, not {self.name!r}"
            )
        variant = variant or self.variants[0]
        if variant not in self.variants:
            raise ValueError(
                f"model {self.name!r}: unknown variant {variant!r}; "
                f"allowed variants are {list(self.variants)}"
            )
        self.space = space
        self.variant = variant

    @property
    def inputs(self) -> tuple[Parameter, ...]:
        """All inputs of the model, sampled or not."""
        return self.space.inputs

    @property
    def sampled_inputs(self) -> tuple[Parameter, ...]:
        return self.space.sampled_inputs

    @property
    def outputs(self) -> tuple[Output, ...]:
        return self.space.outputs

    @property
    def options(self) -> dict:
        return self.space.options

    def simulate(self, inputs: pd.DataFrame) -> pd.DataFrame:
        """Simulate every row of ``inputs``; return outputs, ``status`` and ``reason``.

        Columns of ``inputs`` must be input names of the model (an unknown name is a
        ``ParameterSpaceError`` naming it). A row with a NaN or an out-of-bounds value gets
        status ``invalid_input`` and a reason naming the input, its value and its bounds; a
        value that is no number at all (a string such as ``"abc"``) is a
        ``ParameterSpaceError`` naming its column and row. The result has the index of
        ``inputs``.
        """
        values, status, reason = self.checked_inputs(inputs)
        n = len(status)
        valid = np.flatnonzero(status == OK)
        columns: dict[str, np.ndarray] = {c: np.full(n, np.nan) for c in self.space.output_columns}
        extra_columns: dict[str, np.ndarray] = {}
        if valid.size:
            result = self._simulate({k: v[valid] for k, v in values.items()})
            status[valid] = result.status
            reason[valid] = result.reason
            for o in self.outputs:
                block = np.asarray(result.outputs[o.name], dtype=float).reshape(valid.size, o.size)
                for k, column in enumerate(o.columns):
                    columns[column][valid] = block[:, k]
            for name, column_values in result.extras.items():
                extra_columns[name] = np.full(n, np.nan)
                extra_columns[name][valid] = column_values
        table = pd.DataFrame({**columns, **extra_columns}, index=inputs.index)
        output_block = table[self.space.output_columns].to_numpy()
        non_finite = (status == OK) & ~np.isfinite(output_block).all(axis=1)
        status[non_finite] = NON_FINITE
        reason[non_finite] = "an output is not finite"
        failed = status != OK
        table.loc[failed, self.space.output_columns] = np.nan
        table["status"] = status.astype(str)
        table["reason"] = reason.astype(str)
        return table

    def checked_inputs(
        self, inputs: pd.DataFrame
    ) -> tuple[dict[str, np.ndarray], np.ndarray, np.ndarray]:
        """Every input of ``inputs`` as a float array (defaults filled in) and a status and
        reason per row: ``invalid_input`` naming the first input that is NaN or outside its
        bounds, else ``ok``. A value that is no number at all is a ``ParameterSpaceError``
        naming its column and row (see :meth:`simulate`)."""
        require_numbers(self.space, inputs)
        values = full_inputs(self.space, inputs)
        status, reason = ok_status(len(next(iter(values.values()))))
        for p in self.inputs:
            v = values[p.name]
            bad = ~np.isfinite(v) | (v < p.low) | (v > p.high)
            for i in np.flatnonzero(bad & (status == OK)):
                status[i] = INVALID_INPUT
                reason[i] = invalid_input_reason(p, float(v[i]))
        return values, status, reason

    @abstractmethod
    def _simulate(self, values: dict[str, np.ndarray]) -> SimulationResult:
        """Simulate valid samples. ``values`` maps every input name to a ``(B,)`` array."""
