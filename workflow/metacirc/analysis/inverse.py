"""Parameter estimation through a differentiable emulator: many problems, many starts, one batch.

Given measured outputs ``Ȳ`` (one row per problem), the inputs are estimated by minimising
the misfit

    J(X) = mean over outputs k of ((Ŷ_k(X) − Ȳ_k) / s_k)²

where ``s_k`` is the standard deviation of output ``k`` in training (so every output weighs
alike whatever its unit). Every estimated input is kept inside its bounds by the paper's
map ``X = X1 + (X2 − X1)·S(ψ)`` (``S`` the logistic sigmoid) and ``ψ`` is minimised by Adam
(Kingma & Ba; β1 = 0.9, β2 = 0.999, ε = 1e-7, the Keras defaults), starting from
``ψ ~ normal(0, 1)`` (seeded). Inputs not estimated are held at fixed values.

All problems and all starts descend together: ``ψ`` is one ``(P·S, d_est)`` variable (row
``p·S + s`` is start ``s`` of problem ``p``), the loss is the sum of the per-row misfits, so
each row gets the gradient of its own misfit (the forward map acts row by row and Adam
coordinate by coordinate: rows never mix). Iterations run in compiled chunks of
``record_every`` steps.

Stopping rule: after each chunk, the best misfit of each problem (over its starts and all
iterations so far) is compared with its value ``patience`` or more iterations earlier; when
the relative decrease is below ``tolerance`` for every problem, the descent stops, else it
stops at ``iterations``. A problem that has converged keeps iterating with the others (its
best misfit and estimate can only improve). Each start's estimate is the iterate with the
lowest misfit it reached (its starting point where no iterate had a finite misfit, so an
estimate always lies inside the bounds), and each problem's estimate is its best start.

A problem whose best misfit is not finite, or above ``misfit_limit`` (default 1: the outputs
miss their targets by more than one training standard deviation, root mean square), has not
been reached: a target outside what the emulator can produce ends with its inputs pressed
against their bounds and a large misfit. :attr:`InverseResult.reached` is ``False`` for it,
:attr:`InverseResult.at_bound` marks the estimated inputs within :data:`AT_BOUND` of a
bound, and :func:`solve_inverse` warns (:class:`UnreachedTargetWarning`) naming the problems.
"""

from __future__ import annotations

import os
import time
import warnings
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
import pandas as pd

os.environ.setdefault("TF_CPP_MIN_LOG_LEVEL", "2")
import tensorflow as tf

#: Adam's constants (the Keras defaults).
ADAM_BETA_1 = 0.9
ADAM_BETA_2 = 0.999
ADAM_EPSILON = 1e-7

#: The misfit (dimensionless, in training variances of the outputs) above which a problem
#: counts as not reached.
MISFIT_LIMIT = 1.0
#: An estimate within this fraction of its input's range from a bound counts as at the bound.
AT_BOUND = 0.01

#: Columns of :func:`error_table`, in order.
ERROR_COLUMNS = ("parameter", "mean_abs_error_percent", "max_abs_error_percent",
                 "mean_error_percent", "problems")

#: A differentiable map from physical inputs ``(batch, d)`` to physical outputs ``(batch, m)``.
Forward = Callable[[tf.Tensor], tf.Tensor]


class UnreachedTargetWarning(UserWarning):
    """Some problems' best misfit is not finite or above the limit: their targets were not
    reached (see :attr:`InverseResult.reached`)."""


