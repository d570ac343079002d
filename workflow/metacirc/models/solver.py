"""Batched periodic-steady-state solver shared by the closed-loop 0D models.

What it does
------------
:func:`solve_periodic` integrates a batch of samples of one model, cycle by cycle, until
each sample reaches its periodic steady state (or a cycle cap), and returns for each the
state at the start of its final cycle, its observables on a uniform grid over that cycle,
and its status (cycles used, converged, finite). Samples are independent: each runs its
own loop in compiled code (``numba`` ``prange`` over samples) and stops as soon as it has
converged, so a fast sample costs no work while a slow one finishes. A sample's results
depend on nothing but its own inputs: not on the batch, its position, or the thread count.

How a model plugs in
--------------------
A model provides two ``numba`` functions for ONE sample, compiled with
:data:`MODEL_FUNCTION_SIGNATURE` (decorate them with :func:`model_function`)::

    @model_function
    def rhs(t, y, p, dydt):      # t: time (s) from the start of the solve
        ...                      # y: float64[n_states], p: float64[n_params] (one row)
                                 # fill dydt: float64[n_states]
    @model_function
    def observe(t, y, p, out):   # fill out: float64[n_observed] (pressures, flows, ...)
        ...

and calls ``solve_periodic(rhs, observe, n_observed, y0, params, period, options)`` with
``y0`` (B, n_states), ``params`` (B, n_params) and ``period`` (B,) in s. The solve starts
at t = 0 at phase 0 of the beat; cycle n covers [n·T, (n+1)·T). The model computes its
cardiac phase from ``t`` and its own period, stored in ``p`` (``t % T``). The row ``p`` is
the sample's parameter row, as given. States should be volumes (mL) of chambers and
compliant vessels (so that the sum of volumes, the blood volume, is conserved by
construction: every flow leaves one compartment and enters another) plus any other states
(inertance flows, contractile lengths). :mod:`metacirc.models.cycle_outputs` turns the
observables of the final cycle into means, extremes, stroke volumes and so on.

A model whose right-hand side spends much of its time on quantities of time alone (the
liver model's chamber elastances: cosines of the cardiac phase) may also pass a
:class:`Drive`: a ``drive(t, p, out)`` function (:func:`drive_function`) that the solver
evaluates once per sample at the half steps of one beat, and whose values it writes into
given slots of the sample's copy of its parameter row before each call of ``rhs`` and
``observe``. Without one, nothing changes.

A model whose stiffness depends on the sample and its periodic state (Model 2's
single-fibre chambers), so that no step can be set beforehand, calls :func:`solve_refined`
instead: the RK4 step is doubled per sample until an observable bound of the fastest rate
times the step is below a limit (:class:`StepRefinement`), and a converged sample whose
final beat misses a balance (mean flows, say) may be continued at a tighter tolerance
(:class:`BalanceContinuation`).

Why this method
---------------
- Integrator: classical fixed-step RK4, ``steps_per_cycle`` steps per beat (per sample if
  the model asks: :func:`steps_for_time_constant`). The models' right-hand sides are cheap
  and only mildly stiff: the stiffest time constant is the open aortic valve between the
  contracting ventricle and the arteries, R_min·C ≈ 1.6–2.5 ms, and RK4 is stable for
  steps up to 2.8 time constants; a model keeps h ≤ 2τ per sample (the liver model needs
  200 steps per beat for most samples, 400 for the stiffest). Smooth valves keep the
  solution smooth enough for fourth order. A fixed step gives every sample the same short
  sequence of operations (bit-reproducible, no step-size control, no rejected steps), lands
  exactly on the output grid (no dense output), and is checked against scipy's Radau at
  rtol 1e-9 in the tests (outputs agree to a few 1e-4, the periodic tolerance). An adaptive
  explicit method would be held to the same stability bound for most of the beat; an
  implicit one would need Jacobians and linear solves per step for little gain at ten
  states.
- Slow modes: a compartment with a large compliance behind a large resistance (the portal
  vein, C = 15 mL/mmHg, behind a resected liver) relaxes over tens of seconds, i.e. tens
  of beats. A cycle-to-cycle test alone then passes far from the periodic state (a change
  of 1e-3 per beat with a contraction ratio of 0.99 per beat leaves 10 % to go). The solver
  therefore treats the beat-to-beat map F: x_n → x_{n+1} (the state one beat later) as a
  fixed-point problem and accelerates it by Anderson acceleration (type II, memory
  ``acceleration_window``; for a linear map it is equivalent to GMRES on x = F(x)): from the
  last residuals r_j = F(x_j) − x_j it takes weights α (Σα = 1) minimising |Σα_j r_j| and
  steps to Σα_j F(x_j). In effect it builds a secant model of the cycle map and takes a
  quasi-Newton step, so slow modes are resolved in a few beats instead of tens. The weights
  sum to one, so the step keeps the blood volume exactly: every F(x_j) has the volume of
  x_j. The first ``warmup_cycles`` beats are plain iterations (fast transients from the
  initial state die out); the memory restarts when the residual jumps up (strong
  nonlinearity) or the weights amplify by more than ``max_amplification``.
- Convergence: a sample is converged when (i) its last beat changed every state by less
  than ``tolerance`` relative to its scale, and (ii) the accelerated step from that beat's
  initial state, which estimates the distance still to go to the fixed point, slow modes
  included, is below ``tolerance`` as well. The scale of a state is the larger of its
  magnitude and its range over the beat (states that pass through zero are judged by
  their swing), floored at ``state_floor``. The returned cycle is that last beat.
- Calibration (optional, :class:`MeanCalibration`): a model may ask that the cycle means
  m_k of K observables reach targets g_k by moving the state along given directions d_k
  (liver model: the stressed blood volume so that the cardiac output meets its target, and
  the intrathoracic pressure, a constant state, so that the vena cava pressure meets its
  own). The solver then accelerates the augmented map G(x) = F(x) + Σ_k ((g_k − m_k(x))/s_k)·d_k,
  s_k a first guess of dm_k/d(step): a fixed point of G is a periodic state with every
  m_k = g_k, provided each d_k moves a quantity that F itself keeps (the blood volume; a
  constant state), so that a fixed point has zero steps. Anderson's secant model corrects
  rough s_k and the coupling between the channels. Convergence also asks
  |m_k − g_k| ≤ tolerance·|g_k| on the final beat itself, a beat run without a step. The
  accumulated step of each channel is reported.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, fields, replace
from typing import Any

import numpy as np
from numba import types

from metacirc.models.jit import numba
from metacirc.models.option_checks import periodic_solver_problems

#: Signature of a model's ``rhs(t, y, p, dydt)`` and ``observe(t, y, p, out)``.
MODEL_FUNCTION_SIGNATURE = types.void(
    types.float64, types.float64[::1], types.float64[::1], types.float64[::1]
)

_MODEL_FUNCTION_TYPE = types.FunctionType(MODEL_FUNCTION_SIGNATURE)

#: Signature of a model's optional ``drive(t, p, out)``: time-only quantities of one sample.
DRIVE_FUNCTION_SIGNATURE = types.void(types.float64, types.float64[::1], types.float64[::1])

_DRIVE_FUNCTION_TYPE = types.FunctionType(DRIVE_FUNCTION_SIGNATURE)


def model_function(function):
    """Compile ``function(t, y, p, out)`` for the solver (``numba.njit``, cached).

    Use it as a decorator on a model's ``rhs`` and ``observe``. The fixed signature lets the
    solver's compiled kernel take them as arguments and still be cached on disk.
    """
    return numba.njit(MODEL_FUNCTION_SIGNATURE, cache=True)(function)


def drive_function(function):
    """Compile a model's ``drive(t, p, out)`` for the solver (``numba.njit``, cached).

    ``out`` receives the model's time-only quantities at time ``t`` (s) for the parameter
    row ``p`` (chamber elastances, for instance); see :class:`Drive`.
    """
    return numba.njit(DRIVE_FUNCTION_SIGNATURE, cache=True)(function)


@numba.njit(DRIVE_FUNCTION_SIGNATURE, cache=True)
def _no_drive(t, p, out):
    """Placeholder drive of a model without one (never called)."""


@dataclass(frozen=True)
class Drive:
    """Time-only quantities of a model, tabulated once per sample instead of every step.

    ``function(t, p, out)`` (:func:`drive_function`) fills ``out`` (``size`` values) at
    time ``t`` (s) of the beat; it must be periodic in the beat (it is evaluated over the
    first beat only, t in [0, T]). The solver evaluates it once per sample at the
    2·steps_per_cycle + 1 half steps of a beat, and before each right-hand-side and
    observation call writes the values for that call's time into ``p[offset : offset +
    size]`` of the sample's own copy of its parameter row, where the model's functions
    read them. For a model whose forcing costs trigonometry every step (the chambers'
    activation), this removes it from the integration; the values at a time differ from
    a direct evaluation only by the round-off of reducing the time to the beat's phase.
    """

    function: Callable[[float, np.ndarray, np.ndarray], None]
    offset: int
    size: int


def _raise_problems(owner: str, settings: dict[str, Any]) -> None:
    """A ``ValueError`` naming every bad value of ``settings`` (keys of the ``solver``
    options section) of the solver's ``owner`` class, by the one check of them."""
    problems = periodic_solver_problems(settings)
    if problems:
        raise ValueError("; ".join(f"{owner}: solver.{path} = {value!r}: it must be {allowed}"
                                   for path, value, allowed in problems))


