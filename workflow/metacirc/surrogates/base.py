"""The interface every metamodel shares: fit, predict (with a standard deviation where the
method has one), save, and the time each took (:func:`~metacirc.surrogates.registry.load_surrogate`
reads a saved one back).

A surrogate is built from its model's inputs (names and bounds, physical units) and output
columns. Callers pass and receive physical units in ``pandas`` tables: scaling, transforms
and column order live inside. Every method sees its inputs through the one
:class:`~metacirc.surrogates.scaling.InputScaler` (bounds to [-1, 1]). Bad tables (a
missing or unknown column, a NaN, a row count that differs between inputs and outputs)
are rejected with the column named; inputs outside the bounds are predicted (the method
extrapolates) with an :class:`ExtrapolationWarning` naming them and how far out they are.

Saved files are byte-identical for identical fits: the spec (``surrogate.json``) and the
method's state hold no time or date; the fit time is in a file of its own
(``timing.json``).
"""

from __future__ import annotations

import json
import time
import warnings
from abc import ABC, abstractmethod
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np
import pandas as pd

from metacirc.io import atomic_path
from metacirc.surrogates.scaling import InputScaler

if TYPE_CHECKING:
    from metacirc.surrogates.calibration import SpreadCalibration

#: A batched prediction at physical inputs ``(B, d)``: mean and standard deviation, each
#: ``(B, m)`` in physical units (arrays, no tables).
BatchedPredictor = Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]]

SPEC_FILE = "surrogate.json"
#: the fit time of a saved surrogate (apart from the spec, which stays byte-identical)
TIMING_FILE = "timing.json"
#: inputs within this share of their range outside the bounds count as inside (rounding)
BOUNDS_TOLERANCE = 1e-9


class SurrogateInputError(ValueError):
    """A table handed to a surrogate does not fit it (columns, NaNs, lengths)."""


class ExtrapolationWarning(UserWarning):
    """Inputs handed to a surrogate lie outside its training bounds."""


@dataclass(frozen=True)
class InputBound:
    """One surrogate input: its name and sampling bounds ``[low, high]`` (physical unit)."""

    name: str
    low: float
    high: float


def as_bounds(inputs: Sequence[Any]) -> tuple[InputBound, ...]:
    """Input bounds from :class:`~metacirc.parameters.Parameter` objects or ``InputBound``."""
    return tuple(InputBound(str(p.name), float(p.low), float(p.high)) for p in inputs)


