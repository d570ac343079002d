"""Polynomial chaos expansion (PCE): one expansion per output, each with its own basis.

The inputs are taken as independent and uniform on their sampling bounds; the basis is the
tensor product of the Legendre polynomials orthonormal for that distribution (OpenTURNS'
``OrthogonalProductPolynomialFactory`` of ``StandardDistributionPolynomialFactory``),
truncated by a hyperbolic (q-norm) rule (``HyperbolicAnisotropicEnumerateFunction``;
``LinearEnumerateFunction`` for q = 1, the same terms enumerated much faster). Outputs are
expanded untransformed, so the Sobol' indices read from
:attr:`PolynomialChaosSurrogate.chaos_results` are those of the physical output.

Model selection, per output. A candidate basis is a q of ``q_values`` and a degree k: the
first ``getStrataCumulatedCardinal(k)`` terms P of the q-enumeration (all terms of q-norm
at most k), k = 1 ... ``max_degree``, P at most ``max_basis_size``. The candidate of
smallest corrected leave-one-out (LOO) error over all q and k wins. How a candidate is
fitted depends on the ratio n / P of training points to basis terms:

* ``n / P >= lars_max_ratio``: ordinary least squares on the whole truncated basis, the
  corrected LOO error in closed form from the hat-matrix diagonal. The candidates of one q
  are nested (each is a prefix of the next), so one Cholesky factorisation of the normal
  equations of the largest scores every degree of that q for every output at once (the
  Gram matrix of an orthonormal basis sampled at n >= 4 P points is well conditioned).
* ``n / P < lars_max_ratio`` and ``P <= lars_max_ratio * n``: sparse selection by LARS
  with the corrected LOO criterion, and the selected terms refitted by least squares.
  The selection is that of OpenTURNS' ``LeastSquaresMetaModelSelection`` with ``LARS()``
  and ``CorrectedLeaveOneOut()`` (what ``LeastSquaresMetaModelSelectionFactory`` runs
  inside ``FunctionalChaosAlgorithm``), computed by :func:`_lars_path`: plain LAR on the
  candidate basis (the constant enters first), each step's active set scored by the
  corrected LOO error of its least-squares fit, the path stopped as OpenTURNS stops it
  (see ``_MAXIMUM_ERROR_FACTOR``), and the step of smallest error kept. It selects the
  terms OpenTURNS selects, with LOO errors equal to rounding (tested against OpenTURNS).
  OpenTURNS refactorises the active set and recomputes its leverages at every step
  (O(n k^2) for k active terms, k up to n); here the inverse Cholesky factor, the
  leverages and the residual grow by one term per step (O((n + P) k)) and one Gram matrix
  serves every output: on Model 1 at 500 points (a basis of 1,348 terms) one output's
  selection takes 0.04-0.09 s instead of 1.6-3.7 s, and the whole PCE fit at 500 points
  1.9 s instead of 65 s (Model 2: 1.8 s, 52 s; Model 3: 0.5 s, 11 s; one core,
  ``benchmarks/bench_pce_lars.py``). LARS runs once per output and candidate basis; the
  search below was set when OpenTURNS' selection took seconds and is kept, so that the
  same candidates are scored: LARS is tried only up to ``lars_max_train`` points; per
  output and q only while the degree keeps lowering the LOO error (the search of that q
  stops after two degrees without improvement); not on a basis scored already under
  another q; and, once n x P exceeds 1e5, only on bases at least twice the last one LARS
  scored for that q
  (consecutive strata often add a few pure terms). Bases over ``lars_max_ratio * n``
  terms are not tried: LARS keeps fewer than n terms, and searching a much larger basis
  adds selection noise (on Model 1 at 100 points, LARS on 1,825 terms reached Q² 0.82
  where bases of 200-550 terms gave 0.95).
  Beyond ``lars_max_train`` least squares replaces LARS on the bases with
  ``1.5 <= n / P < lars_max_ratio`` (bases over n / 1.5 terms are skipped): n is then
  large against the bases where sparse selection would pay, and the corrected LOO error
  penalises a basis too large for the sample.

The corrected LOO error is relative: ``mean((r_i / (1 - h_i))^2) / var(y) * T`` with the
residuals ``r``, the leverages ``h``, the unbiased variance of ``y`` and Chapelle's
correction ``T = n / (n - P) * (1 + trace(C^-1) / n)``, ``C = Psi^T Psi / n``, as
OpenTURNS' ``CorrectedLeaveOneOut``; ``1 - loo_error`` estimates the test Q².

Truncation (``truncation_threshold``): in the chosen expansion, terms whose coefficient is
smaller in magnitude than ``truncation_threshold`` times the largest non-constant
coefficient are removed (the significance rule of ``ot.CleaningStrategy``, applied once).
The other coefficients are kept as fitted: the basis being orthonormal, dropping a term of
relative size 1e-4 moves the prediction by about that fraction of the output's spread.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache
from pathlib import Path
from typing import Any, ClassVar

import numpy as np
import openturns as ot
import scipy.linalg

from metacirc.io import atomic_path
from metacirc.surrogates.base import Surrogate, SurrogateInputError
from metacirc.surrogates.files import reading, write_npz
from metacirc.surrogates.threads import limit_threads

STATE_FILE = "pce.npz"

#: how the LARS path is stopped and scored, as OpenTURNS' ``LeastSquaresMetaModelSelection``
#: with ``ot.LARS()`` and ``ot.CorrectedLeaveOneOut()`` stops it with these ``ResourceMap``
#: values: once more than ``_SMALL_BASIS_SIZE`` terms are active, a step whose LOO error is
#: not below the best so far ends the path if that error exceeds ``_MAXIMUM_ERROR_FACTOR``
#: times the best (OpenTURNS' default is 2; 1.2 halved its cost on Model 1 at 500 points
#: with the same terms selected) or exceeds ``_MAXIMUM_ERROR`` (relative error 0.5, i.e.
#: Q² 0.5). LARS itself stops after min(P, n - 1) steps or once the L1 norm of its
#: coefficients stops changing (relative change <= ``_MAXIMUM_RELATIVE_CONVERGENCE``,
#: OpenTURNS' default: the smallest positive double, so only an exactly unchanged norm).
_MAXIMUM_ERROR_FACTOR = 1.2
_MAXIMUM_ERROR = 0.5
_SMALL_BASIS_SIZE = 10
_MAXIMUM_RELATIVE_CONVERGENCE = float(np.finfo(float).tiny)

#: consecutive degrees without a lower LOO error after which the LARS search of an output
#: stops (for one q): the error need not fall at every degree, e.g. for an output even in
#: an input, where odd degrees add little
_PATIENCE = 2

#: a costly LARS candidate is scored only if its basis is at least this many times the
#: last one scored for the same q (consecutive q-strata often add only a few pure terms);
#: a candidate is costly when n x P exceeds _LARS_CHEAP_WORK (OpenTURNS' LARS then took
#: seconds; the rule is kept so that the candidates scored stay those it was tuned with)
_LARS_GROWTH = 2.0
_LARS_CHEAP_WORK = 100_000

#: without LARS (n > lars_max_train), least squares is also fitted on bases down to this
#: ratio n / P; the corrected LOO error, exact for least squares, penalises the large ones
_LEAST_SQUARES_MIN_RATIO = 1.5

#: samples processed at once when computing leverages, LOO residuals and predictions
_CHUNK = 4096

STRATEGIES = ("least_squares", "lars")


@dataclass
class _Expansion:
    """The expansion of one output: its terms and coefficients, and the candidate it won as."""

    q: float
    degree: int
    basis_size: int
    strategy: str
    loo_error: float
    terms: np.ndarray  # multi-indices (k, d) of the terms kept
    coefficients: np.ndarray  # (k,), physical output unit


class PolynomialChaosSurrogate(Surrogate):
    """Polynomial chaos expansions (OpenTURNS) of every output, untransformed.

    Settings: ``max_degree`` (highest degree tried), ``q_values`` (q-norms of the
    hyperbolic truncation, in (0, 1]), ``lars_max_ratio`` (n / P below which LARS selects
    terms), ``lars_max_train`` (largest n for which LARS is tried), ``max_basis_size``
    (largest candidate basis), ``truncation_threshold`` (relative coefficient size below
    which a term is dropped).

    After fitting, :attr:`chaos_results` holds one ``ot.FunctionalChaosResult`` per output
    (order of ``output_names``), for ``ot.FunctionalChaosSobolIndices``. Their basis is the
    linearly enumerated product basis (whatever q won) and their input distribution the
    uniform one on the bounds. ``info["outputs"][name]`` records the chosen ``degree``,
    ``q``, ``basis_size`` (terms of the candidate basis), ``terms`` (terms kept),
    ``strategy`` (``"least_squares"`` or ``"lars"``) and ``loo_error`` (corrected LOO
    error of the candidate, relative to the output variance); ``info["candidates"]``
    counts the (q, degree) bases scored.
    """

    method: ClassVar[str] = "pce"

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        d, m = len(self.inputs), len(self.output_names)
        self.chaos_results: list[ot.FunctionalChaosResult] = []
        self._expansions: list[_Expansion] = []
        self._terms = np.zeros((0, d), dtype=np.int64)  # union of the outputs' terms
        self._coefficients = np.zeros((0, m))  # (union terms, outputs)
        self._x_train = np.zeros((0, d))
        self._y_train = np.zeros((0, m))

    # ------------------------------------------------------------------ fit
    def _fit(self, x: np.ndarray, y: np.ndarray) -> None:
        limit_threads(self.threads)
        settings = self._checked_settings()
        z = self._standard(x)
        n, m = y.shape
        d = len(self.inputs)
        fixed = [p.name for p, spread in zip(self.inputs, np.ptp(x, axis=0), strict=True)
                 if spread == 0.0]  # fmt: skip
        if fixed:
            raise SurrogateInputError(
                f"pce: input(s) {fixed} take a single value on all {n} training samples, so "
                f"the polynomial basis in them is singular; sample them over their bounds, or "
                f"leave them out of the metamodel's inputs (sampled: false)"
            )
        # an output constant on the training set is its constant term, exactly
        best: list[_Expansion | None] = [
            _Expansion(settings["q_values"][0], 0, 1, "least_squares", 0.0,
                       np.zeros((1, d), dtype=np.int64), y[:1, j].copy())
            if np.ptp(y[:, j]) == 0.0 else None
            for j in range(m)
        ]  # fmt: skip
        candidates = 0
        lars_scored: set[bytes] = set()  # term sets LARS has run on (q-bases can coincide)
        for q in settings["q_values"]:
            degrees, sizes = _candidate_sizes(d, q, settings["max_degree"],
                                              settings["max_basis_size"])  # fmt: skip
            lars = n <= settings["lars_max_train"]
            ratio = settings["lars_max_ratio"] if lars else _LEAST_SQUARES_MIN_RATIO
            least_squares = [k for k, size in enumerate(sizes) if n >= ratio * size]
            sparse = [k for k, size in enumerate(sizes) if lars and k not in least_squares
                      and size <= settings["lars_max_ratio"] * n]  # fmt: skip
            q_best = np.full(m, np.inf)
            misses = np.zeros(m, dtype=int)
            if least_squares:
                path = _least_squares_path(z, y, q, [degrees[k] for k in least_squares],
                                           [sizes[k] for k in least_squares])  # fmt: skip
                for found in path:
                    self._update(best, q_best, misses, found)
                candidates += len(path)
            misses[:] = 0  # patience counts LARS candidates only (least squares scored all)
            last_size = 0
            for k in sparse:
                active = misses < _PATIENCE
                if not active.any():
                    break
                key = _term_set_key(_multi_indices(d, q, sizes[k]))
                costly = n * sizes[k] > _LARS_CHEAP_WORK
                if key in lars_scored or (costly and sizes[k] < _LARS_GROWTH * last_size):
                    continue
                lars_scored.add(key)
                last_size = sizes[k]
                self._update(best, q_best, misses,
                             _lars_candidates(z, y, q, degrees[k], sizes[k], active))  # fmt: skip
                candidates += 1
        missing = [self.output_names[j] for j in range(m) if best[j] is None]
        if missing:
            raise SurrogateInputError(
                f"pce: no candidate basis fits output(s) {missing} with {n} training samples "
                f"(least squares on the {d + 1} terms of degree 1 needs n >= "
                f"{settings['lars_max_ratio'] * (d + 1):g}, or n >= "
                f"{_LEAST_SQUARES_MIN_RATIO * (d + 1):g} above lars_max_train = "
                f"{settings['lars_max_train']}; LARS runs up to lars_max_train)"
            )
        threshold = settings["truncation_threshold"]
        self._set_state([_truncated(e, threshold) for e in best if e is not None], x, y)
        self.info = {
            "candidates": candidates,
            "outputs": {
                name: {
                    "degree": e.degree,
                    "q": e.q,
                    "basis_size": e.basis_size,
                    "terms": len(e.terms),
                    "strategy": e.strategy,
                    "loo_error": e.loo_error,
                }
                for name, e in zip(self.output_names, self._expansions, strict=True)
            },
        }

    @staticmethod
    def _update(
        best: list[_Expansion | None],
        q_best: np.ndarray,
        misses: np.ndarray,
        found: dict[int, _Expansion],
    ) -> None:
        """Keep the better candidates of ``found``; count degrees without improvement."""
        for j in range(len(best)):
            expansion = found.get(j)
            if expansion is None or not expansion.loo_error < q_best[j]:
                misses[j] += 1
                continue
            misses[j] = 0
            q_best[j] = expansion.loo_error
            current = best[j]
            if current is None or expansion.loo_error < current.loo_error:
                best[j] = expansion

    # ------------------------------------------------------------------ predict
    def _predict(self, x: np.ndarray) -> np.ndarray:
        z = self._standard(x)
        predicted = np.empty((len(z), self._coefficients.shape[1]))
        for start in range(0, len(z), _CHUNK):  # the design of all rows could fill memory
            rows = slice(start, start + _CHUNK)
            predicted[rows] = _design(z[rows], self._terms).T @ self._coefficients
        return predicted

    # ------------------------------------------------------------------ state
    def _set_state(self, expansions: list[_Expansion], x: np.ndarray, y: np.ndarray) -> None:
        """Keep the expansions and training data; build what prediction and Sobol' need."""
        self._expansions = expansions
        self._x_train = np.array(x, dtype=float)
        self._y_train = np.array(y, dtype=float)
        stacked = np.concatenate([e.terms for e in expansions])
        self._terms, rows = np.unique(stacked, axis=0, return_inverse=True)
        rows = rows.reshape(-1)
        self._coefficients = np.zeros((len(self._terms), len(expansions)))
        start = 0
        for j, expansion in enumerate(expansions):
            stop = start + len(expansion.terms)
            self._coefficients[rows[start:stop], j] = expansion.coefficients
            start = stop
        distribution = ot.JointDistribution([ot.Uniform(p.low, p.high) for p in self.inputs])
        self.chaos_results = [
            _chaos_result(distribution, e, self._x_train, self._y_train[:, [j]])
            for j, e in enumerate(expansions)
        ]

    def _save_state(self, directory: Path) -> None:
        e = self._expansions
        with atomic_path(directory / STATE_FILE) as tmp:
            write_npz(
                tmp,
                q=np.array([x.q for x in e]),
                degree=np.array([x.degree for x in e]),
                basis_size=np.array([x.basis_size for x in e]),
                strategy=np.array([STRATEGIES.index(x.strategy) for x in e]),
                loo_error=np.array([x.loo_error for x in e]),
                n_terms=np.array([len(x.terms) for x in e]),
                terms=np.concatenate([x.terms for x in e]),
                coefficients=np.concatenate([x.coefficients for x in e]),
                x_train=self._x_train,
                y_train=self._y_train,
            )

    def _load_state(self, directory: Path) -> None:
        with reading(directory / STATE_FILE), np.load(directory / STATE_FILE) as data:
            bounds = np.cumsum(np.concatenate([[0], data["n_terms"]]))
            expansions = [
                _Expansion(
                    q=float(data["q"][j]),
                    degree=int(data["degree"][j]),
                    basis_size=int(data["basis_size"][j]),
                    strategy=STRATEGIES[int(data["strategy"][j])],
                    loo_error=float(data["loo_error"][j]),
                    terms=data["terms"][bounds[j] : bounds[j + 1]].astype(np.int64),
                    coefficients=data["coefficients"][bounds[j] : bounds[j + 1]].copy(),
                )
                for j in range(len(data["q"]))
            ]
            x_train, y_train = data["x_train"], data["y_train"]
        if len(expansions) != len(self.output_names):
            raise ValueError(
                f"pce: {directory / STATE_FILE} holds {len(expansions)} expansions but the "
                f"surrogate has {len(self.output_names)} outputs"
            )
        self._set_state(expansions, x_train, y_train)

    # ------------------------------------------------------------------ helpers
    def _standard(self, x: np.ndarray) -> np.ndarray:
        """Inputs mapped from their bounds to [-1, 1], the Legendre polynomials' interval
        (the shared input scaler)."""
        return self.input_scaler.transform(x)

    def _checked_settings(self) -> dict[str, Any]:
        """The settings, checked and converted; an error names the bad one."""
        s = self.settings
        required = ("max_degree", "q_values", "truncation_threshold", "lars_max_ratio",
                    "lars_max_train", "max_basis_size")  # fmt: skip
        missing = [key for key in required if key not in s]
        if missing:
            raise SurrogateInputError(f"pce: missing setting(s) {missing}")
        q_values = [float(q) for q in np.atleast_1d(s["q_values"])]
        if not q_values or any(not 0.0 < q <= 1.0 for q in q_values):
            raise SurrogateInputError(
                f"pce: q_values must be a non-empty list of numbers in (0, 1], got {s['q_values']}"
            )
        checked = {
            "max_degree": int(s["max_degree"]),
            "q_values": q_values,
            "truncation_threshold": float(s["truncation_threshold"]),
            "lars_max_ratio": float(s["lars_max_ratio"]),
            "lars_max_train": int(s["lars_max_train"]),
            "max_basis_size": int(s["max_basis_size"]),
        }
        for key in ("max_degree", "max_basis_size"):
            if checked[key] < 1:
                raise SurrogateInputError(f"pce: {key} must be at least 1, got {s[key]}")
        if checked["lars_max_ratio"] <= 1.0:
            raise SurrogateInputError(f"pce: lars_max_ratio must be > 1, got {s['lars_max_ratio']}")
        if not 0.0 <= checked["truncation_threshold"] < 1.0:
            raise SurrogateInputError(
                f"pce: truncation_threshold must be in [0, 1), got {s['truncation_threshold']}"
            )
        return checked