@dataclass(frozen=True)
class PeriodicOptions:
    """Settings of :func:`solve_periodic`.

    ``tolerance`` is relative to each state's scale (see the module docstring);
    ``steps_per_cycle`` RK4 steps per beat must be a multiple of ``samples_per_cycle``;
    ``acceleration_window`` is the Anderson memory, in beats (0 switches acceleration off:
    plain beat-to-beat iteration, converged on the last change alone); the first
    ``warmup_cycles`` beats are plain iterations; a step whose affine weights sum in
    magnitude to more than ``max_amplification`` is refused and the memory restarted.

    One layout and one check for every model: the settings are the ``solver`` section of a
    model's options (with :class:`StepRefinement`'s and :class:`BalanceContinuation`'s keys
    where the model refines its step or balances its flows), a model builds them with
    :meth:`from_options`, and the values are checked (here, and in a study's options at
    parse time) by :func:`metacirc.models.option_checks.periodic_solver_problems`.
    """

    max_cycles: int = 60
    tolerance: float = 1e-3
    samples_per_cycle: int = 200
    steps_per_cycle: int = 800
    acceleration_window: int = 5
    warmup_cycles: int = 2
    state_floor: float = 1e-6
    max_amplification: float = 1e4

    def __post_init__(self) -> None:
        _raise_problems("PeriodicOptions",
                        {field.name: getattr(self, field.name) for field in fields(self)})

    @classmethod
    def from_options(cls, settings: dict[str, Any]) -> PeriodicOptions:
        """The settings of a model's settled options: THE way every model builds them.

        ``settings`` is the ``solver`` section of the options (every model's solver
        settings sit there); every key that is a field of this class is taken (ints as
        ints, numbers as floats), the others (the step cap ``max_steps_per_cycle``, the
        refinement's and the balance's keys) are left, and a field without a key keeps its
        default. The values were checked with the options
        (:func:`metacirc.models.option_checks.periodic_solver_problems`), and are again here.
        """
        return cls(**{field.name: (int if field.type == "int" else float)(settings[field.name])
                      for field in fields(cls) if field.name in settings})


