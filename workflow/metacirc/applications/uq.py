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

A reference for the method itself: a subset of the inverse problems is also solved directly
on the 0D model by bounded least squares (scipy ``least_squares``, its Jacobian by forward
differences evaluated as one batch of runs on the batched solver), from the middle of the
box, and its parameter distribution is compared with the NN's.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd
from scipy.optimize import least_squares

from metacirc.analysis.inverse import InverseResult, solve_inverse
from metacirc.analysis.uq import measurement_samples, running_moments, summary
from metacirc.models.base import OK, Model
from metacirc.surrogates.base import Surrogate

log = logging.getLogger(__name__)

#: What Pant et al. 2022 report for their patient after a 7.6 mm Potts shunt (aortic and
#: PA pressures then nearly equal): Qp:Qs, relative change of LV and RV output (%). A
#: comparison, not a target.
PANT_2022 = {"qp_qs_ratio": 0.72, "lv_output_change_percent": -16.0,
             "rv_output_change_percent": 18.0}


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

    The same rules as :func:`metacirc.study_checks.uq_problems`, which checks the study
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
    import tensorflow as tf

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


def patient_change(pre: pd.DataFrame, post_0d: pd.DataFrame, post_nn: pd.DataFrame) -> pd.DataFrame:
    """The predicted change with the shunt beside Pant et al. 2022: Qp:Qs and the change of
    LV and RV output (at unchanged heart rate, the change of stroke volume), median and
    5–95 % range over the UQ samples."""
    rows = []
    quantities = {
        "qp_qs_ratio": (post_0d["qp_qs_ratio"], post_nn["qp_qs_ratio"]),
        "lv_output_change_percent": (
            100 * (post_0d["lv_stroke_volume"].to_numpy() / pre["lv_stroke_volume"].to_numpy() - 1),
            100 * (post_nn["lv_stroke_volume"].to_numpy() / pre["lv_stroke_volume"].to_numpy() - 1),
        ),
        "rv_output_change_percent": (
            100 * (post_0d["rv_stroke_volume"].to_numpy() / pre["rv_stroke_volume"].to_numpy() - 1),
            100 * (post_nn["rv_stroke_volume"].to_numpy() / pre["rv_stroke_volume"].to_numpy() - 1),
        ),
    }
    for quantity, (zero_d, nn) in quantities.items():
        for source, values in (("0D", np.asarray(zero_d)), ("NN", np.asarray(nn))):
            rows.append({
                "quantity": quantity, "source": source,
                "median": float(np.median(values)),
                "q05": float(np.quantile(values, 0.05)),
                "q95": float(np.quantile(values, 0.95)),
                "pant_2022_7p6mm_shunt": PANT_2022[quantity],
            })  # fmt: skip
    return pd.DataFrame(rows)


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
) -> tuple[pd.DataFrame, float]:
    """Solve each row of ``targets`` (the measured outputs) on the 0D model itself.

    Bounded trust-region least squares from the middle of the box; the Jacobian by forward
    differences (step 1e-3 of each range), its runs simulated as one batch. Returns the
    estimates (with ``status``, ``cost``, ``evaluations``) and the seconds per problem.
    """
    index = [names.index(n) for n in estimated]
    width = upper[index] - lower[index]
    measured = list(targets.columns)

    def inputs_of(rows: np.ndarray) -> pd.DataFrame:
        table = pd.DataFrame(np.tile([fixed.get(n, np.nan) for n in names], (len(rows), 1)),
                             columns=names)
        table[estimated] = rows
        return table[[n for n in names if n in estimated or n in fixed]]

    def residuals(rows: np.ndarray, target: np.ndarray) -> np.ndarray:
        simulated = pre_model.simulate(inputs_of(rows))
        values = simulated[measured].to_numpy(copy=True)
        failed = (simulated["status"] != OK).to_numpy()
        values[failed] = target * 10.0  # a failed run is far from every measurement
        return (values - target) / scale

    results = []
    start = time.perf_counter()
    for _, row in targets.iterrows():
        target = row.to_numpy(dtype=float)
        step = 1e-3 * width
        cache: dict[bytes, np.ndarray] = {}

        def fun(x: np.ndarray, target=target, cache=cache) -> np.ndarray:
            key = x.tobytes()
            if key not in cache:
                cache[key] = residuals(x[None, :], target)[0]
            return cache[key]

        def jac(x: np.ndarray, target=target, step=step) -> np.ndarray:
            # forward differences, backward where a forward step would leave the box
            signed = np.where(x + step <= upper[index], step, -step)
            batch = np.vstack([x[None, :], x[None, :] + np.diag(signed)])
            values = residuals(batch, target)
            return ((values[1:] - values[0]) / signed[:, None]).T

        solution = least_squares(
            fun, 0.5 * (lower[index] + upper[index]), jac=jac,
            bounds=(lower[index], upper[index]), x_scale=width, max_nfev=max_evaluations,
        )  # fmt: skip
        results.append({**dict(zip(estimated, solution.x, strict=True)),
                        "cost": float(solution.cost), "evaluations": int(solution.nfev),
                        "jacobians": int(solution.njev or 0), "status": int(solution.status),
                        "runs": int(solution.nfev) + int(solution.njev or 0) * (len(index) + 1)})
    seconds = (time.perf_counter() - start) / max(1, len(targets))
    return pd.DataFrame(results), seconds