# ---------------------------------------------------------------------- bases
@cache
def _enumeration(d: int, q: float) -> ot.EnumerateFunction:
    """The q-norm enumeration of d-variate multi-indices, shared so that its cache is kept.

    OpenTURNS' hyperbolic enumeration builds its strata on demand, slowly in 18 dimensions;
    once built, enumerating is fast. q = 1 is the (closed-form) linear enumeration.
    """
    if q == 1.0:
        return ot.LinearEnumerateFunction(d)
    return ot.HyperbolicAnisotropicEnumerateFunction(d, q)


@cache
def _candidate_sizes(
    d: int, q: float, max_degree: int, max_basis_size: int
) -> tuple[tuple[int, ...], tuple[int, ...]]:
    """The degrees and basis sizes (increasing, distinct, <= ``max_basis_size``) of one q."""
    enumeration = _enumeration(d, q)
    degrees: list[int] = []
    sizes: list[int] = []
    for degree in range(1, max_degree + 1):
        size = int(enumeration.getStrataCumulatedCardinal(degree))
        if size > max_basis_size:
            break
        if not sizes or size > sizes[-1]:
            degrees.append(degree)
            sizes.append(size)
    return tuple(degrees), tuple(sizes)


_MULTI_INDICES: dict[tuple[int, float], np.ndarray] = {}