@dataclass(frozen=True)
class MeanCalibration:
    """Reach target cycle means of K observables by moving the state (see module docstring).

    For one channel: ``channel`` the index of the observable; ``target`` (B,) its target
    cycle mean, in its unit; ``direction`` (B, n_states) the state change per unit step
    (for a volume, per mL added: entries summing to 1, for instance each compartment's
    compliance over the total, so that pressures rise evenly); ``slope`` (B,) a first guess
    of d(cycle mean)/d(step), in the observable's unit per step unit (its sign must be
    right; within a factor of two or so is enough); ``max_step`` the largest step of one
    beat, in the step's unit (mL for a volume). For K channels: ``channel`` a sequence of K
    indices, ``target`` and ``slope`` (B, K), ``direction`` (B, K, n_states), ``max_step``
    a number or K numbers (each in its channel's step unit). ``tolerance``: relative
    accuracy required of every final cycle mean. ``volume_states`` (n_states,) bool: the
    states that are volumes, over which the added volume is reported (default: all).
    """

    channel: int | tuple[int, ...]
    target: np.ndarray
    direction: np.ndarray
    slope: np.ndarray
    tolerance: float = 1e-4
    max_step: float | tuple[float, ...] = math.inf
    volume_states: np.ndarray | None = None

    def arrays(self, n_samples: int, n_states: int, n_observed: int) -> tuple[np.ndarray, ...]:
        """(channels (K,), target (B, K), direction (B, K, n), slope (B, K), max step (K,))."""
        channels = np.atleast_1d(np.asarray(self.channel, dtype=np.int64))
        k = channels.size
        if channels.ndim != 1 or k < 1:
            raise ValueError(f"MeanCalibration.channel must be an index or a sequence of them, "
                             f"got {self.channel!r}")
        bad = channels[(channels < 0) | (channels >= n_observed)]
        if bad.size:
            raise ValueError(f"MeanCalibration.channel {int(bad[0])} outside 0..{n_observed - 1}")
        shapes = {"target": (n_samples, k), "slope": (n_samples, k),
                  "direction": (n_samples, k, n_states)}
        out = {}
        for name, shape in shapes.items():
            value = np.asarray(getattr(self, name), dtype=np.float64)
            one_channel = shape[:1] + shape[2:]  # (B,) or (B, n_states) when K = 1
            if value.shape == one_channel and k == 1:
                value = value.reshape(shape)
            if value.shape != shape:
                raise ValueError(f"MeanCalibration.{name} has shape {value.shape}; expected "
                                 f"{shape}" + (f" or {one_channel}" if k == 1 else ""))
            out[name] = np.ascontiguousarray(value)
        if np.any(out["slope"] == 0) or not np.all(np.isfinite(out["slope"])):
            raise ValueError("MeanCalibration.slope must be finite and non-zero")
        max_step = np.array(np.broadcast_to(np.asarray(self.max_step, dtype=np.float64),
                                            (k,)))
        return channels, out["target"], out["direction"], out["slope"], max_step


@dataclass
class PeriodicSolution:
    """Result of :func:`solve_periodic` for a batch of B samples.

    ``state`` (B, n_states): state at the start of the final cycle; ``observed``
    (B, samples_per_cycle + 1, n_observed): observables at t0 + k·T/samples_per_cycle,
    k = 0..samples_per_cycle, over the final cycle; ``cycles`` (B,): beats integrated;
    ``converged`` (B,): periodic state (and calibration, if asked) reached; ``finite`` (B,):
    no non-finite value met; ``residual`` (B,): the larger of the two convergence measures
    (last change, accelerated step) on the final cycle, relative; ``calibrated`` (B,): the
    calibration target was met on the final cycle (True when no calibration was asked);
    ``added_volume_ml`` (B,): the volume added by the calibration's steps, mL, summed over
    the calibration's ``volume_states``; ``calibration_steps``
    (B, K): the accumulated step of each calibration channel; ``start_time_s`` (B,):
    time of the start of the final cycle, s; ``last_change`` (B,): the final cycle's
    largest relative state change alone (small with ``calibrated`` False: a periodic state
    that misses the calibration target).
    """

    state: np.ndarray
    observed: np.ndarray
    cycles: np.ndarray
    converged: np.ndarray
    finite: np.ndarray
    residual: np.ndarray | None = None
    calibrated: np.ndarray | None = None
    added_volume_ml: np.ndarray | None = None
    start_time_s: np.ndarray | None = None
    last_change: np.ndarray | None = None
    calibration_steps: np.ndarray | None = None


@numba.njit(cache=True)
def _set_drive(p, offset, table, j):
    """Copy row ``j`` of the drive table into ``p[offset:]``."""
    for k in range(table.shape[1]):
        p[offset + k] = table[j, k]


