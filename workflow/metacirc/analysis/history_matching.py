"""History matching of a model to measured outputs, in waves of runs.

The measured outputs ``z_k`` (``k = 1..m``) with observation standard deviations
``σ_obs,k`` rule out the inputs ``x`` whose emulated outputs are too far from them
(Craig et al. 1997; Vernon et al. 2010; Andrianakis et al. 2015). Per output, the
implausibility

    I_k(x) = |z_k − E[f_k(x)]| / sqrt(σ_obs,k² + σ_emu,k(x)² + σ_disc,k²)

with ``E[f_k(x)]`` and ``σ_emu,k(x)`` the emulator's predictive mean and standard deviation
and ``σ_disc,k = discrepancy · |z_k|`` the model discrepancy (all in the output's unit; ``I``
is dimensionless). An input is non-implausible (*not ruled out yet*, NROY) when the largest
(``max``), second-largest (``second_max``) or third-largest (``third_max``) ``I_k`` is below
the threshold (3 by default: Pukelsheim's three-sigma rule).

Waves (:func:`propose_wave`, stateless: the same runs and settings give the same design
bit for bit):

* wave 0 is a scrambled Sobol' design over the prior box;
* before each later wave the emulators are fitted on every successful run so far (failed
  runs are kept, counted as runs, and left out of the fit), the implausibility is evaluated
  on a fixed uniform reference sample of the prior box (scrambled Sobol', ``pool_size``
  points: the NROY share of the box is the share of it that is non-implausible), and its
  NROY points are the candidates of the next wave; when they are fewer than
  ``candidates``, Gaussian clouds around the NROY points (and the runs inside NROY) fill
  the set, each cloud point kept if it is inside the box and non-implausible (the cloud
  sampling of AutoEmulate's and GPErks' history matching);
* the next wave's ``runs_per_wave`` inputs are picked among the candidates so that they
  spread over NROY: by default the candidates nearest the centres of a k-means partition
  of the candidates (representative points of NROY; ``maximin`` picks the candidate
  farthest from the runs so far and those already picked, ``random`` a random subset).

Stopping (checked before a wave is drawn): ``max_waves`` waves run; the emulator's spread
inside NROY is well below the observation error (the mean ``σ_emu/σ_obs`` over the NROY
candidates is at most ``stop_ratio`` for every output); NROY stopped shrinking (its share
fell by less than ``min_shrink`` of itself since the previous wave, same rule and
threshold, both shares resolved by at least 20 reference points); or no NROY point was
found. The spread and shrink tests wait until the last wave was drawn with the last
entries of the ``rule`` and ``threshold`` schedules (so at least one wave inside NROY ran).

The emulator (:class:`WaveEmulator`): a Gaussian process per output on the inputs scaled
to the prior box ``[0, 1]^d``, with a linear mean fitted by least squares and an ARD
Matérn-5/2 correlation with a nugget for the residuals; by default the outputs share the
correlation's length scales and nugget (``kernel: shared``; each output keeps its own mean
and variance), fitted by maximising the concentrated marginal likelihood of all outputs,
so that one ``N × N`` solve serves every output's predictive variance; ``per_output`` fits
each output's own. Hyperparameters are fitted on at most ``fit_points`` runs (those with
the smallest largest standardised misfit ``|y_k − z_k|/σ_obs,k``, the region the next wave
is drawn from), the predictor then conditioned on every successful run. The predictive
variance is ``s_k²(1 − |L⁻¹k(x)|² + g)`` with ``L`` the Cholesky factor of the
correlation matrix (not its explicit inverse, which loses the digits that matter where
the variance is 1e-7 of the prior's). Speed: a pool point whose implausibility is above the
threshold even with the emulator's prior sd is ruled out from its mean alone (exact, as
the predictive sd never exceeds the prior sd), so the ``N²`` variance is computed only near
NROY. Run with BLAS at one thread on a shared machine
(:func:`metacirc.surrogates.threads.limit_threads`): OpenBLAS's threads spin against other
jobs, and a 400 × 400 Cholesky then took a second instead of a millisecond.

Units: inputs in their own units (``lower``/``upper`` the prior box), outputs in theirs;
:class:`MatchingProblem` holds them.
"""

from __future__ import annotations

import math
import time
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, fields
from typing import Any

import numpy as np
import pandas as pd
from scipy.linalg import cho_solve, solve_triangular
from scipy.optimize import minimize
from scipy.stats import qmc

#: Status of a successful run (``metacirc.models.base.OK``).
OK = "ok"
#: NROY rules: the rank of the implausibility that must stay below the threshold.
RULES = {"max": 1, "second_max": 2, "third_max": 3}
#: How the next wave's runs are picked among the NROY candidates.
SELECTIONS = ("kmeans", "maximin", "random")
#: Emulator correlation structures: one shared by all outputs, or one per output.
KERNELS = ("shared", "per_output")
#: Why the waves stopped (``stop_reason`` of the last summary row).
STOP_REASONS = ("max_waves", "emulator_converged", "nroy_stable", "nroy_empty")
#: Columns of a runs table besides the inputs and outputs.
RUN_COLUMNS = ("wave", "status")

_LOG_LENGTH_BOUNDS = (math.log(1e-2), math.log(1e2))
_LOG_NUGGET_BOUNDS = (math.log(1e-9), math.log(1e-1))
_JITTER = 1e-10
_CHUNK = 4096
_CLOUD_ROUNDS = 12
#: Reference points inside NROY below which its share is too coarse for the shrink test.
_MIN_REFERENCE = 20


# ----------------------------------------------------------------------------- the problem