@dataclass
class InverseResult:
    """Estimated inputs of ``P`` problems from ``S`` starts each (physical units).

    ``estimates`` ``(P, d)``: the best start of each problem; ``start_estimates``
    ``(P, S, d)``: each start's best iterate; ``misfit`` ``(P, S)``: each start's lowest
    misfit (dimensionless, in units of the training variance of the outputs);
    ``best_start`` ``(P,)``; ``iterations_run``; ``converged``: whether the stopping rule
    (not the iteration cap) ended the descent; ``seconds``: wall time of the descent
    (compilation included); ``history`` ``(H, S, d)``: the current iterate of every start of
    problem ``history_case``, recorded at ``history_iterations`` ``(H,)``; ``lower``,
    ``upper`` ``(d,)``: the bounds; ``estimated`` ``(d,)``: the mask of estimated inputs;
    ``reached`` ``(P,)``: whether the problem's best misfit is finite and at most the
    ``misfit_limit`` of :func:`solve_inverse`; ``at_bound`` ``(P, d)``: whether the
    estimate of an estimated input lies within :data:`AT_BOUND` of its range from a bound.
    """

    estimates: np.ndarray
    start_estimates: np.ndarray
    misfit: np.ndarray
    best_start: np.ndarray
    iterations_run: int
    converged: bool
    seconds: float
    history: np.ndarray
    history_iterations: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    estimated: np.ndarray
    reached: np.ndarray
    at_bound: np.ndarray

    def spread(self, factor: float = 2.0, floor: float = 1e-6) -> np.ndarray:
        """Per-parameter spread ``(P, d)`` across the starts that fit about as well as the best.

        A start counts when its misfit is at most ``factor·best + floor`` (``floor`` lets
        several near-exact fits count together). The spread is ``max − min`` of its estimates
        over those starts, as a fraction of the parameter's range: a parameter the outputs
        do not pin down shows a large spread; a fixed parameter has spread 0.
        """
        best = self.misfit.min(axis=1, keepdims=True)
        accepted = self.misfit <= factor * best + floor
        values = np.where(accepted[:, :, None], self.start_estimates, np.nan)
        width = np.nanmax(values, axis=1) - np.nanmin(values, axis=1)
        return width / (self.upper - self.lower)