@numba.njit(cache=True)
def _integrate_cycle(rhs, observe, y, p, t0, h, n_steps, obs_every, obs, lo, hi, k1, k2, k3, k4,
                     tmp, table, offset):
    """RK4 over one beat from time ``t0`` in ``n_steps`` steps of ``h``; ``y`` in place.

    Observables go to ``obs[k]`` every ``obs_every`` steps (k = 0..n_steps/obs_every);
    ``lo``/``hi`` receive each state's range over those sample points. ``table[j]`` holds
    the model's drive at half step j of the beat (time j·h/2 after its start), written into
    ``p[offset:]`` before each call of ``rhs`` and ``observe``; a table with no columns
    (a model without a drive) writes nothing.
    """
    n = y.shape[0]
    for i in range(n):
        lo[i] = y[i]
        hi[i] = y[i]
    _set_drive(p, offset, table, 0)
    observe(t0, y, p, obs[0])
    half = 0.5 * h
    sixth = h / 6.0
    for step in range(n_steps):
        t = t0 + step * h
        _set_drive(p, offset, table, 2 * step)
        rhs(t, y, p, k1)
        for i in range(n):
            tmp[i] = y[i] + half * k1[i]
        _set_drive(p, offset, table, 2 * step + 1)
        rhs(t + half, tmp, p, k2)
        for i in range(n):
            tmp[i] = y[i] + half * k2[i]
        rhs(t + half, tmp, p, k3)
        for i in range(n):
            tmp[i] = y[i] + h * k3[i]
        _set_drive(p, offset, table, 2 * step + 2)
        rhs(t + h, tmp, p, k4)
        for i in range(n):
            y[i] += sixth * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
        if (step + 1) % obs_every == 0:
            observe(t0 + (step + 1) * h, y, p, obs[(step + 1) // obs_every])
            for i in range(n):
                if y[i] < lo[i]:
                    lo[i] = y[i]
                if y[i] > hi[i]:
                    hi[i] = y[i]


@numba.njit(cache=True)
def _all_finite(a):
    for v in a.ravel():
        if not math.isfinite(v):
            return False
    return True


@numba.njit(cache=True)
def _cycle_mean(obs, channel):
    """Trapezoid mean over the beat of observable ``channel`` on the sample grid."""
    s = obs.shape[0] - 1
    total = 0.5 * (obs[0, channel] + obs[s, channel])
    for k in range(1, s):
        total += obs[k, channel]
    return total / s


@numba.njit(cache=True)
def _anderson_step(res_mem, val_mem, add_mem, count, scale, out, added_out,
                   max_amplification):
    """Anderson (type II) step from the last ``count`` residuals r_j and map values G_j.

    With D_j = (r_{j+1} − r_j)/scale, solves min |r_last/scale − Σ γ_j D_j| by modified
    Gram–Schmidt (dropping nearly dependent columns) and writes
    x = G_last − Σ γ_j (G_{j+1} − G_j) to ``out``, and the same combination of the
    calibration steps ``add_mem`` (depth, K) to ``added_out`` (K,). Returns ``ok``.
    ``ok`` is False when the weights are not finite or their magnitudes, written as the
    equivalent affine weights α (Σα = 1, x = Σ α_j G_j), sum to more than
    ``max_amplification``.
    """
    n = res_mem.shape[1]
    q = count - 1
    last = count - 1
    basis = np.zeros((q, n))
    upper = np.zeros((q, q))
    keep = np.zeros(q, dtype=np.bool_)
    for j in range(q):
        original = 0.0
        for i in range(n):
            v = (res_mem[j + 1, i] - res_mem[j, i]) / scale[i]
            basis[j, i] = v
            original += v * v
        original = math.sqrt(original)
        for k in range(j):
            if keep[k]:
                dot = 0.0
                for i in range(n):
                    dot += basis[k, i] * basis[j, i]
                upper[k, j] = dot
                for i in range(n):
                    basis[j, i] -= dot * basis[k, i]
        norm = 0.0
        for i in range(n):
            norm += basis[j, i] * basis[j, i]
        norm = math.sqrt(norm)
        if original > 0.0 and norm > 1e-8 * original:
            keep[j] = True
            upper[j, j] = norm
            for i in range(n):
                basis[j, i] /= norm
    rhs = np.zeros(q)
    for j in range(q):
        if keep[j]:
            dot = 0.0
            for i in range(n):
                dot += basis[j, i] * res_mem[last, i] / scale[i]
            rhs[j] = dot
    gamma = np.zeros(q)
    for j in range(q - 1, -1, -1):
        if keep[j]:
            acc = rhs[j]
            for k in range(j + 1, q):
                if keep[k]:
                    acc -= upper[j, k] * gamma[k]
            gamma[j] = acc / upper[j, j]
    amplification = abs(1.0 - gamma[q - 1]) + abs(gamma[0]) if q > 0 else 1.0
    for j in range(1, q):
        amplification += abs(gamma[j] - gamma[j - 1])
    if not (amplification <= max_amplification):
        return False
    for i in range(n):
        acc = val_mem[last, i]
        for j in range(q):
            acc -= gamma[j] * (val_mem[j + 1, i] - val_mem[j, i])
        out[i] = acc
    for c in range(add_mem.shape[1]):
        acc = add_mem[last, c]
        for j in range(q):
            acc -= gamma[j] * (add_mem[j + 1, c] - add_mem[j, c])
        added_out[c] = acc
    return _all_finite(out) and _all_finite(added_out)


@numba.njit(cache=True)
def _solve_one(rhs, observe, y, p, period, n_steps, obs_every, max_cycles, tol, memory, warmup,
               floor, max_amplification, cal_channel, cal_target, cal_direction, cal_slope,
               cal_tol, cal_max_step, obs, start_state, added, drive, drive_offset, drive_size):
    """Periodic solve of one sample. ``y`` holds the initial state and is overwritten.

    ``floor`` (n,) is each state's smallest scale; the calibration has K = len(cal_channel)
    channels (0: none), ``cal_target``/``cal_slope`` (K,), ``cal_direction`` (K, n),
    ``cal_max_step`` (K,). Returns (cycles, converged, finite, residual, calibrated,
    start_time, last_change); the final cycle's observables are in ``obs``, its initial
    state in ``start_state`` and the accumulated calibration steps in ``added`` (K,).
    With ``drive_size`` > 0 the model's ``drive`` is tabulated over one beat and written
    into ``p[drive_offset:]`` before every model call (:class:`Drive`); ``p`` is then
    modified.
    """
    n = y.shape[0]
    h = period / n_steps
    table = np.empty((2 * n_steps + 1, drive_size) if drive_size > 0 else (0, 0))
    for j in range(table.shape[0]):
        drive(j * (0.5 * h), p, table[j])
    depth = max(memory, 1) + 1
    res_mem = np.empty((depth, n))
    val_mem = np.empty((depth, n))
    n_cal = cal_channel.shape[0]
    add_mem = np.empty((depth, n_cal))
    steps = np.zeros(n_cal)
    next_added = np.zeros(n_cal)
    k1 = np.empty(n)
    k2 = np.empty(n)
    k3 = np.empty(n)
    k4 = np.empty(n)
    tmp = np.empty(n)
    lo = np.empty(n)
    hi = np.empty(n)
    scale = np.empty(n)
    mapped = np.empty(n)
    proposal = np.empty(n)
    calibrating = n_cal > 0
    for c in range(n_cal):
        added[c] = 0.0
    count = 0
    previous_norm = math.inf
    cycles = 0
    converged = False
    finite = True
    calibrated = not calibrating
    residual = math.inf
    start_time = 0.0
    change = math.inf

    while cycles < max_cycles:
        for i in range(n):
            start_state[i] = y[i]
        start_time = cycles * period
        _integrate_cycle(rhs, observe, y, p, start_time, h, n_steps, obs_every, obs, lo, hi,
                         k1, k2, k3, k4, tmp, table, drive_offset)
        cycles += 1
        if not (_all_finite(y) and _all_finite(obs)):
            finite = False
            break
        # y now holds F(x): the state one beat after x = start_state.
        change = 0.0
        for i in range(n):
            s = max(abs(y[i]), hi[i] - lo[i], floor[i])
            scale[i] = s
            change = max(change, abs(y[i] - start_state[i]) / s)
        # The map G(x) = F(x) + Σ_k ΔA_k(x)·direction_k, ΔA_k the calibration's steps.
        mean_ok = True
        for c in range(n_cal):
            mean = _cycle_mean(obs, cal_channel[c])
            if not abs(mean - cal_target[c]) <= cal_tol * abs(cal_target[c]):
                mean_ok = False
            steps[c] = 0.0
            if cycles > warmup:
                steps[c] = min(max((cal_target[c] - mean) / cal_slope[c], -cal_max_step[c]),
                               cal_max_step[c])
        norm_sq = 0.0
        for i in range(n):
            mapped[i] = y[i]
            for c in range(n_cal):
                mapped[i] += steps[c] * cal_direction[c, i]
            r = (mapped[i] - start_state[i]) / scale[i]
            norm_sq += r * r
        norm = math.sqrt(norm_sq)
        # Memory of (residual, G value, added volume); restart it on divergence.
        if cycles <= warmup or norm > 4.0 * previous_norm:
            count = 0
        previous_norm = norm
        if count == depth:
            for j in range(depth - 1):
                for i in range(n):
                    res_mem[j, i] = res_mem[j + 1, i]
                    val_mem[j, i] = val_mem[j + 1, i]
                for c in range(n_cal):
                    add_mem[j, c] = add_mem[j + 1, c]
            count -= 1
        for i in range(n):
            res_mem[count, i] = mapped[i] - start_state[i]
            val_mem[count, i] = mapped[i]
        for c in range(n_cal):
            add_mem[count, c] = added[c] + steps[c]
            next_added[c] = added[c] + steps[c]
        count += 1
        accelerated = False
        if memory >= 1 and count >= 2 and cycles > warmup:
            accelerated = _anderson_step(res_mem, val_mem, add_mem, count, scale, proposal,
                                         next_added, max_amplification)
            if not accelerated:
                # Keep only the newest pair and take a plain step.
                for i in range(n):
                    res_mem[0, i] = res_mem[count - 1, i]
                    val_mem[0, i] = val_mem[count - 1, i]
                for c in range(n_cal):
                    add_mem[0, c] = add_mem[count - 1, c]
                    next_added[c] = added[c] + steps[c]
                count = 1
        if not accelerated:
            for i in range(n):
                proposal[i] = mapped[i]
        # Converged: the beat changed no state by more than tol, the accelerated step (an
        # estimate of the distance to the fixed point, slow modes included) is below tol,
        # and the calibration target is met on this very beat.
        step = 0.0
        for i in range(n):
            step = max(step, abs(proposal[i] - start_state[i]) / scale[i])
        residual = max(change, step)
        if (accelerated or memory == 0) and residual < tol and mean_ok:
            converged = True
            calibrated = True
            break
        if calibrating:
            calibrated = mean_ok
        for i in range(n):
            y[i] = proposal[i]
        for c in range(n_cal):
            added[c] = next_added[c]
    return cycles, converged, finite, residual, calibrated, start_time, change


_KERNEL_SIGNATURE = types.void(
    _MODEL_FUNCTION_TYPE,  # rhs
    _MODEL_FUNCTION_TYPE,  # observe
    types.float64[:, ::1],  # y0 (B, n_states)
    types.float64[:, ::1],  # params (B, n_params)
    types.float64[::1],  # period (B,)
    types.int64[::1],  # steps per cycle (B,)
    types.int64,  # samples per cycle
    types.int64,  # max cycles
    types.float64,  # tolerance
    types.int64,  # acceleration window
    types.int64,  # warm-up cycles
    types.float64[::1],  # state floor (n_states,)
    types.float64,  # max amplification
    types.int64[::1],  # calibration channels (K,), K = 0: none
    types.float64[:, ::1],  # calibration target (B, K)
    types.float64[:, :, ::1],  # calibration direction (B, K, n_states)
    types.float64[:, ::1],  # calibration slope (B, K)
    types.float64,  # calibration tolerance
    types.float64[::1],  # calibration max step (K,)
    types.float64[:, ::1],  # out: state (B, n_states)
    types.float64[:, :, ::1],  # out: observed (B, S+1, n_observed)
    types.int64[::1],  # out: cycles
    types.boolean[::1],  # out: converged
    types.boolean[::1],  # out: finite
    types.float64[::1],  # out: residual
    types.boolean[::1],  # out: calibrated
    types.float64[:, ::1],  # out: accumulated calibration steps (B, K)
    types.float64[::1],  # out: start time of the final cycle
    types.float64[::1],  # out: last change
    _DRIVE_FUNCTION_TYPE,  # drive (unused when its size is 0)
    types.int64,  # drive offset in the parameter row
    types.int64,  # drive size, 0: none
)


@numba.njit(_KERNEL_SIGNATURE, cache=True, parallel=True)
def _solve_batch(rhs, observe, y0, params, period, n_steps, n_samples_grid, max_cycles, tol,
                 window,
                 warmup, floor, max_amplification, cal_channel, cal_target, cal_direction,
                 cal_slope, cal_tol, cal_max_step, state, observed, cycles, converged, finite,
                 residual, calibrated, added, start_time, last_change, drive, drive_offset,
                 drive_size):
    n_samples = y0.shape[0]
    for b in numba.prange(n_samples):
        y = y0[b].copy()
        p = params[b].copy()
        result = _solve_one(rhs, observe, y, p, period[b], n_steps[b],
                            n_steps[b] // n_samples_grid, max_cycles, tol,
                            window, warmup, floor, max_amplification, cal_channel,
                            cal_target[b], cal_direction[b], cal_slope[b], cal_tol,
                            cal_max_step, observed[b], state[b], added[b], drive,
                            drive_offset, drive_size)
        cycles[b] = result[0]
        converged[b] = result[1]
        finite[b] = result[2]
        residual[b] = result[3]
        calibrated[b] = result[4]
        start_time[b] = result[5]
        last_change[b] = result[6]


def steps_for_time_constant(
    period_s: np.ndarray, time_constant_s: np.ndarray, options: PeriodicOptions,
    step_per_time_constant: float = 2.0, max_steps: int = 100_000,
) -> np.ndarray:
    """RK4 steps per beat (B,) so that each step is at most ``step_per_time_constant`` τ.

    ``time_constant_s`` (B,) is the fastest time constant (s) of each sample. A sample gets
    at least ``options.steps_per_cycle`` steps, more where T/steps would exceed
    ``step_per_time_constant``·τ, rounded up to a multiple of ``options.samples_per_cycle``
    and capped at ``max_steps`` (a sample stiffer than that may turn non-finite and is then
    reported so). RK4 is stable up to h ≈ 2.8 τ on a real decay; the default keeps h ≤ 2 τ.
    """
    s = options.samples_per_cycle
    with np.errstate(divide="ignore", invalid="ignore"):
        needed = np.asarray(period_s, dtype=float) / (
            step_per_time_constant * np.asarray(time_constant_s, dtype=float))
    needed = np.where(np.isfinite(needed), needed, float(max_steps))
    steps = np.ceil(np.minimum(needed, float(max_steps)) / s).astype(np.int64) * s
    return np.maximum(steps, options.steps_per_cycle)


def _compile(function, signature=MODEL_FUNCTION_SIGNATURE,
             decorator: str = "model_function") -> None:
    """Make sure a model function has the solver's ``signature`` compiled."""
    if not isinstance(function, numba.core.registry.CPUDispatcher):
        raise TypeError(
            f"solve_periodic: {function!r} is not a numba function; decorate it with "
            f"metacirc.models.solver.{decorator}"
        )
    if tuple(signature.args) not in [tuple(s) for s in function.signatures]:
        function.compile(signature)


def solve_periodic(
    rhs,
    observe,
    n_observed: int,
    y0: np.ndarray,
    params: np.ndarray,
    period: np.ndarray,
    options: PeriodicOptions = PeriodicOptions(),
    calibration: MeanCalibration | None = None,
    steps_per_cycle: np.ndarray | None = None,
    state_floor: np.ndarray | None = None,
    drive: Drive | None = None,
) -> PeriodicSolution:
    """Integrate every sample to its periodic steady state; see the module docstring.

    ``rhs``/``observe``: the model's functions (:func:`model_function`); ``n_observed``:
    length of ``observe``'s output; ``y0`` (B, n_states) initial states; ``params``
    (B, n_params) parameter rows passed to the model functions; ``period`` (B,) heart
    periods, s; ``calibration``: optional volume calibration (:class:`MeanCalibration`);
    ``steps_per_cycle``: optional (B,) RK4 steps per beat for each sample (each a positive
    multiple of ``options.samples_per_cycle``), for a model that knows some samples are
    stiffer than the rest (see :func:`steps_for_time_constant`); default
    ``options.steps_per_cycle`` for all; ``state_floor``: optional (n_states,) smallest scale
    of each state in the convergence test, in the state's unit, for a state that may sit
    near zero without a swing (a constant pressure); default ``options.state_floor``;
    ``drive``: optional time-only quantities tabulated once per sample and written into
    each sample's copy of its parameter row (:class:`Drive`).
    Never raises for a sample: a failing one is reported in ``converged``/``finite``.
    """
    y0 = np.ascontiguousarray(y0, dtype=np.float64)
    params = np.ascontiguousarray(params, dtype=np.float64)
    period = np.ascontiguousarray(period, dtype=np.float64)
    if y0.ndim != 2 or params.ndim != 2 or period.ndim != 1:
        raise ValueError(
            "solve_periodic: y0 must be (B, n_states), params (B, n_params), period (B,); "
            f"got shapes {y0.shape}, {params.shape}, {period.shape}"
        )
    n_samples, n_states = y0.shape
    if params.shape[0] != n_samples or period.shape[0] != n_samples:
        raise ValueError(
            f"solve_periodic: batch sizes differ: y0 {n_samples}, params {params.shape[0]}, "
            f"period {period.shape[0]}"
        )
    if not np.all(period > 0):
        raise ValueError("solve_periodic: every period must be > 0 s")
    if n_observed < 1:
        raise ValueError(f"solve_periodic: n_observed must be >= 1, got {n_observed}")
    _compile(rhs)
    _compile(observe)
    drive_function_, drive_offset, drive_size = _no_drive, 0, 0
    if drive is not None:
        drive_offset, drive_size = int(drive.offset), int(drive.size)
        if drive_size < 1 or drive_offset < 0 or drive_offset + drive_size > params.shape[1]:
            raise ValueError(
                f"solve_periodic: the drive's slots [{drive_offset}, "
                f"{drive_offset + drive_size}) must be a non-empty part of the "
                f"{params.shape[1]} parameters"
            )
        _compile(drive.function, DRIVE_FUNCTION_SIGNATURE, "drive_function")
        drive_function_ = drive.function
    s = options.samples_per_cycle
    if calibration is None:
        channel = np.zeros(0, dtype=np.int64)
        target = np.zeros((n_samples, 0))
        direction = np.zeros((n_samples, 0, n_states))
        slope = np.zeros((n_samples, 0))
        cal_tol = 0.0
        max_step = np.zeros(0)
    else:
        channel, target, direction, slope, max_step = calibration.arrays(
            n_samples, n_states, n_observed)
        cal_tol = float(calibration.tolerance)
    if state_floor is None:
        floor = np.full(n_states, options.state_floor)
    else:
        floor = np.ascontiguousarray(state_floor, dtype=np.float64).reshape(n_states)
    if steps_per_cycle is None:
        steps = np.full(n_samples, options.steps_per_cycle, dtype=np.int64)
    else:
        steps = np.ascontiguousarray(steps_per_cycle, dtype=np.int64).reshape(n_samples)
        if np.any(steps < 1) or np.any(steps % s):
            raise ValueError(
                f"solve_periodic: steps_per_cycle must be positive multiples of "
                f"samples_per_cycle ({s})"
            )
    state = np.empty((n_samples, n_states))
    observed = np.empty((n_samples, s + 1, n_observed))
    cycles = np.zeros(n_samples, dtype=np.int64)
    converged = np.zeros(n_samples, dtype=np.bool_)
    finite = np.zeros(n_samples, dtype=np.bool_)
    residual = np.empty(n_samples)
    calibrated = np.zeros(n_samples, dtype=np.bool_)
    added = np.zeros((n_samples, channel.size))
    start_time = np.zeros(n_samples)
    last_change = np.full(n_samples, np.inf)
    if n_samples:
        _solve_batch(rhs, observe, y0, params, period, steps, s, options.max_cycles,
                     options.tolerance,
                     options.acceleration_window, options.warmup_cycles, floor,
                     options.max_amplification, channel, target, direction, slope, cal_tol,
                     max_step, state, observed, cycles, converged, finite, residual,
                     calibrated, added, start_time, last_change, drive_function_, drive_offset,
                     drive_size)
    added_volume = np.zeros(n_samples)
    if channel.size:
        volumes = (np.ones(n_states, dtype=bool) if calibration.volume_states is None
                   else np.asarray(calibration.volume_states, dtype=bool))
        added_volume = np.einsum("bk,bki->b", added, direction[:, :, volumes])
    return PeriodicSolution(state, observed, cycles, converged, finite, residual, calibrated,
                            added_volume, start_time, last_change, added)


@dataclass(frozen=True)
class StepRefinement:
    """Per-sample step doubling around :func:`solve_periodic` (:func:`solve_refined`).

    ``rate_channel``: the observable that bounds the model's fastest relaxation rate (1/s)
    at each output point; its largest value over the final beat times the step (s) is the
    sample's stiffness step (dimensionless). ``limit``: the largest stiffness step allowed
    (RK4 is stable up to 2.79 on the real axis; set it from accuracy tests).
    ``max_steps_per_cycle``: the cap of the doubling, RK4 steps per beat.
    """

    rate_channel: int
    limit: float
    max_steps_per_cycle: int

    def __post_init__(self) -> None:
        _raise_problems("StepRefinement", {"stiffness_limit": self.limit,
                                           "max_steps_per_cycle": self.max_steps_per_cycle})

    @classmethod
    def from_options(cls, rate_channel: int, settings: dict[str, Any]) -> StepRefinement:
        """The refinement of a model's ``solver`` options section: ``stiffness_limit``
        (the limit) and ``max_steps_per_cycle`` (the cap); ``rate_channel`` is the model's
        own observable."""
        return cls(rate_channel, float(settings["stiffness_limit"]),
                   int(settings["max_steps_per_cycle"]))


@dataclass(frozen=True)
class BalanceContinuation:
    """Continuation of the converged samples whose final beat misses a balance.

    ``imbalance(observed, period)`` gives each sample's imbalance (B,), dimensionless, from
    its final beat's observables (B, samples_per_cycle + 1, n_observed) and its period (B,)
    in s; it is zero on the periodic state. A finite, converged sample with |imbalance|
    above ``tolerance`` (``None``: measured, never continued) is solved again from the
    start of its final beat with the periodic state tolerance divided by ``tightening``,
    up to ``rounds`` times (each at most ``max_cycles`` beats).
    """

    imbalance: Callable[[np.ndarray, np.ndarray], np.ndarray]
    tolerance: float | None
    rounds: int = 3
    tightening: float = 10.0

    def __post_init__(self) -> None:
        _raise_problems("BalanceContinuation", {"flow_balance_tolerance": self.tolerance})

    @classmethod
    def from_options(
        cls, imbalance: Callable[[np.ndarray, np.ndarray], np.ndarray],
        settings: dict[str, Any], rounds: int = 3, tightening: float = 10.0,
    ) -> BalanceContinuation:
        """The continuation of a model's ``solver`` options section: its
        ``flow_balance_tolerance`` (null: measured, never continued); ``imbalance``,
        ``rounds`` and ``tightening`` are the model's own."""
        tolerance = settings["flow_balance_tolerance"]
        return cls(imbalance, None if tolerance is None else float(tolerance), int(rounds),
                   float(tightening))


@dataclass
class RefinedSolution:
    """Result of :func:`solve_refined`, each sample at the step count it needed.

    The fields of :class:`PeriodicSolution` ``state``, ``observed``, ``cycles`` (every beat
    integrated at the final step count, continuations included), ``converged``,
    ``finite``, ``residual``; the batch it solved, ``params`` (B, n_params) and ``y0``
    (B, n_states), as given; plus ``steps_per_cycle`` (B,): RK4 steps per beat used,
    ``stiffness_step`` (B,): see :class:`StepRefinement`, ``too_stiff`` (B,): finite but
    above the limit at the step cap, ``imbalance`` (B,): the final beat's
    (:class:`BalanceContinuation`, dimensionless: Model 2's mean-flow imbalance; NaN
    without one), ``balanced`` (B,): within its tolerance (True without one) and
    ``state_tolerance`` (B,): the periodic tolerance of the final solve (relative).
    """

    state: np.ndarray
    observed: np.ndarray
    cycles: np.ndarray
    converged: np.ndarray
    finite: np.ndarray
    residual: np.ndarray
    params: np.ndarray
    y0: np.ndarray
    steps_per_cycle: np.ndarray
    stiffness_step: np.ndarray
    too_stiff: np.ndarray
    imbalance: np.ndarray
    balanced: np.ndarray
    state_tolerance: np.ndarray


def _solve_balanced(
    rhs, observe, n_observed: int, y0: np.ndarray, params: np.ndarray, period: np.ndarray,
    options: PeriodicOptions, balance: BalanceContinuation | None,
) -> tuple[PeriodicSolution, np.ndarray, np.ndarray]:
    """:func:`solve_periodic`, then the balance continuation (see :func:`solve_refined`).

    Returns the solution (``cycles`` counting every beat integrated), each sample's
    imbalance (NaN without ``balance``) and the state tolerance of its final solve.
    """
    sol = solve_periodic(rhs, observe, n_observed, y0, params, period, options)
    tolerance = np.full(len(period), options.tolerance)
    if balance is None:
        return sol, np.full(len(period), np.nan), tolerance
    imbalance = balance.imbalance(sol.observed, period)
    if balance.tolerance is None:
        return sol, imbalance, tolerance
    state_tolerance = options.tolerance
    for _ in range(balance.rounds):
        rows = np.flatnonzero(sol.finite & sol.converged
                              & ~(np.abs(imbalance) <= balance.tolerance))
        if not rows.size:
            break
        state_tolerance /= balance.tightening
        more = solve_periodic(rhs, observe, n_observed, sol.state[rows], params[rows],
                              period[rows], replace(options, tolerance=state_tolerance))
        sol.state[rows] = more.state
        sol.observed[rows] = more.observed
        sol.cycles[rows] += more.cycles
        sol.converged[rows] = more.converged
        sol.finite[rows] = more.finite
        sol.residual[rows] = more.residual
        imbalance[rows] = balance.imbalance(more.observed, period[rows])
        tolerance[rows] = state_tolerance
    return sol, imbalance, tolerance


def solve_refined(
    rhs,
    observe,
    n_observed: int,
    y0: np.ndarray,
    params: np.ndarray,
    period: np.ndarray,
    options: PeriodicOptions,
    refinement: StepRefinement,
    balance: BalanceContinuation | None = None,
) -> RefinedSolution:
    """:func:`solve_periodic` with the RK4 step refined per sample where needed.

    For a model whose stiffness depends on the sample (and on its periodic state, so that
    no step can be set beforehand). Every sample is first solved with
    ``options.steps_per_cycle`` steps per beat (then continued by ``balance``, if given);
    a sample that comes out non-finite, unconverged, or with its stiffness step above
    ``refinement.limit`` is solved again from ``y0`` with twice the steps, up to
    ``refinement.max_steps_per_cycle``; one still above the limit there is ``too_stiff``.
    Arguments as for :func:`solve_periodic` (``period`` (B,) in s). Each sample's result
    depends on its own inputs only.
    """
    n = params.shape[0]
    s = options.samples_per_cycle
    state = np.empty((n, y0.shape[1]))
    observed = np.empty((n, s + 1, n_observed))
    cycles = np.zeros(n, dtype=np.int64)
    converged = np.zeros(n, dtype=bool)
    finite = np.zeros(n, dtype=bool)
    residual = np.full(n, np.inf)
    steps_used = np.zeros(n, dtype=np.int64)
    stiffness_step = np.full(n, np.nan)
    imbalance = np.full(n, np.nan)
    state_tolerance = np.full(n, options.tolerance)
    pending = np.arange(n)
    steps = options.steps_per_cycle
    while pending.size:
        run_options = replace(options, steps_per_cycle=steps)
        sol, run_imbalance, run_tolerance = _solve_balanced(
            rhs, observe, n_observed, y0[pending], params[pending], period[pending],
            run_options, balance)
        rate = np.max(sol.observed[:, :, refinement.rate_channel], axis=1)
        product = rate * period[pending] / steps
        state[pending] = sol.state
        observed[pending] = sol.observed
        cycles[pending] = sol.cycles
        converged[pending] = sol.converged
        finite[pending] = sol.finite
        residual[pending] = sol.residual
        steps_used[pending] = steps
        stiffness_step[pending] = product
        imbalance[pending] = run_imbalance
        state_tolerance[pending] = run_tolerance
        retry = ~sol.finite | ~sol.converged | ~(product <= refinement.limit)
        if 2 * steps > refinement.max_steps_per_cycle:
            break
        pending = pending[retry]
        steps *= 2
    too_stiff = finite & ~(stiffness_step <= refinement.limit)
    balanced = (np.ones(n, dtype=bool) if balance is None or balance.tolerance is None
                else np.abs(imbalance) <= balance.tolerance)
    return RefinedSolution(state, observed, cycles, converged, finite, residual, params, y0,
                           steps_used, stiffness_step, too_stiff, imbalance, balanced,
                           state_tolerance)