def _multi_indices(d: int, q: float, size: int) -> np.ndarray:
    """The first ``size`` multi-indices (size, d) of the q-enumeration (cached)."""
    key = (d, float(q))
    known = _MULTI_INDICES.get(key, np.zeros((0, d), dtype=np.int64))
    if len(known) < size:
        enumeration = _enumeration(d, q)
        more = [list(enumeration(i)) for i in range(len(known), size)]
        known = np.concatenate([known, np.array(more, dtype=np.int64).reshape(-1, d)])
        _MULTI_INDICES[key] = known
    return known[:size]


def _term_set_key(terms: np.ndarray) -> bytes:
    """A key equal for equal sets of multi-indices, whatever their order."""
    return np.ascontiguousarray(terms[np.lexsort(terms.T[::-1])]).tobytes()


def _design(z: np.ndarray, terms: np.ndarray) -> np.ndarray:
    """Transposed design matrix (P, n): orthonormal Legendre products of ``z`` in [-1, 1]."""
    n, d = z.shape
    top = int(terms.max(initial=0))
    # legendre[k, i] = sqrt(2k + 1) P_k(z[:, i]), each row contiguous over the samples
    legendre = np.empty((top + 1, d, n))
    zt = np.ascontiguousarray(z.T)
    legendre[0] = 1.0
    if top >= 1:
        legendre[1] = zt
    for k in range(1, top):
        legendre[k + 1] = ((2 * k + 1) * zt * legendre[k] - k * legendre[k - 1]) / (k + 1)
    legendre *= np.sqrt(2.0 * np.arange(top + 1) + 1.0)[:, None, None]
    design = np.empty((len(terms), n))
    for row, term in enumerate(terms):
        active = np.flatnonzero(term)
        if len(active) == 0:
            design[row] = 1.0
            continue
        np.copyto(design[row], legendre[term[active[0]], active[0]])
        for i in active[1:]:
            design[row] *= legendre[term[i], i]
    return design