@dataclass(frozen=True, eq=False)
class MatchingProblem:
    """What is matched: the inputs' prior box and the measured outputs.

    ``input_names`` ``(d,)`` with ``lower``, ``upper`` ``(d,)`` (the inputs' units, lower <
    upper); ``output_names`` ``(m,)`` with ``observed`` ``z`` and ``observation_sd``
    ``σ_obs`` ``(m,)`` (the outputs' units, σ_obs > 0).
    """

    input_names: tuple[str, ...]
    lower: np.ndarray
    upper: np.ndarray
    output_names: tuple[str, ...]
    observed: np.ndarray
    observation_sd: np.ndarray

    def __post_init__(self) -> None:
        names = tuple(self.input_names)
        outputs = tuple(self.output_names)
        object.__setattr__(self, "input_names", names)
        object.__setattr__(self, "output_names", outputs)
        for attribute, size in (("lower", len(names)), ("upper", len(names)),
                                ("observed", len(outputs)), ("observation_sd", len(outputs))):
            value = np.asarray(getattr(self, attribute), dtype=float).reshape(-1)
            if value.shape != (size,) or not np.isfinite(value).all():
                raise ValueError(f"history matching problem: {attribute} must be {size} "
                                 f"finite numbers, got {getattr(self, attribute)!r}")
            value.setflags(write=False)
            object.__setattr__(self, attribute, value)
        if not names or not outputs:
            raise ValueError("history matching problem: needs at least one input and one "
                             "measured output")
        if len(set(names)) < len(names) or len(set(outputs)) < len(outputs):
            raise ValueError("history matching problem: input and output names must be unique")
        if not (self.lower < self.upper).all():
            raise ValueError("history matching problem: every lower bound must be below its "
                             "upper bound")
        if not (self.observation_sd > 0).all():
            raise ValueError("history matching problem: observation_sd must be positive")

    @classmethod
    def from_relative_errors(
        cls, input_names: Sequence[str], lower: Sequence[float], upper: Sequence[float],
        measurements: dict[str, dict[str, float]], scale: float = 1.0,
    ) -> MatchingProblem:
        """From ``measurements`` ``{output: {value: z, relative_error: e}}`` (the study's
        ``uq.measurements``): ``σ_obs = scale · e · |z|``. ``scale`` 1 takes the half-width
        of the uniform error as the sd (the patient posterior's likelihood);
        ``1/√3`` gives the uniform error's own sd."""
        if not scale > 0:
            raise ValueError(f"config field history_matching.observation_sd_scale: {scale!r} "
                             "must be positive")
        names = list(measurements)
        z = np.array([float(measurements[k]["value"]) for k in names])
        e = np.array([float(measurements[k]["relative_error"]) for k in names])
        return cls(tuple(input_names), np.asarray(lower, float), np.asarray(upper, float),
                   tuple(names), z, scale * e * np.abs(z))

    @property
    def d(self) -> int:
        return len(self.input_names)

    @property
    def m(self) -> int:
        return len(self.output_names)

    def to_unit(self, x: np.ndarray) -> np.ndarray:
        """Inputs ``(B, d)`` in their units -> the unit box."""
        return (np.asarray(x, float) - self.lower) / (self.upper - self.lower)

    def from_unit(self, u: np.ndarray) -> np.ndarray:
        """Unit-box points ``(B, d)`` -> inputs in their units."""
        return self.lower + np.asarray(u, float) * (self.upper - self.lower)


# ----------------------------------------------------------------------------- settings


def _as_schedule(value: Any) -> tuple:
    if isinstance(value, (list, tuple)):
        return tuple(value)
    return (value,)


@dataclass(frozen=True)
class HistoryMatchingSettings:
    """Settings of the waves (the ``history_matching`` section of a study).

    * ``runs_per_wave``: runs of each wave after wave 0 (>= 1);
    * ``initial_runs``: runs of wave 0, the Sobol' design (None: ``runs_per_wave``; >= 2);
    * ``max_waves``: waves at most, wave 0 included (>= 1);
    * ``threshold``: implausibility cut-off (> 0), or one per wave from wave 1 on (a list,
      its last entry repeated);
    * ``rule``: ``max``, ``second_max`` or ``third_max`` (the rank of ``I_k`` that must be
      below the threshold), or one per wave like ``threshold``;
    * ``discrepancy``: model discrepancy sd relative to ``|z_k|`` (>= 0);
    * ``observation_sd_scale``: ``σ_obs`` in half-widths ``e·|z|`` of the measurements'
      uniform errors, for :meth:`MatchingProblem.from_relative_errors` (> 0; 1: the
      posterior's likelihood sd; ``1/√3 ≈ 0.577``: the uniform error's own sd);
    * ``pool_size``: points of the uniform reference sample of the prior box (>= 64);
    * ``candidates``: NROY points each wave is picked from (>= runs_per_wave);
    * ``cloud_scale``: sd of the Gaussian clouds, relative to the NROY points' own sd per
      input (> 0);
    * ``stop_ratio``: stop when ``σ_emu/σ_obs`` inside NROY is at most this for every
      output (>= 0; 0 never stops for it);
    * ``min_shrink``: stop when the NROY share fell by less than this fraction of itself
      in a wave (in [0, 1); 0 never stops for it);
    * ``selection``: ``kmeans``, ``maximin`` or ``random``;
    * ``kernel``: ``shared`` or ``per_output``;
    * ``fit_points``: runs the hyperparameters are fitted on at most (>= 8);
    * ``seed``: seeds the Sobol' designs, clouds and selection.
    """

    runs_per_wave: int = 100
    initial_runs: int | None = None
    max_waves: int = 5
    threshold: float | tuple[float, ...] = 3.0
    rule: str | tuple[str, ...] = "second_max"
    discrepancy: float = 0.0
    observation_sd_scale: float = 1.0
    pool_size: int = 65536
    candidates: int = 4096
    cloud_scale: float = 0.5
    stop_ratio: float = 0.1
    min_shrink: float = 0.05
    selection: str = "kmeans"
    kernel: str = "shared"
    fit_points: int = 400
    seed: int = 0

    def __post_init__(self) -> None:
        def bad(name: str, allowed: str) -> ValueError:
            return ValueError(f"config field history_matching.{name}: "
                              f"{getattr(self, name)!r} is not allowed; {allowed}")

        def integer(name: str, minimum: int) -> None:
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)) \
                    or value < minimum:
                raise bad(name, f"allowed are integers >= {minimum}")
            object.__setattr__(self, name, int(value))

        def number(name: str, low: float, low_open: bool, high: float = math.inf,
                   high_open: bool = True) -> None:
            value = getattr(self, name)
            ok = not isinstance(value, bool) and isinstance(value, (int, float, np.number))
            if ok:
                value = float(value)
                ok = (math.isfinite(value) and (value > low if low_open else value >= low)
                      and (value < high if high_open else value <= high))
            if not ok:
                interval = (f"{'(' if low_open else '['}{low:g}, "
                            f"{high:g}{')' if high_open else ']'}")
                raise bad(name, f"allowed are numbers in {interval}")
            object.__setattr__(self, name, value)

        integer("runs_per_wave", 1)
        if self.initial_runs is not None:
            integer("initial_runs", 2)
        integer("max_waves", 1)
        integer("pool_size", 64)
        integer("candidates", 1)
        integer("fit_points", 8)
        integer("seed", 0)
        if self.candidates < self.runs_per_wave:
            raise bad("candidates", f"allowed are integers >= runs_per_wave "
                                    f"({self.runs_per_wave})")
        thresholds = _as_schedule(self.threshold)
        if not thresholds or any(isinstance(t, bool) or not isinstance(t, (int, float))
                                 or not math.isfinite(t) or t <= 0 for t in thresholds):
            raise bad("threshold", "allowed are a positive number or a non-empty list of them")
        object.__setattr__(self, "threshold", tuple(float(t) for t in thresholds)
                           if isinstance(self.threshold, (list, tuple)) else float(thresholds[0]))
        rules = _as_schedule(self.rule)
        if not rules or any(r not in RULES for r in rules):
            raise bad("rule", f"allowed are {list(RULES)} or a non-empty list of them")
        if isinstance(self.rule, list):
            object.__setattr__(self, "rule", tuple(rules))
        number("discrepancy", 0.0, False)
        number("observation_sd_scale", 0.0, True)
        number("cloud_scale", 0.0, True)
        number("stop_ratio", 0.0, False)
        number("min_shrink", 0.0, False, 1.0, True)
        if self.selection not in SELECTIONS:
            raise bad("selection", f"allowed are {list(SELECTIONS)}")
        if self.kernel not in KERNELS:
            raise bad("kernel", f"allowed are {list(KERNELS)}")

    @classmethod
    def from_dict(cls, section: dict[str, Any] | None) -> HistoryMatchingSettings:
        """From a config section; an unknown key is a ValueError naming it."""
        section = dict(section or {})
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(section) - known)
        if unknown:
            raise ValueError(f"config field history_matching.{unknown[0]}: unknown setting; "
                             f"allowed are {sorted(known)}")
        return cls(**section)

    @property
    def wave0_runs(self) -> int:
        return self.runs_per_wave if self.initial_runs is None else self.initial_runs

    def threshold_of(self, wave: int) -> float:
        """The threshold of the NROY wave ``wave`` is drawn from (wave 0: that of wave 1)."""
        schedule = _as_schedule(self.threshold)
        return float(schedule[min(max(wave - 1, 0), len(schedule) - 1)])

    def rule_of(self, wave: int) -> str:
        """The rule of the NROY wave ``wave`` is drawn from (wave 0: that of wave 1)."""
        schedule = _as_schedule(self.rule)
        return str(schedule[min(max(wave - 1, 0), len(schedule) - 1)])