def solve_inverse(
    forward: Forward,
    targets: np.ndarray,
    lower: Sequence[float] | np.ndarray,
    upper: Sequence[float] | np.ndarray,
    output_scale: Sequence[float] | np.ndarray,
    *,
    starts: int = 4,
    iterations: int = 2000,
    learning_rate: float = 0.05,
    tolerance: float = 1e-7,
    patience: int = 50,
    seed: int = 0,
    estimate: Sequence[bool] | np.ndarray | None = None,
    fixed_values: Sequence[float] | np.ndarray | None = None,
    history_case: int = 0,
    record_every: int = 10,
    dtype: tf.DType = tf.float32,
    misfit_limit: float = MISFIT_LIMIT,
) -> InverseResult:
    """Estimate the inputs of every row of ``targets`` by batched Adam through ``forward``.

    ``forward``: differentiable map of a ``(batch, d)`` tensor of physical inputs (columns in
    the order of ``lower``) to ``(batch, m)`` physical outputs. ``targets`` ``(P, m)``:
    measured outputs, one problem per row. ``lower``, ``upper`` ``(d,)``: bounds.
    ``output_scale`` ``(m,)``: the training standard deviation of each output (positive).
    ``estimate`` ``(d,)`` booleans (default all) picks the estimated inputs; the others are
    held at ``fixed_values`` (``(d,)`` or ``(P, d)``, inside the bounds; required when an
    input is not estimated). ``starts`` random starts per problem; ``seed`` fixes them.
    The descent and its stopping rule are described in the module docstring. Problems whose
    best misfit is not finite or above ``misfit_limit`` are flagged (``reached``) and named
    in an :class:`UnreachedTargetWarning`.
    """
    lower_v, upper_v = _bounds(lower, upper)
    d = lower_v.size
    targets_v = np.asarray(targets, dtype=float)
    if targets_v.ndim == 1:
        targets_v = targets_v[None, :]
    if targets_v.ndim != 2 or targets_v.shape[0] == 0:
        raise ValueError(f"targets must have shape (P, m) with P >= 1, got {targets_v.shape}")
    if not np.isfinite(targets_v).all():
        raise ValueError("targets must be finite")
    P, m = targets_v.shape
    scale = np.asarray(output_scale, dtype=float).reshape(-1)
    if scale.shape != (m,) or not (np.isfinite(scale).all() and (scale > 0).all()):
        raise ValueError(f"output_scale must hold {m} positive finite values (one per output), "
                         f"got {scale.tolist()}")
    mask = _estimate_mask(estimate, d)
    fixed = _fixed_values(fixed_values, mask, lower_v, upper_v, P)
    for name, value, low in (("starts", starts, 1), ("iterations", iterations, 1),
                             ("patience", patience, 1), ("record_every", record_every, 1)):
        if int(value) < low:
            raise ValueError(f"{name} must be >= {low}, got {value}")
    if not 0 <= history_case < P:
        raise ValueError(f"history_case must be in [0, {P - 1}], got {history_case}")
    if not learning_rate > 0:
        raise ValueError(f"learning_rate must be positive, got {learning_rate}")
    if not misfit_limit > 0:
        raise ValueError(f"misfit_limit must be positive, got {misfit_limit}")

    S = int(starts)
    rows = P * S
    d_est = int(mask.sum())
    psi0 = np.random.default_rng(seed).normal(0.0, 1.0, size=(rows, d_est))
    descent = _Descent(forward, np.repeat(targets_v, S, axis=0), scale, lower_v, upper_v, mask,
                       np.repeat(fixed, S, axis=0), psi0, learning_rate, dtype)

    history_rows = slice(history_case * S, (history_case + 1) * S)
    history = [descent.current_x()[history_rows]]
    history_iterations = [0]
    # (iteration, best misfit per problem); the first is the latest >= patience iterations back
    checkpoints = deque([(0, np.full(P, np.inf))])
    converged = False
    done = 0
    started = time.perf_counter()
    while done < iterations:
        chunk = min(int(record_every), iterations - done)
        x_now = descent.run(chunk)
        done += chunk
        history.append(x_now[history_rows])
        history_iterations.append(done)
        problem_best = descent.best_misfit().reshape(P, S).min(axis=1)
        checkpoints.append((done, problem_best))
        while checkpoints[1][0] <= done - patience:
            checkpoints.popleft()
        back, before = checkpoints[0]
        if back <= done - patience and _stalled(before, problem_best, tolerance):
            converged = True
            break
    descent.evaluate_current()
    seconds = time.perf_counter() - started

    misfit = descent.best_misfit().reshape(P, S)
    start_estimates = descent.best_x().reshape(P, S, d)
    best_start = np.argmin(misfit, axis=1)
    estimates = start_estimates[np.arange(P), best_start]
    problem_misfit = misfit[np.arange(P), best_start]
    reached = np.isfinite(problem_misfit) & (problem_misfit <= misfit_limit)
    margin = AT_BOUND * (upper_v - lower_v)
    at_bound = mask & ((estimates <= lower_v + margin) | (estimates >= upper_v - margin))
    if not reached.all():
        _warn_unreached(problem_misfit, reached, at_bound, misfit_limit)
    return InverseResult(
        estimates=estimates,
        start_estimates=start_estimates,
        misfit=misfit,
        best_start=best_start,
        iterations_run=done,
        converged=converged,
        seconds=seconds,
        history=np.stack(history),
        history_iterations=np.asarray(history_iterations),
        lower=lower_v,
        upper=upper_v,
        estimated=mask,
        reached=reached,
        at_bound=at_bound,
    )


def _warn_unreached(misfit: np.ndarray, reached: np.ndarray, at_bound: np.ndarray,
                    limit: float) -> None:
    """Warn about the problems not reached: their indices, best misfits and inputs at a bound."""
    missed = np.flatnonzero(~reached)
    listed = ", ".join(
        f"{p} (misfit {misfit[p]:.3g}, {int(at_bound[p].sum())} inputs at a bound)"
        for p in missed[:10]
    )
    more = f" and {missed.size - 10} more" if missed.size > 10 else ""
    warnings.warn(
        f"{missed.size} of {reached.size} inverse problems did not reach their targets (best "
        f"misfit not finite or above {limit:g} training variances): problems {listed}{more}; "
        "their targets may lie outside what the emulator can produce",
        UnreachedTargetWarning,
        stacklevel=3,
    )


def errors_percent_of_range(
    estimates: np.ndarray, reference: np.ndarray, lower: np.ndarray, upper: np.ndarray
) -> np.ndarray:
    """The paper's error: ``100·(X_est − X_ref)/(X_max − X_low)``, in % of each range.

    ``estimates`` and ``reference`` broadcast against each other (e.g. ``(P, d)``);
    ``lower``, ``upper`` are ``(d,)``.
    """
    low, high = _bounds(lower, upper)
    return 100.0 * (np.asarray(estimates, float) - np.asarray(reference, float)) / (high - low)