# ---------------------------------------------------------------------- fitting
def _least_squares_path(
    z: np.ndarray, y: np.ndarray, q: float, degrees: list[int], sizes: list[int]
) -> list[dict[int, _Expansion]]:
    """Least squares on the nested q-bases of ``sizes`` (increasing), every output.

    One Cholesky factor ``L`` of the Gram matrix of the largest basis serves all: the
    leading k x k block of ``L`` is the factor of the first k terms, and with
    ``B = L^-1 Psi`` the fit and the leverages of the first k terms are partial sums over
    the first k rows of ``B``. Returns one ``{output: expansion}`` per size (empty when the
    normal equations are singular).
    """
    n, m = y.shape
    terms = _multi_indices(z.shape[1], q, sizes[-1])
    design = _design(z, terms)
    try:
        factor = scipy.linalg.cholesky(design @ design.T, lower=True, check_finite=False)
    except np.linalg.LinAlgError:
        if len(sizes) == 1:
            return [{}]
        return [*_least_squares_path(z, y, q, degrees[:-1], sizes[:-1]), {}]
    inverse_factor = scipy.linalg.solve_triangular(
        factor, np.eye(len(terms)), lower=True, check_finite=False
    )
    projection = inverse_factor @ (design @ y)  # (P, m): L^-1 Psi y
    squared_loo = np.zeros((len(sizes), m))
    for start in range(0, n, _CHUNK):
        block = inverse_factor @ design[:, start : start + _CHUNK]
        fitted = np.zeros((block.shape[1], m))
        leverage = np.zeros(block.shape[1])
        first = 0
        for s, size in enumerate(sizes):
            rows = block[first:size]
            leverage += np.einsum("ij,ij->j", rows, rows)
            fitted += rows.T @ projection[first:size]
            with np.errstate(divide="ignore", invalid="ignore"):
                loo_residual = (y[start : start + _CHUNK] - fitted) / (1.0 - leverage)[:, None]
            squared_loo[s] += np.sum(loo_residual**2, axis=0)
            first = size
    trace = np.cumsum(np.sum(inverse_factor**2, axis=1))  # trace of the leading Gram^-1
    variance = np.var(y, axis=0, ddof=1)
    found = []
    for s, (degree, size) in enumerate(zip(degrees, sizes, strict=True)):
        correction = n / (n - size) * (1.0 + trace[size - 1])
        loo = _relative(squared_loo[s] / n, variance) * correction
        coefficients = scipy.linalg.solve_triangular(
            factor[:size, :size], projection[:size], lower=True, trans="T", check_finite=False
        )
        found.append({
            j: _Expansion(q, degree, size, "least_squares", float(loo[j]), terms[:size],
                          coefficients[:, j].copy())
            for j in range(m)
        })  # fmt: skip
    return found