class Surrogate(ABC):
    """A metamodel from the inputs of a 0D model to some of its output columns.

    Subclasses implement :meth:`_fit`, :meth:`_predict`, :meth:`_save_state` and
    :meth:`_load_state` on float arrays in the column order of ``input_names`` and
    ``output_names``; this class checks tables, converts them and times the calls.
    Optional abilities are hooks with a default that says "not this method", which a
    method overrides where it has the ability: ``has_std`` (with :meth:`_predict_std`),
    :meth:`member_surrogates`, :meth:`spread_calibration`, :meth:`predict_raw_std`,
    :meth:`batched_predictor` and :meth:`numpy_predictor`; callers ask these, never
    probe attributes.
    ``settings`` are the method's own settings (already merged with its defaults);
    ``seed`` makes fitting deterministic; ``threads`` caps the threads the method uses.
    ``signal``: the outputs are the samples of one signal (an output of size > 1), which
    a method may scale together.
    """

    method: ClassVar[str]
    #: whether :meth:`predict_std` gives the method's own predictive standard deviation
    has_std: ClassVar[bool] = False

    def __init__(
        self,
        inputs: Sequence[Any],
        outputs: Sequence[str],
        settings: Mapping[str, Any] | None = None,
        seed: int = 0,
        threads: int = 1,
        *,
        signal: bool = False,
    ) -> None:
        self.inputs = as_bounds(inputs)
        self.signal = bool(signal)
        self.output_names = [str(o) for o in outputs]
        if not self.inputs:
            raise SurrogateInputError(f"{self.method}: a surrogate needs at least one input")
        if not self.output_names:
            raise SurrogateInputError(f"{self.method}: a surrogate needs at least one output")
        self.settings = dict(settings or {})
        self.seed = int(seed)
        self.threads = max(1, int(threads))
        self.fitted = False
        self.n_train = 0
        self.fit_seconds = float("nan")
        self.predict_seconds = float("nan")
        self.info: dict[str, Any] = {}  # what the fit chose (epochs, degree, kernel, ...)
        self.method_name = self.method  # the registered name (a preset such as nn_paper)
        #: the one input scaling of every method: bounds to [-1, 1]
        self.input_scaler = InputScaler(self.lower, self.upper)

    # ------------------------------------------------------------------ public interface
    @property
    def input_names(self) -> list[str]:
        return [p.name for p in self.inputs]

    @property
    def lower(self) -> np.ndarray:
        return np.array([p.low for p in self.inputs])

    @property
    def upper(self) -> np.ndarray:
        return np.array([p.high for p in self.inputs])

    def fit(self, X: pd.DataFrame, Y: pd.DataFrame) -> Surrogate:
        """Fit on inputs ``X`` and outputs ``Y`` (physical units, one row per sample)."""
        x = self._input_array(X)
        y = self._table_array(Y, self.output_names, "output")
        if len(y) != len(x):
            raise SurrogateInputError(
                f"{self.method}: {len(x)} input rows but {len(y)} output rows"
            )
        if len(x) < 2:
            raise SurrogateInputError(f"{self.method}: at least 2 training samples are needed")
        start = time.perf_counter()
        self._fit(x, y)
        self.fit_seconds = time.perf_counter() - start
        self.n_train = len(x)
        self.fitted = True
        return self

    def predict(self, X: pd.DataFrame) -> pd.DataFrame:
        """Predicted outputs (physical units), a table with the index of ``X``.

        Rows outside the training bounds are predicted too, with one
        :class:`ExtrapolationWarning` per call naming the inputs and how far out they lie.
        """
        x = self._ready_input(X)
        self._warn_outside_bounds(x)
        start = time.perf_counter()
        y = np.asarray(self._predict(x), dtype=float).reshape(len(x), len(self.output_names))
        self.predict_seconds = time.perf_counter() - start
        return pd.DataFrame(y, columns=self.output_names, index=X.index)

    def predict_std(self, X: pd.DataFrame) -> pd.DataFrame:
        """The method's predictive standard deviation of every output (physical units)."""
        if not self.has_std:
            raise NotImplementedError(f"{self.method}: this method has no predictive std")
        x = self._ready_input(X)
        std = np.asarray(self._predict_std(x), dtype=float).reshape(len(x), -1)
        return pd.DataFrame(std, columns=self.output_names, index=X.index)

    # ------------------------------------------------------------------ optional abilities
    def member_surrogates(self) -> list[Surrogate] | None:
        """The fitted member surrogates of an ensemble method, or ``None`` for a method
        that is one model."""
        return None

    def spread_calibration(self) -> SpreadCalibration | None:
        """The calibration of the method's own spread that the fit holds (an ensemble's
        split-conformal one on its held-out rows), or ``None`` where it keeps none."""
        return None

    def predict_raw_std(self, X: pd.DataFrame) -> pd.DataFrame:
        """The method's own standard deviation before any calibration it holds
        (physical units); by default :meth:`predict_std`."""
        return self.predict_std(X)

    def batched_predictor(self) -> BatchedPredictor | None:
        """Mean and (calibrated) standard deviation in one compiled call, for a caller
        that asks thousands of times (a sampler), or ``None`` where the method has none
        and the caller goes through :meth:`predict` and :meth:`predict_std`."""
        return None

    def numpy_predictor(self, dtype: type = np.float64) -> BatchedPredictor | None:
        """Mean and standard deviation in a NumPy forward pass computing in ``dtype``
        (float64 or float32; see :mod:`metacirc.surrogates.numpy_forward`), or ``None``
        where the method has none (or is not fitted): a plain ``nn`` gives its network's
        mean with a zero standard deviation, an ``nn_ensemble`` all members at once with
        their calibrated spread."""
        return None

    def save(self, directory: str | Path) -> None:
        """Write the fitted surrogate to ``directory`` (its spec file is written last)."""
        if not self.fitted:
            raise RuntimeError(f"{self.method}: fit the surrogate before saving it")
        directory = Path(directory)
        directory.mkdir(parents=True, exist_ok=True)
        self._save_state(directory)
        with atomic_path(directory / TIMING_FILE) as tmp:
            tmp.write_text(json.dumps({"fit_seconds": self.fit_seconds}, indent=2))
        spec = {
            "method": self.method_name,
            "inputs": [[p.name, p.low, p.high] for p in self.inputs],
            "outputs": self.output_names,
            "signal": self.signal,
            "settings": self.settings,
            "seed": self.seed,
            "n_train": self.n_train,
            "info": self.info,
        }
        with atomic_path(directory / SPEC_FILE) as tmp:
            tmp.write_text(json.dumps(spec, indent=2, sort_keys=True, default=_json_default))

    # ------------------------------------------------------------------ for subclasses
    @abstractmethod
    def _fit(self, x: np.ndarray, y: np.ndarray) -> None:
        """Fit on ``x`` (n, d) and ``y`` (n, m), physical units, finite."""

    @abstractmethod
    def _predict(self, x: np.ndarray) -> np.ndarray:
        """Predictions (n, m) in physical units for ``x`` (n, d)."""

    def _predict_std(self, x: np.ndarray) -> np.ndarray:
        raise NotImplementedError

    @abstractmethod
    def _save_state(self, directory: Path) -> None:
        """Write what :meth:`_load_state` needs to predict, under ``directory``."""

    @abstractmethod
    def _load_state(self, directory: Path) -> None:
        """Read back what :meth:`_save_state` wrote."""

    # ------------------------------------------------------------------ checks
    def _ready_input(self, X: pd.DataFrame) -> np.ndarray:
        if not self.fitted:
            raise RuntimeError(f"{self.method}: the surrogate has not been fitted")
        return self._input_array(X)

    def _input_array(self, X: pd.DataFrame) -> np.ndarray:
        return self._table_array(X, self.input_names, "input")

    def _warn_outside_bounds(self, x: np.ndarray) -> None:
        """One :class:`ExtrapolationWarning` for the rows of ``x`` outside the bounds."""
        width = self.upper - self.lower
        below = (self.lower - x) / width
        above = (x - self.upper) / width
        outside = (below > BOUNDS_TOLERANCE) | (above > BOUNDS_TOLERANCE)
        if not outside.any():
            return
        parts = []
        for k, bound in enumerate(self.inputs):
            low_rows = int((below[:, k] > BOUNDS_TOLERANCE).sum())
            high_rows = int((above[:, k] > BOUNDS_TOLERANCE).sum())
            if low_rows:
                parts.append(f"{bound.name} up to {100 * below[:, k].max():.3g} % of its range "
                             f"below its low bound {bound.low:g} ({low_rows} row(s))")
            if high_rows:
                parts.append(f"{bound.name} up to {100 * above[:, k].max():.3g} % of its range "
                             f"above its high bound {bound.high:g} ({high_rows} row(s))")
        warnings.warn(
            f"{self.method_name}: {int(outside.any(axis=1).sum())} of {len(x)} input row(s) "
            f"lie outside the training bounds, where the metamodel extrapolates: "
            + "; ".join(parts),
            ExtrapolationWarning,
            stacklevel=3,
        )

    def _table_array(self, table: pd.DataFrame, names: list[str], kind: str) -> np.ndarray:
        if not isinstance(table, pd.DataFrame):
            raise SurrogateInputError(
                f"{self.method}: {kind}s must be a pandas DataFrame with columns {names}"
            )
        missing = [c for c in names if c not in table.columns]
        if missing:
            raise SurrogateInputError(f"{self.method}: missing {kind} column(s) {missing}")
        unknown = [c for c in table.columns if c not in names]
        if unknown:
            raise SurrogateInputError(
                f"{self.method}: unknown {kind} column(s) {unknown}; {kind}s are {names}"
            )
        if len(table) == 0:
            raise SurrogateInputError(f"{self.method}: the {kind} table has no rows")
        try:
            values = table[names].to_numpy(dtype=float)
        except (TypeError, ValueError) as error:
            bad = [c for c in names if not pd.api.types.is_numeric_dtype(table[c])]
            raise SurrogateInputError(
                f"{self.method}: {kind} column(s) {bad} are not numeric"
            ) from error
        finite = np.isfinite(values)
        if not finite.all():
            column = names[int(np.flatnonzero(~finite.all(axis=0))[0])]
            rows = int((~finite).any(axis=1).sum())
            raise SurrogateInputError(
                f"{self.method}: {kind} column {column!r} holds NaN or infinite values "
                f"({rows} row(s) affected)"
            )
        return values


def _json_default(value: Any) -> Any:
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    raise TypeError(f"cannot store {type(value).__name__} in a surrogate spec")
