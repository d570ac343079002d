"""The synthetic inverse check of a study entry (the paper's table error_inverse, fig
inverse), and the loop closed on the 0D model.

Test-set samples stand for measured patients: their simulated outputs (every scalar
output, or the whole signal for a signal model) are the targets; the inputs are estimated
through the full-size differentiable metamodel (a network with ``tensorflow_forward``: NN,
LSTM for a signal; a signal's outputs scaled as one) by
:func:`metacirc.analysis.inverse.solve_inverse`, all problems and starts in one batch. The
errors are reported per parameter as % of its range, and the 0D model is re-run at every
estimate: its output misfit to the targets says
whether the metamodel's answer holds on the real model.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd

from metacirc.analysis.inverse import (
    InverseResult,
    error_table,
    errors_percent_of_range,
    solve_inverse,
)
from metacirc.models.base import OK, Model
from metacirc.surrogates.base import Surrogate


@dataclass
class InverseCheck:
    """Estimates and references, the error table, the re-simulation and the solver result."""

    estimates: pd.DataFrame
    errors: pd.DataFrame
    resimulated: pd.DataFrame
    result: InverseResult
    reference: np.ndarray


def solver_settings(inverse: dict[str, Any]) -> dict[str, Any]:
    """The keyword arguments of ``solve_inverse`` from the study's ``inverse`` section."""
    return {
        key: inverse[key]
        for key in ("starts", "iterations", "learning_rate", "tolerance", "patience")
    }


def inverse_check(
    model: Model,
    surrogate: Surrogate,
    train: pd.DataFrame,
    test: pd.DataFrame,
    cases: int,
    solver: dict[str, Any],
    seed: int,
    estimated: Sequence[str] | None = None,
    fixed: Mapping[str, float] | None = None,
) -> InverseCheck:
    """Estimate the inputs of the first ``cases`` test samples from their outputs.

    ``estimated`` names the inputs estimated (default all of the surrogate's); the others
    are held at their ``fixed`` value (in the input's unit) where given, else at each test
    sample's own value. The error table lists the estimated inputs only.
    """
    names = surrogate.input_names
    outputs = surrogate.output_names
    chosen = test.iloc[: min(cases, len(test))].reset_index(drop=True)
    targets = chosen[outputs].to_numpy()
    scale = _output_scale(train[outputs].to_numpy(), signal=surrogate.signal)
    reference = chosen[names].to_numpy()
    estimated = names if estimated is None else [n for n in names if n in {*estimated}]
    mask = held = None
    if estimated != names:
        mask = np.array([n in estimated for n in names])
        held = reference.copy()
        for name, value in (fixed or {}).items():
            held[:, names.index(name)] = value
    result = solve_inverse(
        surrogate.tensorflow_forward(), targets, surrogate.lower, surrogate.upper, scale,
        seed=seed, estimate=mask, fixed_values=held, **solver,
    )  # fmt: skip
    errors = errors_percent_of_range(result.estimates, reference, surrogate.lower,
                                     surrogate.upper)
    spread = result.spread()
    estimates = pd.DataFrame({"sample_id": chosen["sample_id"],
                              "misfit": result.misfit.min(axis=1)})
    for k, name in enumerate(names):
        estimates[name] = result.estimates[:, k]
        estimates[f"{name}_reference"] = reference[:, k]
        estimates[f"{name}_error_percent"] = errors[:, k]
        estimates[f"{name}_spread"] = spread[:, k]
    resimulated = resimulate(model, result.estimates, names, chosen, outputs,
                             signal=surrogate.signal)
    columns = [names.index(n) for n in estimated]
    table = error_table(errors[:, columns], estimated)
    return InverseCheck(estimates, table, resimulated, result, reference)


def _output_scale(train_outputs: np.ndarray, signal: bool) -> np.ndarray:
    """The training standard deviation of each output (one common value for a signal,
    whose early samples are constant)."""
    if signal:
        return np.full(train_outputs.shape[1], float(np.std(train_outputs)))
    scale = train_outputs.std(axis=0)
    return np.where(scale > 0, scale, 1.0)


def resimulate(
    model: Model, estimates: np.ndarray, names: list[str], targets: pd.DataFrame,
    outputs: list[str], signal: bool = False,
) -> pd.DataFrame:
    """Run the 0D model at every estimate; the relative misfit of each output to its target
    (for a signal, ``outputs`` being its columns: the relative L2 misfit of the whole
    signal) and the run's status."""
    simulated = model.simulate(pd.DataFrame(estimates, columns=names))
    table = pd.DataFrame({"sample_id": targets["sample_id"].to_numpy(),
                          "status": simulated["status"].to_numpy()})
    observed = targets[outputs].to_numpy()
    values = simulated[outputs].to_numpy()
    if signal:
        norm = np.linalg.norm(observed, axis=1)
        table["signal_rel_l2_misfit"] = np.linalg.norm(values - observed, axis=1) / norm
    else:
        for k, output in enumerate(outputs):
            table[f"{output}_rel_misfit"] = (values[:, k] - observed[:, k]) / np.abs(
                observed[:, k]
            )
    table["ok"] = table["status"] == OK
    return table