def _lars_candidates(
    z: np.ndarray, y: np.ndarray, q: float, degree: int, size: int, outputs: np.ndarray
) -> dict[int, _Expansion]:
    """LARS (corrected LOO) on the first ``size`` terms of the q-basis, outputs of the mask.

    The design matrix and its Gram matrix are built once for all outputs; each output has
    its own LARS path (:func:`_lars_path`). The terms of the step of smallest LOO error are
    refitted by least squares (:func:`_refit`, the mean term always kept); the LOO error
    recorded is that of the refit. An output constant on the sample gets no candidate (its
    constant expansion is exact).
    """
    terms = _multi_indices(z.shape[1], q, size)
    design = _design(z, terms)  # (P, n)
    gram = design @ design.T
    found: dict[int, _Expansion] = {}
    for j in np.flatnonzero(outputs):
        if np.ptp(y[:, j]) == 0.0:
            continue
        path = _lars_path(design, gram, y[:, j])
        selected = np.sort(path.order[: path.best])
        if 0 not in selected:
            selected = np.concatenate([[0], selected])  # keep the mean term
        fit = _refit(z, y[:, j], terms[selected])
        if fit is not None:
            coefficients, loo = fit
            found[int(j)] = _Expansion(q, degree, size, "lars", loo, terms[selected],
                                       coefficients)  # fmt: skip
    return found