def error_table(errors: np.ndarray, names: Sequence[str]) -> pd.DataFrame:
    """One row per parameter: mean and max of ``|error|`` and mean signed error, in % of range.

    ``errors`` ``(P, d)`` from :func:`errors_percent_of_range` (``(d,)`` for one problem);
    ``names`` the ``d`` parameter names. Columns :data:`ERROR_COLUMNS` (``problems``: the
    number of problems averaged). Layout of the paper's table error_inverse.
    """
    values = np.atleast_2d(np.asarray(errors, dtype=float))
    if values.shape[1] != len(names):
        raise ValueError(f"errors have {values.shape[1]} columns but names has {len(names)} names")
    return pd.DataFrame({
        "parameter": list(names),
        "mean_abs_error_percent": np.abs(values).mean(axis=0),
        "max_abs_error_percent": np.abs(values).max(axis=0),
        "mean_error_percent": values.mean(axis=0),
        "problems": values.shape[0],
    })[list(ERROR_COLUMNS)]


class _Descent:
    """TensorFlow state of a batched descent: ψ, Adam moments, best misfit and iterate."""

    def __init__(self, forward: Forward, targets: np.ndarray, scale: np.ndarray,
                 lower: np.ndarray, upper: np.ndarray, mask: np.ndarray, fixed: np.ndarray,
                 psi0: np.ndarray, learning_rate: float, dtype: tf.DType) -> None:
        rows = targets.shape[0]
        d = lower.size
        self.forward = forward
        self.dtype = dtype
        self.targets = tf.constant(targets, dtype)
        self.inv_scale = tf.constant(1.0 / scale, dtype)
        est = np.flatnonzero(mask)
        self.low = tf.constant(lower[est], dtype)
        self.width = tf.constant(upper[est] - lower[est], dtype)
        self.fixed = tf.constant(fixed[:, ~mask], dtype)
        # column k of [estimated | fixed] that lands in input column j
        order = np.empty(d, dtype=np.int32)
        order[est] = np.arange(est.size)
        order[np.flatnonzero(~mask)] = est.size + np.arange(d - est.size)
        self.order = tf.constant(order)
        self.psi = tf.Variable(tf.constant(psi0, dtype))
        self.m = tf.Variable(tf.zeros_like(self.psi))
        self.v = tf.Variable(tf.zeros_like(self.psi))
        self.step = tf.Variable(0.0, dtype=dtype)
        self.lr = tf.constant(learning_rate, dtype)
        self.best_loss = tf.Variable(tf.fill([rows], tf.constant(np.inf, dtype)))
        # the start until an iterate has a finite misfit: an estimate is always in bounds
        self.best_inputs = tf.Variable(self.physical(self.psi))
        self._run = tf.function(self._chunk)
        self._evaluate = tf.function(self._evaluate_and_keep)

    def physical(self, psi: tf.Tensor) -> tf.Tensor:
        """All inputs ``(rows, d)``: estimated ones mapped into their bounds, fixed ones."""
        estimated = self.low + self.width * tf.sigmoid(psi)
        return tf.gather(tf.concat([estimated, self.fixed], axis=1), self.order, axis=1)

    def misfit(self, x: tf.Tensor) -> tf.Tensor:
        y = tf.cast(self.forward(x), self.dtype)
        return tf.reduce_mean(tf.square((y - self.targets) * self.inv_scale), axis=1)

    def _keep_best(self, x: tf.Tensor, loss: tf.Tensor) -> None:
        loss = tf.where(tf.math.is_nan(loss), tf.constant(np.inf, self.dtype), loss)
        improved = loss < self.best_loss
        self.best_loss.assign(tf.where(improved, loss, self.best_loss))
        self.best_inputs.assign(tf.where(improved[:, None], x, self.best_inputs))

    def _chunk(self, n: tf.Tensor) -> tf.Tensor:
        for _ in tf.range(n):
            with tf.GradientTape() as tape:
                x = self.physical(self.psi)
                loss = self.misfit(x)
                total = tf.reduce_sum(loss)
            grad = tape.gradient(total, self.psi)
            self._keep_best(x, loss)
            self.step.assign_add(1.0)
            self.m.assign(ADAM_BETA_1 * self.m + (1.0 - ADAM_BETA_1) * grad)
            self.v.assign(ADAM_BETA_2 * self.v + (1.0 - ADAM_BETA_2) * tf.square(grad))
            m_hat = self.m / (1.0 - tf.pow(tf.constant(ADAM_BETA_1, self.dtype), self.step))
            v_hat = self.v / (1.0 - tf.pow(tf.constant(ADAM_BETA_2, self.dtype), self.step))
            self.psi.assign_sub(self.lr * m_hat / (tf.sqrt(v_hat) + ADAM_EPSILON))
        return self.physical(self.psi)

    def _evaluate_and_keep(self) -> tf.Tensor:
        x = self.physical(self.psi)
        self._keep_best(x, self.misfit(x))
        return x

    def run(self, n: int) -> np.ndarray:
        """Run ``n`` Adam steps; return the current inputs ``(rows, d)``."""
        return self._run(tf.constant(n, tf.int32)).numpy().astype(float)

    def evaluate_current(self) -> None:
        """Count the misfit of the last iterate (each step measures the iterate before it)."""
        self._evaluate()

    def current_x(self) -> np.ndarray:
        return self.physical(self.psi).numpy().astype(float)

    def best_misfit(self) -> np.ndarray:
        return self.best_loss.numpy().astype(float)

    def best_x(self) -> np.ndarray:
        return self.best_inputs.numpy().astype(float)


