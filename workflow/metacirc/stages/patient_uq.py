"""Two-step UQ of the PAH patient (the paper's figs UQ_inputs and UQ_predictions).

1. Inverse UQ: the patient's measurements (Table patdata: aortic and PA diastolic, mean and
   systolic pressures, LV and RV stroke volumes) with independent uniform errors are
   sampled by a scrambled Sobol' sequence; every sample's inverse problem is solved through
   the NN of the pre-intervention model, all samples and starts in one batch. Inputs the
   pre-intervention model ignores (the shunt's geometry) are held fixed, the others are
   estimated.
2. Forward UQ: every estimated parameter set gets the shunt (``intervention``) and its
   post-intervention outputs are predicted by the post-intervention NN and simulated on the
   0D model itself; the 0D pre-intervention run at the same parameters gives the patient's
   predicted change.

A reference for the method itself: a subset of the inverse problems (``uq.reference_problems``,
or all of them) is also solved directly on the 0D model by bounded least squares from the
middle of the box, all problems together (every iteration's trial points and difference
Jacobians one batch of runs each on the batched solver), and its parameter distribution is
compared with the NN's.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd

from metacirc.analysis.batched_least_squares import batched_least_squares
from metacirc.analysis.inverse import InverseResult, solve_inverse
from metacirc.analysis.shunt import patient_change
from metacirc.analysis.uq import measurement_samples, running_moments, summary
from metacirc.models.base import OK, Model
from metacirc.surrogates.base import Surrogate

log = logging.getLogger(__name__)

@dataclass
class UqResult:
    measurements: pd.DataFrame
    estimates: pd.DataFrame
    moments: pd.DataFrame
    post_nn: pd.DataFrame
    post_0d: pd.DataFrame
    pre_0d: pd.DataFrame
    summary: pd.DataFrame
    comparison: pd.DataFrame
    inverse: InverseResult
    estimated_inputs: list[str]
    seconds: dict[str, float]


def check_uq_settings(uq: dict[str, Any], pre: Surrogate, post: Surrogate) -> None:
    """Measurements must be outputs of the pre-intervention NN, ``fixed_inputs`` inputs of
    it and ``intervention`` inputs of the post-intervention NN, inside their bounds.

    The same rules as :func:`metacirc.study.checks.uq_problems`, which checks the study
    before any job; here they hold the NNs actually loaded to them.
    """
    for name in uq["measurements"]:
        if name not in pre.output_names:
            raise ValueError(
                f"config field uq.measurements.{name}: not an output of the pre-intervention "
                f"NN; outputs are {pre.output_names}"
            )
    for field, nn, role in (("fixed_inputs", pre, "pre"), ("intervention", post, "post")):
        for name, value in uq[field].items():
            if name not in nn.input_names:
                raise ValueError(
                    f"config field uq.{field}.{name}: not an input of the {role}-intervention "
                    f"NN; its inputs are {nn.input_names}"
                )
            k = nn.input_names.index(name)
            if not nn.lower[k] <= value <= nn.upper[k]:
                raise ValueError(
                    f"config field uq.{field}.{name}: {value:g} is outside the input's "
                    f"bounds [{nn.lower[k]:g}, {nn.upper[k]:g}]"
                )


def patient_uq(
    pre_model: Model,
    post_model: Model,
    pre_nn: Surrogate,
    post_nn: Surrogate,
    pre_train: pd.DataFrame,
    uq: dict[str, Any],
    solver: dict[str, Any],
    seed: int,
) -> UqResult:
    """Both steps of the UQ; ``uq`` is the study's ``uq`` section, ``solver`` the
    keyword arguments of ``solve_inverse``."""
    check_uq_settings(uq, pre_nn, post_nn)
    samples = measurement_samples(
        {k: v["value"] for k, v in uq["measurements"].items()},
        {k: v["relative_error"] for k, v in uq["measurements"].items()},
        n=uq["samples"], seed=seed,
    )  # fmt: skip
    result, estimated_inputs = measurement_inverse(pre_nn, samples, pre_train, uq, solver, seed)
    log.info("inverse UQ: %d problems x %d starts in %.1f s (%d iterations)",
             len(samples), solver["starts"], result.seconds, result.iterations_run)
    estimates = pd.DataFrame(result.estimates, columns=pre_nn.input_names)
    moments = running_moments(estimates[estimated_inputs])
    post_inputs = estimates.assign(**uq["intervention"])
    start = time.perf_counter()
    post_nn_table = post_nn.predict(post_inputs[post_nn.input_names])
    seconds = {"inverse": result.seconds, "forward_nn": time.perf_counter() - start}
    start = time.perf_counter()
    post_0d = post_model.simulate(post_inputs)
    seconds["forward_0d"] = time.perf_counter() - start
    pre_0d = pre_model.simulate(estimates)
    outputs = post_nn.output_names
    ok = (post_0d["status"] == OK) & (pre_0d["status"] == OK)
    log.info("forward UQ: %d of %d 0D runs ok", int(ok.sum()), len(ok))
    table = pd.concat(
        [
            summary(estimates[estimated_inputs], "estimated inputs (NN)"),
            summary(post_nn_table[outputs], "post-intervention (NN)"),
            summary(post_0d.loc[ok, outputs], "post-intervention (0D)"),
            summary(pre_0d.loc[ok, outputs], "pre-intervention at the estimates (0D)"),
        ],
        ignore_index=True,
    )
    comparison = patient_change(pre_0d[ok], post_0d[ok], post_nn_table[ok.to_numpy()])
    return UqResult(samples, estimates, moments, post_nn_table, post_0d, pre_0d, table,
                    comparison, result, estimated_inputs, seconds)


def measurement_inverse(
    pre_nn: Surrogate,
    samples: pd.DataFrame,
    pre_train: pd.DataFrame,
    uq: dict[str, Any],
    solver: dict[str, Any],
    seed: int,
) -> tuple[InverseResult, list[str]]:
    """Every measurement sample's inverse problem through the pre-intervention NN, one batch.

    The misfit is on the measured outputs only (columns of ``samples``), each scaled by its
    training standard deviation; ``uq["fixed_inputs"]`` are held at their values, the other
    inputs estimated. Returns the solver's result and the names of the estimated inputs.
    """
    import tensorflow as tf  # here, not at the top: keeps TensorFlow out of import time

    names = pre_nn.input_names
    measured = list(samples.columns)
    columns = [pre_nn.output_names.index(k) for k in measured]
    full_forward = pre_nn.tensorflow_forward()

    def forward(inputs):
        return tf.gather(full_forward(inputs), columns, axis=1)

    estimate = np.array([n not in uq["fixed_inputs"] for n in names])
    fixed = np.array([uq["fixed_inputs"].get(n, p.low) for n, p in zip(names, pre_nn.inputs,
                                                                        strict=True)])
    scale = pre_train[measured].to_numpy().std(axis=0)
    result = solve_inverse(
        forward, samples.to_numpy(), pre_nn.lower, pre_nn.upper, scale,
        estimate=estimate, fixed_values=fixed, seed=seed, **solver,
    )  # fmt: skip
    return result, [n for n, e in zip(names, estimate, strict=True) if e]


#: Stopping tolerances of the 0D reference (relative cost reduction of an accepted step;
#: step length in range-scaled inputs). Near the patient's estimates the PA diastolic
#: pressure (a minimum over the beat's output grid) jitters by about 2e-4 of its standard
#: deviation between neighbouring inputs, which moves the cost by 1e-4 to 1e-3 of itself:
#: a smaller reduction is not progress.
REFERENCE_TOLERANCE = 1e-3
#: Runs of one call of the 0D model at most (a reference of all 2048 problems asks for
#: 2048 x 8 difference runs at once).
REFERENCE_CHUNK = 4096


@dataclass
class ZeroDReference:
    """The 0D reference of the inverse problems: ``estimates`` (one row per problem: the
    estimated inputs in their units, ``cost`` = ½ ‖scaled residuals‖², ``evaluations``,
    ``jacobians``, ``status`` as :mod:`metacirc.analysis.batched_least_squares` counts
    them, ``runs`` the 0D runs the problem asked for); ``seconds_per_problem`` (wall);
    ``runs_per_problem`` the 0D runs simulated per problem (a point several problems
    share, such as the start, once); ``calls`` batched calls of the model."""

    estimates: pd.DataFrame
    seconds_per_problem: float
    runs_per_problem: float
    calls: int


def reference_count(uq: dict[str, Any], problems: int) -> int:
    """How many of the ``problems`` inverse problems the 0D reference solves: all for
    ``uq.reference_problems: all``, else that number (the study checks keep it at most
    ``uq.samples``)."""
    wanted = uq["reference_problems"]
    return problems if wanted == "all" else min(int(wanted), problems)


def reference_least_squares(
    pre_model: Model,
    targets: pd.DataFrame,
    names: list[str],
    lower: np.ndarray,
    upper: np.ndarray,
    estimated: list[str],
    fixed: dict[str, float],
    scale: np.ndarray,
    max_evaluations: int = 30,
    tolerance: float = REFERENCE_TOLERANCE,
) -> ZeroDReference:
    """Solve every row of ``targets`` (the measured outputs, their units) on the 0D model
    itself, all rows together.

    ``names``, ``lower``, ``upper``: the pre-intervention inputs and bounds (their units);
    ``estimated`` are solved for, ``fixed`` hold their values; ``scale`` (one per target
    column, its units) divides the residuals. Bounded least squares
    (:func:`metacirc.analysis.batched_least_squares.batched_least_squares`) from the middle
    of the box: every iteration simulates the trial points of all unfinished problems, and
    then the difference Jacobians they need (step 1e-3 of each range), as one batch each;
    at most ``max_evaluations`` residual evaluations per problem, ``tolerance`` on the
    relative cost reduction and the step. A failed run is far from every measurement: its
    step is rejected.
    """
    index = [names.index(n) for n in estimated]
    measured = list(targets.columns)
    calls = 0

    def forward(points: np.ndarray) -> np.ndarray:
        nonlocal calls
        calls += 1
        outputs = np.empty((len(points), len(measured)))
        for first in range(0, len(points), REFERENCE_CHUNK):
            rows = points[first:first + REFERENCE_CHUNK]
            simulated = pre_model.simulate(pd.DataFrame(rows, columns=estimated).assign(**fixed))
            values = simulated[measured].to_numpy(dtype=float, copy=True)
            values[(simulated["status"] != OK).to_numpy()] = np.nan
            outputs[first:first + len(rows)] = values
        log.info("0D reference: call %d, %d runs, %.0f s so far", calls, len(points),
                 time.perf_counter() - start)
        return outputs

    start = time.perf_counter()
    solution = batched_least_squares(
        forward, targets.to_numpy(dtype=float), np.asarray(lower)[index],
        np.asarray(upper)[index], scale=np.asarray(scale, dtype=float),
        max_evaluations=max_evaluations, ftol=tolerance, xtol=tolerance,
    )  # fmt: skip
    seconds = time.perf_counter() - start
    problems = max(1, len(targets))
    estimates = pd.DataFrame(solution.x, columns=estimated).assign(
        cost=solution.cost, evaluations=solution.evaluations, jacobians=solution.jacobians,
        status=solution.status, runs=solution.runs)
    log.info("0D reference: %d problems in %.1f s, %d runs in %d calls (%.1f per problem)",
             len(targets), seconds, solution.simulated, solution.calls,
             solution.simulated / problems)
    return ZeroDReference(estimates, seconds / problems, solution.simulated / problems,
                          solution.calls)