@dataclass
class _LarsPath:
    """A LARS path scored by the corrected LOO error of the least-squares refit per step.

    ``order``: the basis rows in the order they entered (the constant first); ``errors``:
    the corrected LOO error (relative to the output variance) of the least-squares fit on
    the first k + 1 entered terms, for each step k run; ``best``: the number of entered
    terms of the smallest error (the first such step on ties).
    """

    order: np.ndarray
    errors: np.ndarray
    best: int


def _lars_path(design: np.ndarray, gram: np.ndarray, y: np.ndarray) -> _LarsPath:
    """Least angle regression (plain LAR) of ``y`` on the rows of ``design``, scored per step.

    ``design`` is the transposed design matrix (P, n) of an orthonormal basis whose row 0 is
    the constant, ``gram`` its Gram matrix ``design @ design.T``, ``y`` (n,) one output in
    its physical unit. The arithmetic is that of OpenTURNS' ``LARS`` (the constant enters
    first, then the inactive term most correlated with the LARS residual; the equiangular
    step; the same stopping rules) and of ``LeastSquaresMetaModelSelection`` with
    ``CorrectedLeaveOneOut`` scoring each step's active set (stopped as the module's
    ``_MAXIMUM_*`` constants say), computed incrementally instead of refactorised per step:

    * the inverse ``L^-1`` of the Cholesky factor of the active Gram matrix grows by one
      row per step (``l = L^-1 g``, pivot ``sqrt(G_jj - l.l)``), giving the LARS direction
      (``L^-T L^-1 s``) and ``trace(G_AA^-1)`` (sum of squares of ``L^-1``) by products,
      not triangular solves (a solve costs more in call overhead than in arithmetic);
    * the rows of ``B = L^-1 Psi_A^T`` are an orthonormal basis of the active columns: each
      new row adds its square to the leverages ``h`` and removes its projection from the
      least-squares residual ``r``;
    * the correlations ``Psi^T (y - mu)`` are updated by ``G_{:,A}`` times the step.

    A step costs O((P + n) k) for k active terms, against O(n k^2) for a refit from scratch.
    The path ends early if a new term's pivot is not positive (its column is, to rounding,
    in the span of the active ones): the least-squares refit is then singular.
    """
    size, n = design.shape
    limit = min(size, n - 1)
    variance = np.var(y, ddof=1)  # a constant y scores inf at every step
    correlation = design @ y  # Psi^T (y - mu), the LARS fit mu starting at 0
    active = np.zeros(size, dtype=bool)
    order = np.zeros(limit, dtype=np.int64)
    inverse_factor = np.zeros((limit, limit))  # L^-1, lower, L L^T = G_AA (entry order)
    gram_active = np.zeros((size, limit), order="F")  # G[:, A], column k = G[:, order[k]]
    orthonormal = np.zeros((limit, n))  # B = L^-1 Psi_A^T
    leverage = np.zeros(n)
    residual = np.array(y, dtype=float)  # of the least-squares fit on the active set
    trace = 0.0  # trace(G_AA^-1)
    coefficients = np.zeros(limit)  # LARS coefficients, entry order
    norm = 0.0  # their L1 norm
    convergence = 1.0
    errors: list[float] = []
    best_error, best = np.inf, 0
    k = 0
    while k < limit and convergence > _MAXIMUM_RELATIVE_CONVERGENCE:
        if k == 0:
            j, top = 0, abs(float(correlation[0]))
        else:
            magnitude = np.where(active, -1.0, np.abs(correlation))
            j = int(np.argmax(magnitude))
            top = float(magnitude[j])
        # grow the Cholesky factor, its inverse and B by term j
        column = gram_active[j, :k]  # G[A, j] (= G[j, A] up to rounding of the product)
        projection = inverse_factor[:k, :k] @ column  # l = L^-1 g
        pivot = float(gram[j, j] - projection @ projection)
        if not pivot > 0.0:
            break
        diagonal = np.sqrt(pivot)
        inverse_row = -(projection @ inverse_factor[:k, :k]) / diagonal
        inverse_factor[k, :k] = inverse_row
        inverse_factor[k, k] = 1.0 / diagonal
        trace += float(inverse_row @ inverse_row) + 1.0 / pivot
        row = (design[j] - projection @ orthonormal[:k]) / diagonal
        orthonormal[k] = row
        leverage += row * row
        residual -= row * (row @ residual)
        order[k] = j
        active[j] = True
        gram_active[:, k] = gram[:, j]
        k += 1
        # corrected LOO error of the least-squares fit on the k active terms
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            loo_residual = residual / (1.0 - leverage)
            mean_square = (loo_residual @ loo_residual) / n
            error = float(mean_square / variance * (n / (n - k) * (1.0 + trace)))
        if not np.isfinite(error):
            error = np.inf
        errors.append(error)
        if error < best_error:
            best_error, best = error, k
        elif k > _SMALL_BASIS_SIZE and (
            not error <= _MAXIMUM_ERROR_FACTOR * best_error or error > _MAXIMUM_ERROR
        ):
            break
        # the equiangular LARS step
        signs = np.where(correlation[order[:k]] < 0.0, -1.0, 1.0)
        direction = (inverse_factor[:k, :k] @ signs) @ inverse_factor[:k, :k]  # G_AA^-1 s
        scale = 1.0 / np.sqrt(float(signs @ direction))
        direction *= scale
        along = gram_active[:, :k] @ direction  # Psi^T u, u the equiangular direction
        step = top / scale
        others, others_along = correlation[~active], along[~active]
        with np.errstate(divide="ignore", invalid="ignore"):
            candidates = np.concatenate([(top - others) / (scale - others_along),
                                         (top + others) / (scale + others_along)])  # fmt: skip
        positive = candidates[candidates > 0.0]
        if positive.size:
            step = min(step, float(positive.min()))
        correlation -= step * along
        coefficients[:k] += step * direction
        previous, norm = norm, float(np.sum(np.abs(coefficients[:k])))
        convergence = abs(1.0 - previous / norm) if norm > 0.0 else -1.0
    return _LarsPath(order[:k].copy(), np.array(errors), best)