def check_rule(rule: str, m: int) -> int:
    """The rank of ``rule`` (:data:`RULES`); a ValueError when it needs more than ``m``
    outputs."""
    if rule not in RULES:
        raise ValueError(f"config field history_matching.rule: {rule!r} is not one of "
                         f"{list(RULES)}")
    rank = RULES[rule]
    if rank > m:
        raise ValueError(f"config field history_matching.rule: {rule!r} needs at least "
                         f"{rank} measured outputs, the problem has {m}")
    return rank


# ----------------------------------------------------------------------------- implausibility


def implausibility(
    observed: np.ndarray, mean: np.ndarray, emulator_sd: np.ndarray | float,
    observation_sd: np.ndarray, discrepancy_sd: np.ndarray | float = 0.0,
) -> np.ndarray:
    """``I = |z − E[f(x)]| / sqrt(σ_obs² + σ_emu² + σ_disc²)`` per point and output.

    ``mean``, ``emulator_sd`` ``(B, m)`` (or broadcastable; ``emulator_sd`` 0 for the model's
    own outputs), ``observed``, ``observation_sd``, ``discrepancy_sd`` ``(m,)``, all in the
    outputs' units. Returns ``(B, m)``, dimensionless; a NaN mean (a failed run) gives
    ``inf``.
    """
    mean = np.atleast_2d(np.asarray(mean, float))
    variance = (np.square(observation_sd) + np.square(emulator_sd)
                + np.square(discrepancy_sd))
    value = np.abs(np.asarray(observed, float) - mean) / np.sqrt(variance)
    return np.where(np.isnan(value), np.inf, value)


def rule_implausibility(values: np.ndarray, rule: str) -> np.ndarray:
    """The largest (``max``), second- or third-largest ``I_k`` of each row of ``values``
    ``(B, m)``: ``(B,)``."""
    values = np.atleast_2d(values)
    rank = check_rule(rule, values.shape[1])
    return -np.partition(-values, rank - 1, axis=1)[:, rank - 1]


def nroy_mask(values: np.ndarray, threshold: float, rule: str) -> np.ndarray:
    """Whether each row of implausibilities ``(B, m)`` is not ruled out: its
    :func:`rule_implausibility` below ``threshold``."""
    return rule_implausibility(values, rule) < threshold


# ----------------------------------------------------------------------------- the emulator


#: Beyond this ``r = √5·distance/length`` the Matérn-5/2 correlation (below 3e-15) is set
#: to 0: no subnormal numbers, which slow the BLAS by orders of magnitude.
_FAR = 40.0


def _matern52(squared: np.ndarray) -> np.ndarray:
    r = np.sqrt(5.0 * squared)
    return np.where(r < _FAR, (1.0 + r + r * r / 3.0) * np.exp(-np.minimum(r, _FAR)), 0.0)


def _scaled_squared_distance(a: np.ndarray, b: np.ndarray, lengths: np.ndarray) -> np.ndarray:
    a = a / lengths
    b = b / lengths
    squared = (np.einsum("ij,ij->i", a, a)[:, None] + np.einsum("ij,ij->i", b, b)[None, :]
               - 2.0 * a @ b.T)
    return np.maximum(squared, 0.0)