def _stalled(before: np.ndarray, now: np.ndarray, tolerance: float) -> bool:
    """Whether every problem's best misfit fell by less than ``tolerance`` (relative)."""
    if not np.isfinite(before).all():
        return False
    decrease = (before - now) / np.maximum(np.abs(before), np.finfo(float).tiny)
    return bool((decrease < tolerance).all())


def _bounds(lower: Sequence[float] | np.ndarray,
            upper: Sequence[float] | np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    low = np.asarray(lower, dtype=float).reshape(-1)
    high = np.asarray(upper, dtype=float).reshape(-1)
    if low.shape != high.shape or low.size == 0:
        raise ValueError(f"lower and upper must be (d,) arrays of one length, got {low.shape} "
                         f"and {high.shape}")
    good = np.isfinite(low) & np.isfinite(high) & (low < high)
    if not good.all():
        raise ValueError(f"bounds must be finite with lower < upper; inputs "
                         f"{np.flatnonzero(~good).tolist()} break it")
    return low, high


def _estimate_mask(estimate: Sequence[bool] | np.ndarray | None, d: int) -> np.ndarray:
    if estimate is None:
        return np.ones(d, dtype=bool)
    mask = np.asarray(estimate)
    if mask.shape != (d,) or mask.dtype != bool:
        raise ValueError(f"estimate must be a boolean mask of shape ({d},), got {mask!r}")
    if not mask.any():
        raise ValueError("estimate must mark at least one input to estimate")
    return mask


def _fixed_values(fixed_values: Sequence[float] | np.ndarray | None, mask: np.ndarray,
                  lower: np.ndarray, upper: np.ndarray, P: int) -> np.ndarray:
    """Fixed values as a ``(P, d)`` array (zeros where unused)."""
    d = mask.size
    if fixed_values is None:
        if not mask.all():
            raise ValueError("fixed_values are required when estimate leaves inputs "
                             f"{np.flatnonzero(~mask).tolist()} fixed")
        return np.zeros((P, d))
    fixed = np.asarray(fixed_values, dtype=float)
    if fixed.shape == (d,):
        fixed = np.broadcast_to(fixed, (P, d))
    if fixed.shape != (P, d):
        raise ValueError(f"fixed_values must have shape ({d},) or ({P}, {d}), got {fixed.shape}")
    held = fixed[:, ~mask]
    if not np.isfinite(held).all() or (held < lower[~mask]).any() or (held > upper[~mask]).any():
        raise ValueError(f"fixed_values of inputs {np.flatnonzero(~mask).tolist()} must be "
                         "finite and inside their bounds")
    return np.array(fixed)