def _refit(z: np.ndarray, y: np.ndarray, terms: np.ndarray) -> tuple[np.ndarray, float] | None:
    """Least-squares coefficients on ``terms`` and their corrected LOO error (None: singular)."""
    n = len(y)
    if n <= len(terms):
        return None
    design = _design(z, terms)
    try:
        factor = scipy.linalg.cholesky(design @ design.T, lower=True, check_finite=False)
    except np.linalg.LinAlgError:
        return None
    coefficients = scipy.linalg.cho_solve((factor, True), design @ y, check_finite=False)
    block = scipy.linalg.solve_triangular(factor, design, lower=True, check_finite=False)
    leverage = np.einsum("ij,ij->j", block, block)
    inverse_factor = scipy.linalg.solve_triangular(
        factor, np.eye(len(terms)), lower=True, check_finite=False
    )
    correction = n / (n - len(terms)) * (1.0 + float(np.sum(inverse_factor**2)))
    with np.errstate(divide="ignore", invalid="ignore"):
        loo_residual = (y - design.T @ coefficients) / (1.0 - leverage)
    loo = _relative(np.array([np.mean(loo_residual**2)]), np.array([np.var(y, ddof=1)]))
    return coefficients, float(loo[0] * correction)


def _relative(mean_square: np.ndarray, variance: np.ndarray) -> np.ndarray:
    """``mean_square / variance`` (inf where not finite); a constant output gives 0 or inf."""
    with np.errstate(divide="ignore", invalid="ignore"):
        constant = np.where(mean_square > 0.0, np.inf, 0.0)
        ratio = np.where(variance > 0.0, mean_square / variance, constant)
    return np.where(np.isfinite(ratio), ratio, np.inf)