def _inverse_from_cholesky(chol: np.ndarray) -> np.ndarray:
    inverse_lower = solve_triangular(chol, np.eye(len(chol)), lower=True, check_finite=False)
    return inverse_lower.T @ inverse_lower


@dataclass(eq=False)
class _GaussianProcess:
    """The residual GP of some outputs (``columns``) sharing one correlation."""

    columns: list[int]
    lengths: np.ndarray  # (d,) on the unit box
    nugget: float  # relative to the signal variance
    train: np.ndarray  # (N, d) unit box
    weights: np.ndarray  # (N, c): C⁻¹ residuals
    chol: np.ndarray  # (N, N): lower Cholesky factor of C
    variance: np.ndarray  # (c,): signal variances (the outputs' units squared)
    log_likelihood: float
    iterations: int


def _negative_log_likelihood(theta: np.ndarray, differences: np.ndarray,
                             residuals: np.ndarray) -> tuple[float, np.ndarray]:
    """Concentrated negative log marginal likelihood of residuals ``(N, c)`` sharing the
    correlation of log length scales and log nugget ``theta``, and its gradient."""
    d = differences.shape[2]
    lengths = np.exp(theta[:d])
    nugget = math.exp(theta[d])
    n, c = residuals.shape
    squared = differences @ (1.0 / lengths**2)
    r = np.sqrt(5.0 * squared)
    e = np.where(r < _FAR, np.exp(-np.minimum(r, _FAR)), 0.0)
    corr = (1.0 + r + r * r / 3.0) * e
    corr[np.diag_indices(n)] += nugget + _JITTER
    try:
        chol = np.linalg.cholesky(corr)
    except np.linalg.LinAlgError:
        return 1e30, np.zeros_like(theta)
    inverse = _inverse_from_cholesky(chol)
    weights = inverse @ residuals
    variance = np.maximum(np.einsum("ij,ij->j", residuals, weights) / n, 1e-300)
    value = 0.5 * n * float(np.sum(np.log(variance))) + c * float(np.sum(np.log(np.diag(chol))))
    # d(log L) = 1/2 tr(W dC), W = Σ_j w_j w_jᵀ/s_j² − c C⁻¹
    w = (weights / variance) @ weights.T - c * inverse
    slope = w * ((5.0 / 3.0) * (1.0 + r) * e)
    gradient = np.empty_like(theta)
    gradient[:d] = -0.5 * np.einsum("ij,ijk->k", slope, differences) / lengths**2
    gradient[d] = -0.5 * float(np.trace(w)) * nugget
    return value, gradient


def _fit_gp(unit: np.ndarray, residuals: np.ndarray, columns: list[int],
            fit_rows: np.ndarray) -> _GaussianProcess:
    n, d = unit.shape
    subset = unit[fit_rows]
    differences = np.square(subset[:, None, :] - subset[None, :, :])
    start = np.r_[np.full(d, math.log(0.5 * math.sqrt(d))), math.log(1e-4)]
    bounds = [_LOG_LENGTH_BOUNDS] * d + [_LOG_NUGGET_BOUNDS]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        found = minimize(_negative_log_likelihood, start, args=(differences, residuals[fit_rows]),
                         jac=True, method="L-BFGS-B", bounds=bounds,
                         options={"maxiter": 200})
    lengths = np.exp(found.x[:d])
    nugget = math.exp(found.x[d])
    corr = _matern52(_scaled_squared_distance(unit, unit, lengths))
    corr[np.diag_indices(n)] += nugget + _JITTER
    chol = np.linalg.cholesky(corr)
    weights = cho_solve((chol, True), residuals, check_finite=False)
    variance = np.maximum(np.einsum("ij,ij->j", residuals, weights) / n, 1e-300)
    return _GaussianProcess(columns, lengths, nugget, unit.copy(), weights, chol, variance,
                            -float(found.fun), int(found.nit))


