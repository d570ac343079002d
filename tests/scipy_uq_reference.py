"""The oracle of the UQ's 0D reference: each inverse problem by scipy's ``least_squares``.

What :func:`metacirc.stages.patient_uq.reference_least_squares` computed before it solved all
problems in one batch (:mod:`metacirc.analysis.batched_least_squares`): per problem, bounded
trust-region reflective least squares from the middle of the box, the Jacobian by forward
differences (step 1e-3 of each range, backward where a forward step would leave the box),
its runs simulated as one batch, 30 evaluations at most; a failed run's outputs are taken as
ten times the target (far from every measurement). Kept for the tests and the benchmark
(``benchmarks/bench_uq_reference.py``), not in the package.
"""

from __future__ import annotations

import time

import numpy as np
import pandas as pd
from metacirc.models.base import OK, Model
from scipy.optimize import least_squares


def scipy_reference(
    pre_model: Model,
    targets: pd.DataFrame,
    names: list[str],
    lower: np.ndarray,
    upper: np.ndarray,
    estimated: list[str],
    fixed: dict[str, float],
    scale: np.ndarray,
    max_evaluations: int = 30,
    x0: np.ndarray | None = None,
) -> tuple[pd.DataFrame, float]:
    """Solve each row of ``targets`` (measured outputs, their units) on ``pre_model``.

    ``names``, ``lower``, ``upper``: the model's sampled inputs and bounds; ``estimated``
    the inputs solved for, ``fixed`` the others' values; ``scale`` (one per target column,
    its units) divides the residuals; ``x0``: the start of the estimated inputs (the middle
    of the box by default). Returns the estimates with ``cost`` (½ ‖scaled residuals‖²),
    ``evaluations``, ``jacobians``, ``status`` (scipy's) and ``runs`` per problem, and the
    wall seconds per problem.
    """
    index = [names.index(n) for n in estimated]
    low, high = np.asarray(lower)[index], np.asarray(upper)[index]
    width = high - low
    measured = list(targets.columns)
    start_point = 0.5 * (low + high) if x0 is None else np.asarray(x0, dtype=float)

    def residuals(rows: np.ndarray, target: np.ndarray) -> np.ndarray:
        table = pd.DataFrame(rows, columns=estimated).assign(**fixed)
        simulated = pre_model.simulate(table)
        values = simulated[measured].to_numpy(copy=True)
        failed = (simulated["status"] != OK).to_numpy()
        values[failed] = target * 10.0
        return (values - target) / scale

    results = []
    start = time.perf_counter()
    for _, row in targets.iterrows():
        target = row.to_numpy(dtype=float)
        step = 1e-3 * width
        cache: dict[bytes, np.ndarray] = {}

        def fun(x: np.ndarray, target: np.ndarray = target,
                cache: dict[bytes, np.ndarray] = cache) -> np.ndarray:
            key = x.tobytes()
            if key not in cache:
                cache[key] = residuals(x[None, :], target)[0]
            return cache[key]

        def jac(x: np.ndarray, target: np.ndarray = target,
                step: np.ndarray = step) -> np.ndarray:
            signed = np.where(x + step <= high, step, -step)
            batch = np.vstack([x[None, :], x[None, :] + np.diag(signed)])
            values = residuals(batch, target)
            return ((values[1:] - values[0]) / signed[:, None]).T

        solution = least_squares(fun, start_point, jac=jac, bounds=(low, high), x_scale=width,
                                 max_nfev=max_evaluations)
        results.append({**dict(zip(estimated, solution.x, strict=True)),
                        "cost": float(solution.cost), "evaluations": int(solution.nfev),
                        "jacobians": int(solution.njev or 0), "status": int(solution.status),
                        "runs": int(solution.nfev) + int(solution.njev or 0) * (len(index) + 1)})
    seconds = (time.perf_counter() - start) / max(1, len(targets))
    return pd.DataFrame(results), seconds