def _truncated(expansion: _Expansion, threshold: float) -> _Expansion:
    """``expansion`` without the terms below ``threshold`` x its largest non-constant one."""
    magnitude = np.abs(expansion.coefficients)
    varying = expansion.terms.any(axis=1)
    if threshold <= 0.0 or not varying.any():
        return expansion
    keep = ~varying | (magnitude >= threshold * magnitude[varying].max())
    return _Expansion(expansion.q, expansion.degree, expansion.basis_size, expansion.strategy,
                      expansion.loo_error, expansion.terms[keep],
                      expansion.coefficients[keep])  # fmt: skip


# ---------------------------------------------------------------------- OpenTURNS results
def _linear_ranks(terms: np.ndarray) -> list[int]:
    """Positions of the multi-indices ``terms`` in the linear enumeration."""
    enumeration = _enumeration(terms.shape[1], 1.0)
    return [int(enumeration.inverse([int(a) for a in term])) for term in terms]


def _chaos_result(
    distribution: ot.Distribution, expansion: _Expansion, x: np.ndarray, y: np.ndarray
) -> ot.FunctionalChaosResult:
    """The ``ot.FunctionalChaosResult`` of one output's expansion (inputs in physical units)."""
    d = distribution.getDimension()
    factories = [ot.StandardDistributionPolynomialFactory(distribution.getMarginal(i))
                 for i in range(d)]  # fmt: skip
    basis = ot.OrthogonalProductPolynomialFactory(factories, _enumeration(d, 1.0))
    transformation = ot.DistributionTransformation(distribution, basis.getMeasure())
    ranks = _linear_ranks(expansion.terms)
    result = ot.FunctionalChaosResult(
        ot.Sample(x),
        ot.Sample(y),
        distribution,
        transformation,
        transformation.inverse(),
        basis,
        ot.Indices(ranks),
        ot.Sample(expansion.coefficients.reshape(-1, 1)),
        [basis.build(rank) for rank in ranks],
    )
    result.setIsLeastSquares(True)
    result.setInvolvesModelSelection(expansion.strategy == "lars")
    return result