@dataclass(eq=False)
class WaveEmulator:
    """Gaussian-process emulators of the measured outputs (module docstring).

    ``predict(x)`` with ``x`` ``(B, d)`` in the inputs' units (the columns of
    ``problem.input_names``) returns the predictive mean and sd ``(B, m)`` in the outputs'
    units: the signature of :data:`metacirc.analysis.posterior.Predictor`.
    """

    problem: MatchingProblem
    trend: np.ndarray  # (d + 1, m): intercept and slopes on the unit box
    processes: list[_GaussianProcess]
    training_runs: int
    kernel: str
    seconds: float = 0.0
    _max_sd: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        sd = np.empty(self.problem.m)
        for gp in self.processes:
            sd[gp.columns] = np.sqrt(gp.variance * (1.0 + gp.nugget))
        self._max_sd = sd

    @property
    def max_sd(self) -> np.ndarray:
        """The largest predictive sd each output can have (its prior sd), ``(m,)``."""
        return self._max_sd

    def _trend(self, unit: np.ndarray) -> np.ndarray:
        return self.trend[0] + unit @ self.trend[1:]

    def mean_unit(self, unit: np.ndarray) -> np.ndarray:
        """Predictive means ``(B, m)`` at unit-box points ``(B, d)``."""
        return self.predict_unit(unit, sd=False)[0]

    def predict_unit(self, unit: np.ndarray, sd: bool = True
                     ) -> tuple[np.ndarray, np.ndarray | None]:
        """Predictive means and sds ``(B, m)`` (sd None when ``sd`` is False) at unit-box
        points ``(B, d)``, in chunks of rows."""
        unit = np.atleast_2d(np.asarray(unit, float))
        mean = np.empty((len(unit), self.problem.m))
        spread = np.empty_like(mean) if sd else None
        for first in range(0, len(unit), _CHUNK):
            rows = slice(first, first + _CHUNK)
            block = unit[rows]
            mean[rows] = self._trend(block)
            for gp in self.processes:
                k = _matern52(_scaled_squared_distance(block, gp.train, gp.lengths))
                mean[rows, gp.columns] += k @ gp.weights
                if spread is not None:  # kᵀC⁻¹k as |L⁻¹k|²: the explicit inverse loses digits
                    solved = solve_triangular(gp.chol, k.T, lower=True, check_finite=False)
                    reduction = np.einsum("ij,ij->j", solved, solved)
                    share = np.clip(1.0 - reduction, 0.0, 1.0)
                    spread[rows, gp.columns] = np.sqrt(
                        (share[:, None] + gp.nugget) * gp.variance[None, :])
        return mean, spread

    def predict(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Predictive means and sds ``(B, m)`` (outputs' units) at inputs ``(B, d)``."""
        mean, spread = self.predict_unit(self.problem.to_unit(x))
        assert spread is not None
        return mean, spread

    def hyperparameters(self) -> pd.DataFrame:
        """One row per output: its length scales (unit box, one column per input), nugget
        (relative to the signal variance), signal sd (output's unit) and fit iterations."""
        rows = []
        for gp in self.processes:
            for j, column in enumerate(gp.columns):
                rows.append({"output": self.problem.output_names[column],
                             **{f"length_{n}": float(v) for n, v in
                                zip(self.problem.input_names, gp.lengths, strict=True)},
                             "nugget": gp.nugget, "signal_sd": float(np.sqrt(gp.variance[j])),
                             "iterations": gp.iterations})
        return pd.DataFrame(rows)


def fit_emulator(x: np.ndarray, y: np.ndarray, problem: MatchingProblem, kernel: str = "shared",
                 fit_points: int = 400) -> WaveEmulator:
    """Fit :class:`WaveEmulator` on successful runs: inputs ``x`` ``(N, d)`` (their units),
    outputs ``y`` ``(N, m)`` (finite; the measured outputs in ``problem`` order).

    The hyperparameters are fitted on the ``fit_points`` runs with the smallest largest
    ``|y_k − z_k|/σ_obs,k`` (all runs when fewer), by L-BFGS-B from length scales
    ``0.5·√d`` and nugget 1e-4; deterministic.
    """
    if kernel not in KERNELS:
        raise ValueError(f"config field history_matching.kernel: {kernel!r} is not one of "
                         f"{list(KERNELS)}")
    started = time.perf_counter()
    x = np.atleast_2d(np.asarray(x, float))
    y = np.atleast_2d(np.asarray(y, float))
    if x.shape[0] != y.shape[0] or x.shape[1] != problem.d or y.shape[1] != problem.m:
        raise ValueError(f"fit_emulator: x must be (N, {problem.d}) and y (N, {problem.m}), "
                         f"got {x.shape} and {y.shape}")
    if len(x) < 2:
        raise ValueError("history matching: fewer than 2 successful runs to fit the "
                         "emulators on")
    if not (np.isfinite(x).all() and np.isfinite(y).all()):
        raise ValueError("fit_emulator: inputs and outputs must be finite")
    unit = problem.to_unit(x)
    basis = np.hstack([np.ones((len(unit), 1)), unit])
    trend = np.linalg.lstsq(basis, y, rcond=None)[0]
    residuals = y - basis @ trend
    misfit = np.max(np.abs(y - problem.observed) / problem.observation_sd, axis=1)
    fit_rows = np.sort(np.argsort(misfit, kind="stable")[: min(len(unit), int(fit_points))])
    groups = [list(range(problem.m))] if kernel == "shared" else [[j] for j in range(problem.m)]
    processes = [_fit_gp(unit, residuals[:, columns], columns, fit_rows) for columns in groups]
    return WaveEmulator(problem, trend, processes, len(unit), kernel,
                        time.perf_counter() - started)


def emulator_implausibility(
    emulator: WaveEmulator, unit: np.ndarray, threshold: float, rule: str,
    discrepancy: float = 0.0,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Implausibilities ``(B, m)``, NROY mask ``(B,)`` and emulator sds ``(B, m)`` at
    unit-box points ``(B, d)``.

    Screened: a point whose implausibility with every output's largest possible sd
    (:attr:`WaveEmulator.max_sd`, a lower bound of ``I``) already rules it out gets that
    lower bound as ``I`` and NaN sds; the others get the exact predictive sd. The mask is
    exact either way.
    """
    problem = emulator.problem
    unit = np.atleast_2d(np.asarray(unit, float))
    discrepancy_sd = discrepancy * np.abs(problem.observed)
    mean = emulator.mean_unit(unit)
    values = implausibility(problem.observed, mean, emulator.max_sd, problem.observation_sd,
                            discrepancy_sd)
    spread = np.full_like(values, np.nan)
    maybe = nroy_mask(values, threshold, rule)
    if maybe.any():
        exact_mean, exact_sd = emulator.predict_unit(unit[maybe])
        assert exact_sd is not None
        spread[maybe] = exact_sd
        values[maybe] = implausibility(problem.observed, exact_mean, exact_sd,
                                       problem.observation_sd, discrepancy_sd)
    return values, nroy_mask(values, threshold, rule), spread


# ----------------------------------------------------------------------------- designs


def sobol_points(n: int, d: int, seed: int) -> np.ndarray:
    """``n`` points of a scrambled Sobol' sequence in ``[0, 1]^d`` (its first ``2^k``
    points when ``n`` is a power of two); seeded."""
    sampler = qmc.Sobol(d, scramble=True, rng=np.random.default_rng(seed))
    if n & (n - 1) == 0:
        return sampler.random_base2(int(n).bit_length() - 1)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # balance: not a power of two
        return sampler.random(n)


def _kmeans_select(points: np.ndarray, n: int, rng: np.random.Generator,
                   iterations: int = 25) -> np.ndarray:
    """Rows of ``points`` nearest the centres of a k-means partition into ``n`` clusters
    (k-means++ start, Lloyd iterations), one distinct row per centre."""
    k = len(points)
    first = int(rng.integers(k))
    centres = [points[first]]
    nearest = np.sum((points - points[first]) ** 2, axis=1)
    for _ in range(1, n):
        total = nearest.sum()
        pick = int(rng.choice(k, p=nearest / total)) if total > 0 else int(rng.integers(k))
        centres.append(points[pick])
        nearest = np.minimum(nearest, np.sum((points - points[pick]) ** 2, axis=1))
    centre = np.array(centres)
    norms = np.einsum("ij,ij->i", points, points)
    for _ in range(iterations):
        distance = norms[:, None] - 2.0 * points @ centre.T + np.einsum("ij,ij->i", centre,
                                                                       centre)[None, :]
        label = np.argmin(distance, axis=1)
        counts = np.bincount(label, minlength=n)
        sums = np.zeros_like(centre)
        np.add.at(sums, label, points)
        moved = np.where(counts[:, None] > 0, sums / np.maximum(counts, 1)[:, None], centre)
        if np.array_equal(moved, centre):
            break
        centre = moved
    chosen: list[int] = []
    taken = np.zeros(k, bool)
    distance = norms[:, None] - 2.0 * points @ centre.T + np.einsum("ij,ij->i", centre,
                                                                   centre)[None, :]
    for j in range(n):
        order = np.argsort(distance[:, j], kind="stable")
        row = next(int(r) for r in order if not taken[r])
        taken[row] = True
        chosen.append(row)
    return np.array(chosen, dtype=int)


def _maximin_select(points: np.ndarray, n: int, existing: np.ndarray,
                    rng: np.random.Generator) -> np.ndarray:
    """Greedy maximin: each pick is the row of ``points`` farthest from the runs so far
    (``existing``, unit box) and the rows already picked."""
    nearest = np.full(len(points), np.inf)
    for run in existing:
        nearest = np.minimum(nearest, np.sum((points - run) ** 2, axis=1))
    chosen: list[int] = []
    for _ in range(n):
        row = int(rng.integers(len(points))) if np.isinf(nearest).all() else int(
            np.argmax(nearest))
        chosen.append(row)
        nearest = np.minimum(nearest, np.sum((points - points[row]) ** 2, axis=1))
        nearest[row] = -1.0
    return np.array(chosen, dtype=int)


def select_spread(points: np.ndarray, n: int, selection: str, rng: np.random.Generator,
                  existing: np.ndarray | None = None) -> np.ndarray:
    """Indices of ``n`` rows of ``points`` ``(K, d)`` (unit box) spread over them
    (:data:`SELECTIONS`); all rows when ``K <= n``."""
    if selection not in SELECTIONS:
        raise ValueError(f"config field history_matching.selection: {selection!r} is not one "
                         f"of {list(SELECTIONS)}")
    if len(points) <= n:
        return np.arange(len(points))
    if selection == "random":
        return np.sort(rng.choice(len(points), size=n, replace=False))
    if selection == "maximin":
        return _maximin_select(points, n, np.empty((0, points.shape[1])) if existing is None
                               else existing, rng)
    return _kmeans_select(points, n, rng)


def _cloud(seeds: np.ndarray, n: int, scale: float, rng: np.random.Generator) -> np.ndarray:
    """``n`` points of Gaussian clouds around ``seeds`` (unit box), each around a random
    seed with sd ``scale`` times the seeds' sd per input (at least 0.005; 0.05 with one
    seed), those outside the box dropped."""
    spread = seeds.std(axis=0) if len(seeds) > 1 else np.full(seeds.shape[1], 0.05)
    spread = scale * np.maximum(spread, 0.005)
    points = seeds[rng.integers(len(seeds), size=n)] + spread * rng.normal(size=(n,
                                                                                 seeds.shape[1]))
    return points[np.all((points >= 0.0) & (points <= 1.0), axis=1)]


# ----------------------------------------------------------------------------- waves


@dataclass
class WaveProposal:
    """What :func:`propose_wave` returns.

    ``wave``: the index of the proposed wave; ``design``: its inputs (their units, columns
    ``problem.input_names`` plus ``wave``; empty when the waves stop); ``summary``: the
    wave's row of the waves table (:func:`propose_wave`); ``stop_reason``: one of
    :data:`STOP_REASONS`, or None to run the wave; ``emulator``: the emulator fitted on the
    runs so far (None for wave 0); ``nroy``: the NROY candidates (inputs in their units,
    ``rule_implausibility``, ``source`` = ``reference`` or ``cloud``).
    """

    wave: int
    design: pd.DataFrame
    summary: dict[str, Any]
    stop_reason: str | None
    emulator: WaveEmulator | None
    nroy: pd.DataFrame


def empty_runs(problem: MatchingProblem) -> pd.DataFrame:
    """A runs table with no rows: ``wave``, the inputs, the measured outputs, ``status``."""
    columns = {"wave": pd.Series(dtype=int),
               **{n: pd.Series(dtype=float) for n in (*problem.input_names,
                                                      *problem.output_names)},
               "status": pd.Series(dtype=str)}
    return pd.DataFrame(columns)


def _check_runs(runs: pd.DataFrame, problem: MatchingProblem) -> None:
    missing = [c for c in ("wave", *problem.input_names, *problem.output_names, "status")
               if c not in runs.columns]
    if missing:
        raise ValueError(f"history matching: the runs table lacks columns {missing}")


def _training_data(runs: pd.DataFrame, problem: MatchingProblem
                   ) -> tuple[np.ndarray, np.ndarray]:
    x = runs[list(problem.input_names)].to_numpy(float)
    y = runs[list(problem.output_names)].to_numpy(float)
    ok = (runs["status"].astype(str) == OK).to_numpy() & np.isfinite(y).all(axis=1) \
        & np.isfinite(x).all(axis=1)
    return x[ok], y[ok]


def _previous_share(history: pd.DataFrame | None, wave: int, rule: str,
                    threshold: float) -> float | None:
    if history is None or len(history) == 0:
        return None
    earlier = history[history["wave"] == wave - 1]
    if earlier.empty or wave - 1 < 1:
        return None
    row = earlier.iloc[-1]
    if float(row["threshold"]) != threshold or row["nroy_reference_points"] < _MIN_REFERENCE:
        return None
    value = row.get(f"nroy_share_{rule}")
    return None if value is None or not np.isfinite(value) else float(value)


def propose_wave(
    runs: pd.DataFrame | None, problem: MatchingProblem, settings: HistoryMatchingSettings,
    history: pd.DataFrame | None = None,
) -> WaveProposal:
    """The next wave's design from the runs so far (module docstring); deterministic.

    ``runs``: every run so far (:func:`empty_runs`'s columns; None or empty for wave 0),
    failed ones included with their status; ``history``: the waves table so far (for the
    NROY-shrink stop; without it that test is skipped).

    The summary row: ``wave``; ``runs`` (of this wave; 0 when stopping), ``runs_before``
    and ``training_runs`` (successful runs the emulator was fitted on); ``rule``,
    ``threshold``; ``nroy_share`` (share of the uniform reference sample of the prior box
    that is NROY by the rule; 1 for wave 0) and ``nroy_share_<rule>`` by each rule at the
    threshold; ``nroy_reference_points``; ``candidates`` and ``cloud_points`` (how many of
    them from the clouds); ``sd_ratio`` (the largest over outputs of the mean
    ``σ_emu/σ_obs`` over the NROY candidates) and ``sd_ratio_<output>``;
    ``emulator_seconds``, ``propose_seconds``; ``stop_reason`` ('' to go on).
    """
    started = time.perf_counter()
    runs = empty_runs(problem) if runs is None else runs
    _check_runs(runs, problem)
    wave = 0 if runs.empty else int(runs["wave"].max()) + 1
    rule, threshold = settings.rule_of(wave), settings.threshold_of(wave)
    check_rule(rule, problem.m)
    for scheduled in _as_schedule(settings.rule):
        check_rule(scheduled, problem.m)
    summary: dict[str, Any] = {"wave": wave, "runs": 0, "runs_before": len(runs),
                               "training_runs": 0, "rule": rule, "threshold": threshold}
    columns = list(problem.input_names)
    if wave == 0:
        unit = sobol_points(settings.wave0_runs, problem.d, settings.seed)
        design = pd.DataFrame(problem.from_unit(unit), columns=columns).assign(wave=0)
        summary.update({"runs": len(design), "nroy_share": 1.0,
                        **{f"nroy_share_{r}": 1.0 for r in RULES},
                        "nroy_reference_points": settings.pool_size, "candidates": 0,
                        "cloud_points": 0, "sd_ratio": np.nan,
                        **{f"sd_ratio_{o}": np.nan for o in problem.output_names},
                        "emulator_seconds": 0.0,
                        "propose_seconds": time.perf_counter() - started, "stop_reason": ""})
        return WaveProposal(0, design, summary, None, None,
                            pd.DataFrame(columns=[*columns, "rule_implausibility", "source"]))

    x, y = _training_data(runs, problem)
    emulator = fit_emulator(x, y, problem, settings.kernel, settings.fit_points)
    summary["training_runs"] = len(x)
    reference = sobol_points(settings.pool_size, problem.d, settings.seed + 1)
    values, inside, spread = emulator_implausibility(emulator, reference, threshold, rule,
                                                     settings.discrepancy)
    for name in RULES:
        summary[f"nroy_share_{name}"] = (float(np.mean(rule_implausibility(values, name)
                                                       < threshold))
                                         if RULES[name] <= problem.m else np.nan)
    summary["nroy_share"] = float(np.mean(inside))
    summary["nroy_reference_points"] = int(inside.sum())
    rng = np.random.default_rng([settings.seed, wave])
    candidates = reference[inside]
    candidate_values = values[inside]
    candidate_sd = spread[inside]
    if len(candidates) > settings.candidates:
        keep = np.sort(rng.choice(len(candidates), size=settings.candidates, replace=False))
        candidates, candidate_values, candidate_sd = (candidates[keep], candidate_values[keep],
                                                      candidate_sd[keep])
    source = ["reference"] * len(candidates)
    cloud_points = 0
    if len(candidates) < settings.candidates:
        _, run_inside, _ = emulator_implausibility(
            emulator, problem.to_unit(x), threshold, rule, settings.discrepancy)
        seeds = np.vstack([candidates, problem.to_unit(x)[run_inside]])
        for _ in range(_CLOUD_ROUNDS):
            if len(seeds) == 0 or len(candidates) >= settings.candidates:
                break
            wanted = settings.candidates - len(candidates)
            cloud = _cloud(seeds, min(max(8 * wanted, 1024), settings.pool_size),
                           settings.cloud_scale, rng)
            if len(cloud) == 0:
                continue
            cloud_values, cloud_inside, cloud_sd = emulator_implausibility(
                emulator, cloud, threshold, rule, settings.discrepancy)
            accepted = np.flatnonzero(cloud_inside)[:wanted]
            candidates = np.vstack([candidates, cloud[accepted]])
            candidate_values = np.vstack([candidate_values, cloud_values[accepted]])
            candidate_sd = np.vstack([candidate_sd, cloud_sd[accepted]])
            source += ["cloud"] * len(accepted)
            cloud_points += len(accepted)
            seeds = np.vstack([seeds, cloud[accepted]])
    summary["candidates"] = len(candidates)
    summary["cloud_points"] = cloud_points
    if len(candidates):
        ratio = np.mean(candidate_sd / problem.observation_sd, axis=0)
    else:
        ratio = np.full(problem.m, np.nan)
    summary["sd_ratio"] = float(np.max(ratio)) if len(candidates) else np.nan
    for name, value in zip(problem.output_names, ratio, strict=True):
        summary[f"sd_ratio_{name}"] = float(value)
    summary["emulator_seconds"] = emulator.seconds
    nroy = pd.DataFrame(problem.from_unit(candidates) if len(candidates) else
                        np.empty((0, problem.d)), columns=columns)
    nroy["rule_implausibility"] = (rule_implausibility(candidate_values, rule)
                                   if len(candidates) else np.empty(0))
    nroy["source"] = source

    stop: str | None = None
    previous = _previous_share(history, wave, rule, threshold)
    # the convergence stops wait until the last wave was drawn with the schedule's last
    # rule and threshold (at least one wave inside NROY)
    settled = wave - 1 >= max(len(_as_schedule(settings.rule)),
                              len(_as_schedule(settings.threshold)))
    if len(candidates) == 0:
        stop = "nroy_empty"
    elif wave >= settings.max_waves:
        stop = "max_waves"
    elif settled and settings.stop_ratio > 0 and summary["sd_ratio"] <= settings.stop_ratio:
        stop = "emulator_converged"
    elif (settled and settings.min_shrink > 0 and previous is not None
          and summary["nroy_reference_points"] >= _MIN_REFERENCE
          and summary["nroy_share"] >= (1.0 - settings.min_shrink) * previous):
        stop = "nroy_stable"
    if stop is None:
        picked = select_spread(candidates, settings.runs_per_wave, settings.selection, rng,
                               problem.to_unit(runs[columns].to_numpy(float)))
        design = pd.DataFrame(problem.from_unit(candidates[picked]), columns=columns)
        design["wave"] = wave
        summary["runs"] = len(design)
    else:
        design = pd.DataFrame(columns=[*columns, "wave"])
    summary["propose_seconds"] = time.perf_counter() - started
    summary["stop_reason"] = stop or ""
    return WaveProposal(wave, design, summary, stop, emulator, nroy)


def zero_d_shares(outputs: np.ndarray, status: Sequence[str], problem: MatchingProblem,
                  threshold: float, rule: str, discrepancy: float = 0.0) -> dict[str, float]:
    """Share of runs whose own outputs ``(B, m)`` (emulator sd 0) are non-implausible on
    every output (``nonimplausible_all``) and by ``rule`` (``nonimplausible_rule``), and
    the share of failed runs (``failed``); a failed run counts as implausible."""
    outputs = np.atleast_2d(np.asarray(outputs, float))
    if len(outputs) == 0:
        return {"nonimplausible_all": np.nan, "nonimplausible_rule": np.nan, "failed": np.nan}
    ok = np.asarray(status, dtype=str) == OK
    values = implausibility(problem.observed, outputs, 0.0, problem.observation_sd,
                            discrepancy * np.abs(problem.observed))
    values[~ok] = np.inf
    return {"nonimplausible_all": float(np.mean(nroy_mask(values, threshold, "max"))),
            "nonimplausible_rule": float(np.mean(nroy_mask(values, threshold, rule))),
            "failed": float(np.mean(~ok))}


def record_wave(
    runs: pd.DataFrame | None, proposal: WaveProposal, simulated: pd.DataFrame,
    problem: MatchingProblem, settings: HistoryMatchingSettings,
    simulate_seconds: float = np.nan,
) -> tuple[pd.DataFrame, dict[str, Any]]:
    """Append a wave's simulated runs to the runs table; return it and the wave's completed
    summary row.

    ``simulated``: one row per design row, in its order, with the measured outputs and
    ``status`` (other columns, e.g. ``reason``, are kept). The row gains
    ``failed_runs``, ``nonimplausible_all_0d`` and ``nonimplausible_rule_0d`` (shares of the
    wave's runs that are non-implausible on their own outputs, :func:`zero_d_shares`, at
    the wave's threshold and rule) and ``simulate_seconds``.
    """
    runs = empty_runs(problem) if runs is None else runs
    if len(simulated) != len(proposal.design):
        raise ValueError(f"history matching: wave {proposal.wave} has {len(proposal.design)} "
                         f"runs but {len(simulated)} simulated rows")
    missing = [c for c in (*problem.output_names, "status") if c not in simulated.columns]
    if missing:
        raise ValueError(f"history matching: the simulated runs lack columns {missing}")
    extra = simulated.drop(columns=[c for c in simulated.columns
                                    if c in proposal.design.columns], errors="ignore")
    wave_runs = pd.concat([proposal.design.reset_index(drop=True),
                           extra.reset_index(drop=True)], axis=1)
    wave_runs["wave"] = proposal.wave
    wave_runs["status"] = wave_runs["status"].astype(str)
    table = wave_runs if runs.empty else pd.concat([runs, wave_runs], ignore_index=True)
    shares = zero_d_shares(wave_runs[list(problem.output_names)].to_numpy(float),
                           wave_runs["status"], problem, proposal.summary["threshold"],
                           proposal.summary["rule"], settings.discrepancy)
    row = {**proposal.summary, "failed_runs": int((wave_runs["status"] != OK).sum()),
           "nonimplausible_all_0d": shares["nonimplausible_all"],
           "nonimplausible_rule_0d": shares["nonimplausible_rule"],
           "simulate_seconds": simulate_seconds}
    return table.reset_index(drop=True), row


@dataclass
class HistoryMatchingResult:
    """What :func:`history_match` returns: ``runs`` (every run: ``wave``, inputs, outputs,
    ``status`` and the simulator's other columns), ``waves`` (one row per proposal:
    :func:`propose_wave`'s and :func:`record_wave`'s columns; the last row is the stopping
    proposal, with ``runs`` 0), ``final`` (the stopping proposal: its ``emulator`` is the
    last wave's, fitted on every run; its ``nroy`` the NROY candidates), ``stop_reason``,
    ``seconds`` (wall time)."""

    runs: pd.DataFrame
    waves: pd.DataFrame
    final: WaveProposal
    stop_reason: str
    seconds: float


def history_match(
    simulate: Callable[[pd.DataFrame], pd.DataFrame], problem: MatchingProblem,
    settings: HistoryMatchingSettings, runs: pd.DataFrame | None = None,
    history: pd.DataFrame | None = None,
    progress: Callable[[dict[str, Any]], None] | None = None,
) -> HistoryMatchingResult:
    """Run waves until a stopping rule: propose (:func:`propose_wave`), simulate, record
    (:func:`record_wave`).

    ``simulate(design)`` takes a table of the inputs (``problem.input_names``, their units)
    and returns, row for row, the measured outputs and ``status``; ``runs`` and ``history``:
    the runs and waves table already made (to resume); ``progress`` is called with each
    completed row.
    """
    started = time.perf_counter()
    table = empty_runs(problem) if runs is None else runs.copy()
    rows: list[dict[str, Any]] = [] if history is None else history.to_dict(orient="records")
    while True:
        history = pd.DataFrame(rows) if rows else None
        proposal = propose_wave(table, problem, settings, history)
        if proposal.stop_reason is not None:
            rows.append({**proposal.summary, "failed_runs": 0,
                         "nonimplausible_all_0d": np.nan, "nonimplausible_rule_0d": np.nan,
                         "simulate_seconds": 0.0})
            if progress is not None:
                progress(rows[-1])
            break
        begun = time.perf_counter()
        simulated = simulate(proposal.design[list(problem.input_names)].copy())
        table, row = record_wave(table, proposal, simulated, problem, settings,
                                 time.perf_counter() - begun)
        rows.append(row)
        if progress is not None:
            progress(row)
    return HistoryMatchingResult(table, pd.DataFrame(rows), proposal,
                                 str(proposal.stop_reason), time.perf_counter() - started)
