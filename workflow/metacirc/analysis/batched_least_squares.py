"""Bounded nonlinear least squares for many problems at once, on one batched forward map.

Problem ``p`` seeks the point ``x`` of the box ``[lower, upper]`` that minimises

    cost_p(x) = ½ ‖(F(x) − y_p) / scale‖²,

where ``F`` is a forward map shared by all problems (a 0D model: inputs in, outputs out) and
``y_p`` the problem's target (measured outputs). The problems differ in their targets
only, so one iteration of all of them is one call of ``F`` on the stacked points of every
unfinished problem: a batched, compiled solver runs ``B`` points in one call for far less
than ``B`` calls. Points that coincide (every problem starting from the middle of the box)
are simulated once.

Method: Levenberg–Marquardt in unit-box variables ``u = (x − lower)/(upper − lower)`` (the
range as the variable scale, as scipy's ``x_scale``), each step projected onto the box with
the variables held whose bound the gradient pushes against; Nielsen's damping update. The
Jacobian: forward differences (step ``jacobian_step`` of each range, backward where a
forward step would leave the box), then Broyden rank-one updates from the steps taken,
refreshed by differences when a step on an updated Jacobian fails. A run that fails
(non-finite outputs) is far from every target: its step is rejected; a Jacobian column
whose run failed is taken on the other side, or left out of that step if both fail.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

#: ``status`` of a problem whose start point failed (no finite residual there).
START_FAILED = -1
#: ``status``: the problem used its ``max_evaluations`` residual evaluations.
MAX_EVALUATIONS = 0
#: ``status``: the projected gradient fell below ``gtol``.
GTOL = 1
#: ``status``: an accepted step reduced the cost by less than ``ftol`` (relative).
FTOL = 2
#: ``status``: the step fell below ``xtol`` (in unit-box variables), or the damping grew so
#: large that no step was left.
XTOL = 3
#: Damping beyond which a problem counts as converged (no step of any length helps).
_MAX_DAMPING = 1e14


@dataclass
class BatchedLeastSquaresResult:
    """Solutions of ``P`` problems with ``d`` unknowns and ``m`` residuals.

    ``x`` (P, d): the solutions, in the units of ``lower``/``upper``; ``cost`` (P,): ½ the
    squared norm of the scaled residuals ``residuals`` (P, m) there (``inf`` where the start
    failed); ``status`` (P,): :data:`START_FAILED`, :data:`MAX_EVALUATIONS`, :data:`GTOL`,
    :data:`FTOL` or :data:`XTOL`; ``evaluations`` (P,): residual evaluations (the start
    included, as scipy's ``nfev``); ``jacobians`` (P,): Jacobians by differences;
    ``runs`` (P,): points of ``F`` each problem asked for (shared points counted in every
    problem that asked); ``simulated``: points of ``F`` actually run (coinciding points
    once), ``calls``: calls of ``F``; ``iterations``: iterations of the batch.
    """

    x: np.ndarray
    cost: np.ndarray
    residuals: np.ndarray
    status: np.ndarray
    evaluations: np.ndarray
    jacobians: np.ndarray
    runs: np.ndarray
    simulated: int
    calls: int
    iterations: int


def batched_least_squares(
    forward: Callable[[np.ndarray], np.ndarray],
    targets: np.ndarray,
    lower: np.ndarray,
    upper: np.ndarray,
    x0: np.ndarray | None = None,
    scale: np.ndarray | None = None,
    max_evaluations: int = 30,
    jacobian_step: float = 1e-3,
    broyden: bool = True,
    ftol: float = 1e-8,
    xtol: float = 1e-8,
    gtol: float = 1e-8,
    damping: float = 1e-3,
) -> BatchedLeastSquaresResult:
    """Minimise ``½ ‖(forward(x) − targets[p]) / scale‖²`` over the box, every ``p`` at once.

    ``forward`` maps points (B, d), in the units of ``lower``/``upper``, to outputs (B, m)
    in the units of ``targets`` (P, m); a row with a non-finite value is a failed run.
    ``x0``: the start, (d,) for all problems or (P, d) (clipped to the box; the middle of
    the box by default). ``scale`` (m,): the residuals' scale, in the targets' units (1 by
    default). ``max_evaluations``: residual evaluations per problem, the start included
    (Jacobian runs not counted, as scipy's ``max_nfev``). ``jacobian_step``: the difference
    step, a fraction of each range. ``broyden``: update the Jacobian from the steps taken
    (``False``: differences at every accepted point). ``ftol``: relative cost reduction,
    ``xtol``: step length in unit-box variables relative to ``xtol + ‖u‖``, ``gtol``: the
    projected gradient's largest component (in unit-box variables), each a stopping
    tolerance. ``damping``: the first Levenberg–Marquardt damping, relative to the largest
    diagonal entry of ``JᵀJ``.
    """
    targets = np.atleast_2d(np.asarray(targets, dtype=float))
    lower = np.asarray(lower, dtype=float)
    upper = np.asarray(upper, dtype=float)
    P, m = targets.shape
    d = lower.size
    if upper.shape != lower.shape or lower.ndim != 1 or d == 0:
        raise ValueError(f"batched_least_squares: lower and upper must be (d,) arrays of one "
                         f"shape, got {lower.shape} and {upper.shape}")
    if not (upper > lower).all():
        raise ValueError("batched_least_squares: every upper bound must exceed its lower bound")
    if max_evaluations < 1:
        raise ValueError(f"batched_least_squares: max_evaluations must be >= 1, got "
                         f"{max_evaluations}")
    if not 0.0 < jacobian_step < 0.5:
        raise ValueError(f"batched_least_squares: jacobian_step must be in (0, 0.5), got "
                         f"{jacobian_step}")
    scale = np.ones(m) if scale is None else np.asarray(scale, dtype=float)
    if scale.shape != (m,) or not (scale > 0).all():
        raise ValueError(f"batched_least_squares: scale must hold {m} positive values")
    width = upper - lower
    if x0 is None:
        u = np.full((P, d), 0.5)
    else:
        start = np.broadcast_to(np.asarray(x0, dtype=float), (P, d))
        u = np.clip((start - lower) / width, 0.0, 1.0)
    counter = _Counter(forward, lower, width)

    outputs = counter(u)
    r = (outputs - targets) / scale
    cost = _cost(r)
    evaluations = np.ones(P, dtype=int)
    runs = np.ones(P, dtype=int)
    jacobians = np.zeros(P, dtype=int)
    status = np.full(P, MAX_EVALUATIONS)
    status[~np.isfinite(cost)] = START_FAILED
    active = status != START_FAILED
    J = np.zeros((P, m, d))
    todo = np.flatnonzero(active)
    J[todo], extra = _difference_jacobian(counter, u[todo], outputs[todo], scale, jacobian_step)
    jacobians[todo] += 1
    runs[todo] += extra
    fresh = np.ones(P, dtype=bool)  # J is a difference Jacobian at u, not an update
    mu = np.zeros(P)
    nu = np.full(P, 2.0)
    first = active.copy()
    iterations = 0
    active &= evaluations < max_evaluations
    while active.any():
        iterations += 1
        k = np.flatnonzero(active)
        g = np.einsum("kmd,km->kd", J[k], r[k])
        A = np.einsum("kmd,kme->kde", J[k], J[k])
        new = first[k]
        mu[k[new]] = damping * np.maximum(A[new].diagonal(axis1=1, axis2=2).max(axis=1), 1e-300)
        first[k] = False
        held = ((u[k] <= 0.0) & (g > 0.0)) | ((u[k] >= 1.0) & (g < 0.0))
        flat = np.abs(np.where(held, 0.0, g)).max(axis=1) < gtol
        # a test passed on an updated Jacobian is checked again on differences
        status[k[flat & fresh[k]]] = GTOL
        refresh = [k[flat & ~fresh[k]]]
        step_taken = ~flat
        k, g, A, held = k[step_taken], g[step_taken], A[step_taken], held[step_taken]
        if k.size:
            used_fresh = fresh[k]
            step = _damped_step(A, g, mu[k], held)
            trial = np.clip(u[k] + step, 0.0, 1.0)
            s = trial - u[k]
            predicted = -(np.einsum("kd,kd->k", g, s) + 0.5 * np.einsum("kd,kde,ke->k", s, A, s))
            trial_outputs = counter(trial)
            trial_r = (trial_outputs - targets[k]) / scale
            trial_cost = _cost(trial_r)
            evaluations[k] += 1
            runs[k] += 1
            reduction = cost[k] - trial_cost
            with np.errstate(invalid="ignore", divide="ignore"):
                rho = np.where(predicted > 0, reduction / predicted, -1.0)
            accept = np.isfinite(trial_cost) & (reduction > 0) & (rho > 1e-4)
            small = np.linalg.norm(s, axis=1) < xtol * (xtol + np.linalg.norm(u[k], axis=1))

            a, sa = k[accept], s[accept]
            relative = reduction[accept] / np.maximum(cost[a], np.finfo(float).tiny)
            mu[a] *= np.maximum(1.0 / 3.0, 1.0 - (2.0 * rho[accept] - 1.0) ** 3)
            nu[a] = 2.0
            change = trial_r[accept] - r[a] - np.einsum("kmd,kd->km", J[a], sa)
            J[a] += np.einsum("km,kd->kmd", change, sa) / np.maximum(
                np.einsum("kd,kd->k", sa, sa), np.finfo(float).tiny)[:, None, None]
            fresh[a] = False
            u[a], r[a], cost[a] = trial[accept], trial_r[accept], trial_cost[accept]
            outputs[a] = trial_outputs[accept]
            stop = np.where(relative < ftol, FTOL, np.where(small[accept], XTOL, MAX_EVALUATIONS))
            trusted = used_fresh[accept]
            status[a[trusted]] = stop[trusted]
            again = (stop != MAX_EVALUATIONS) & ~trusted
            refresh.append(a if not broyden else a[again])

            r_k, r_fresh, r_small = k[~accept], used_fresh[~accept], small[~accept]
            refresh.append(r_k[~r_fresh])  # retry on differences before damping more
            damped = r_k[r_fresh]
            mu[damped] *= nu[damped]
            nu[damped] *= 2.0
            status[damped[r_small[r_fresh] | (mu[damped] > _MAX_DAMPING)]] = XTOL
        active &= (status == MAX_EVALUATIONS) & (evaluations < max_evaluations)
        todo = np.concatenate(refresh)
        todo = todo[active[todo]]
        if todo.size:
            J[todo], extra = _difference_jacobian(counter, u[todo], outputs[todo], scale,
                                                  jacobian_step)
            jacobians[todo] += 1
            runs[todo] += extra
            fresh[todo] = True
    return BatchedLeastSquaresResult(
        x=lower + width * u, cost=cost, residuals=r, status=status, evaluations=evaluations,
        jacobians=jacobians, runs=runs, simulated=counter.simulated, calls=counter.calls,
        iterations=iterations,
    )


class _Counter:
    """Calls ``forward`` on unit-box points, each distinct point once; counts runs and calls."""

    def __init__(self, forward: Callable[[np.ndarray], np.ndarray], lower: np.ndarray,
                 width: np.ndarray) -> None:
        self.forward, self.lower, self.width = forward, lower, width
        self.simulated = 0
        self.calls = 0

    def __call__(self, u: np.ndarray) -> np.ndarray:
        """Outputs (B, m) at unit-box points ``u`` (B, d); a failed run's row is NaN."""
        unique, inverse = np.unique(u, axis=0, return_inverse=True)
        values = np.asarray(self.forward(self.lower + self.width * unique), dtype=float)
        if values.ndim != 2 or values.shape[0] != unique.shape[0]:
            raise ValueError(f"batched_least_squares: forward returned shape {values.shape} "
                             f"for {unique.shape[0]} points; it must return (points, outputs)")
        self.simulated += unique.shape[0]
        self.calls += 1
        values = values[inverse.reshape(-1)]
        values[~np.isfinite(values).all(axis=1)] = np.nan
        return values


def _cost(r: np.ndarray) -> np.ndarray:
    """½ ‖r‖² per row; ``inf`` where a residual is not finite (a failed run)."""
    cost = 0.5 * np.einsum("km,km->k", r, r)
    cost[~np.isfinite(cost)] = np.inf
    return cost


def _damped_step(A: np.ndarray, g: np.ndarray, mu: np.ndarray, held: np.ndarray) -> np.ndarray:
    """Solve ``(A + mu I) δ = −g`` on the free variables (``held`` ones get ``δ = 0``)."""
    free = ~held
    mask = free[:, :, None] & free[:, None, :]
    system = np.where(mask, A, 0.0)
    d = A.shape[1]
    eye = np.eye(d, dtype=bool)[None]
    system = system + np.where(eye, np.where(free, mu[:, None], 1.0)[:, None, :], 0.0)
    rhs = np.where(free, -g, 0.0)
    return np.linalg.solve(system, rhs[:, :, None])[:, :, 0]


def _difference_jacobian(
    counter: _Counter, u: np.ndarray, outputs: np.ndarray, scale: np.ndarray, step: float
) -> tuple[np.ndarray, np.ndarray]:
    """Jacobians (k, m, d) of the scaled residuals at unit-box points ``u`` (k, d) whose
    outputs are ``outputs`` (k, m), by one-sided differences of ``step``; and the runs each
    point asked for (d, plus one per column taken again on the other side)."""
    k, d = u.shape
    if k == 0:
        return np.zeros((0, outputs.shape[1], d)), np.zeros(0, dtype=int)
    signed = np.where(u + step <= 1.0, step, -step)
    points = (u[:, None, :] + signed[:, :, None] * np.eye(d)[None]).reshape(k * d, d)
    shifted = counter(points).reshape(k, d, -1)
    runs = np.full(k, d)
    failed = ~np.isfinite(shifted).all(axis=2)
    if failed.any():
        rows, columns = np.nonzero(failed)
        signed[rows, columns] *= -1.0
        other = u[rows].copy()
        other[np.arange(rows.size), columns] += signed[rows, columns]
        inside = (other[np.arange(rows.size), columns] >= 0.0) & (
            other[np.arange(rows.size), columns] <= 1.0)
        if inside.any():
            shifted[rows[inside], columns[inside]] = counter(other[inside])
            np.add.at(runs, rows[inside], 1)
    jacobian = (shifted - outputs[:, None, :]) / signed[:, :, None] / scale
    jacobian = np.where(np.isfinite(jacobian), jacobian, 0.0)  # both sides failed: left out
    return np.transpose(jacobian, (0, 2, 1)), runs
