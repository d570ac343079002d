"""Which inputs the data determine: Fisher information and profile likelihoods.

Coordinates: every input scaled to its range, ``u = (x − X1)/(X2 − X1)`` in ``[0, 1]``;
every output divided by its measurement standard deviation ``σ_k``. With the network's
Jacobian ``J = ∂(ŷ/σ)/∂u`` (``m × d``, by ``tf.GradientTape``; forward mode for a signal),
the Fisher information of
independent Gaussian errors is ``F = JᵀJ``; its eigenvalues (large: a well determined
combination, small: a sloppy one) and eigenvectors (the input combinations) say what the
data pin down, and ``sqrt(diag(F⁻¹))`` is the Cramér–Rao standard deviation of each input
(fraction of its range; a pseudo-inverse, infinite where ``F`` is singular in that input).

Profile likelihood (Raue et al. 2009): for input ``i`` held on a grid of values, the other
estimated inputs are re-optimised by the batched Adam of
:func:`metacirc.analysis.inverse.solve_inverse`; ``χ²(x_i) = Σ_k ((ŷ_k − y_k)/σ_k)²`` of the
best fit at each grid value, and ``Δχ² = χ² − min χ²`` over the grid. The 95 % interval is
where ``Δχ² ≤ 3.84`` (``χ²₁``'s 95 % quantile), interpolated linearly between grid points;
its width is reported in % of the range. Every profile of every problem is one batch: a row
pins its input through the forward map itself (the pinned column's own variable then has
no gradient).
"""

from __future__ import annotations

import itertools
import warnings
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pandas as pd
import tensorflow as tf

from metacirc.analysis.inverse import Forward, UnreachedTargetWarning, solve_inverse

#: ``χ²₁``'s 95 % quantile: the profile's threshold of a 95 % interval.
CHI2_95 = 3.841458820694124


def jacobian(forward: Forward, x: np.ndarray, lower: np.ndarray, upper: np.ndarray,
             output_sigma: np.ndarray, mode: str = "auto") -> np.ndarray:
    """The Jacobian ``(B, m, d)`` of ``forward(x)/σ`` with respect to the range-scaled inputs
    ``u`` at each of the ``B`` rows of ``x`` (physical inputs ``(B, d)``).

    ``output_sigma`` ``(m,)`` or ``(B, m)``: each output's measurement standard deviation.
    ``mode``: ``reverse`` (``tf.GradientTape.batch_jacobian``, one backward pass per
    output), ``forward`` (``tf.autodiff.ForwardAccumulator``, one pass per input: cheaper
    for a signal's 200 outputs) or ``auto`` (reverse when ``m <= d``).
    """
    if mode not in ("auto", "reverse", "forward"):
        raise ValueError(f"jacobian mode must be auto, reverse or forward, got {mode!r}")
    x = np.atleast_2d(np.asarray(x, float))
    B, d = x.shape
    width = np.asarray(upper, float) - np.asarray(lower, float)
    u = tf.constant((x - lower) / width, tf.float32)
    low = tf.constant(lower, tf.float32)
    span = tf.constant(width, tf.float32)
    inv_sigma = tf.constant(1.0 / np.asarray(output_sigma, float), tf.float32)
    m = int(inv_sigma.shape[-1])
    if mode == "forward" or (mode == "auto" and m > d):

        def forward_mode(u):  # eager: Keras' LSTM loop does not trace under forward mode
            columns = []
            for i in range(d):  # one Jacobian-vector product per input (traced, not looped)
                tangent = tf.one_hot(tf.fill([B], i), d, dtype=tf.float32)
                with tf.autodiff.ForwardAccumulator(u, tangent) as accumulator:
                    y = tf.cast(forward(low + span * u), tf.float32) * inv_sigma
                columns.append(accumulator.jvp(y))
            return tf.stack(columns, axis=2)

        return forward_mode(u).numpy().astype(float)

    @tf.function
    def reverse_mode(u):
        with tf.GradientTape() as tape:
            tape.watch(u)
            y = tf.cast(forward(low + span * u), tf.float32) * inv_sigma
        return tape.batch_jacobian(y, u)

    return reverse_mode(u).numpy().astype(float)


def fisher_information(jacobians: np.ndarray) -> np.ndarray:
    """``F = JᵀJ`` ``(B, d, d)`` of Jacobians ``(B, m, d)`` (or one ``(m, d)`` -> ``(d, d)``)."""
    jac = np.asarray(jacobians, float)
    return np.einsum("...ki,...kj->...ij", jac, jac)


@dataclass
class FisherSummary:
    """Eigen-analysis of Fisher matrices ``(B, d, d)``: ``eigenvalues`` ``(B, d)`` ascending,
    ``eigenvectors`` ``(B, d, d)`` (column ``j`` belongs to eigenvalue ``j``; sign fixed so
    that its largest entry is positive), ``crlb`` ``(B, d)``: Cramér–Rao standard deviation
    of each input (fraction of its range; ``inf`` in a null direction)."""

    eigenvalues: np.ndarray
    eigenvectors: np.ndarray
    crlb: np.ndarray


def fisher_summary(fisher: np.ndarray, relative_cutoff: float = 1e-10) -> FisherSummary:
    """Eigenvalues, eigenvectors and Cramér–Rao bounds of Fisher matrices ``(B, d, d)``.

    An eigenvalue below ``relative_cutoff`` times the largest counts as zero: an input with
    weight on such a direction gets an infinite bound.
    """
    F = np.asarray(fisher, float)
    if F.ndim == 2:
        F = F[None]
    values, vectors = np.linalg.eigh(F)
    biggest = np.take_along_axis(np.abs(vectors), np.argmax(np.abs(vectors), axis=1)[:, None, :],
                                 axis=1)
    sign = np.sign(np.take_along_axis(vectors, np.argmax(np.abs(vectors), axis=1)[:, None, :],
                                      axis=1))
    vectors = vectors * np.where(biggest > 0, sign, 1.0)
    null = values <= relative_cutoff * np.max(values, axis=1, keepdims=True)
    inverse = np.where(null, 0.0, 1.0 / np.where(null, 1.0, values))
    variance = np.einsum("bij,bj->bi", vectors**2, inverse)
    weight_on_null = np.einsum("bij,bj->bi", vectors**2, null.astype(float))
    crlb = np.where(weight_on_null > 1e-6, np.inf, np.sqrt(variance))
    return FisherSummary(values, vectors, crlb)


def combination_text(vector: np.ndarray, names: Sequence[str], keep: float = 0.2) -> str:
    """An eigenvector as text: its entries of magnitude >= ``keep`` (of the largest),
    ``+0.71 a −0.70 b``."""
    vector = np.asarray(vector, float)
    largest = np.max(np.abs(vector))
    order = np.argsort(-np.abs(vector))
    terms = [f"{vector[k]:+.2f} {names[k]}" for k in order if abs(vector[k]) >= keep * largest]
    return " ".join(terms)


@dataclass
class Profiles:
    """Profile likelihoods of ``P`` problems: ``grid`` ``(d, G)`` physical values of each
    profiled input (NaN rows for inputs not profiled), ``chi2`` ``(P, d, G)`` the best
    ``χ²`` at each grid value, ``estimates`` ``(P, d, G, d)`` the re-optimised inputs,
    ``profiled`` ``(d,)`` mask, ``seconds`` the descent's wall time."""

    grid: np.ndarray
    chi2: np.ndarray
    estimates: np.ndarray
    profiled: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    seconds: float

    def delta(self) -> np.ndarray:
        """``Δχ²`` ``(P, d, G)``: each profile minus its minimum."""
        with warnings.catch_warnings():  # rows of inputs not profiled are all NaN
            warnings.simplefilter("ignore", RuntimeWarning)
            return self.chi2 - np.nanmin(self.chi2, axis=2, keepdims=True)

    def interval_width_percent(self, threshold: float = CHI2_95) -> np.ndarray:
        """Width ``(P, d)`` of ``{Δχ² ≤ threshold}`` in % of each range (NaN where not
        profiled); a profile under the threshold up to a bound extends to that bound."""
        delta = self.delta()
        P, d, _ = delta.shape
        widths = np.full((P, d), np.nan)
        for i in np.flatnonzero(self.profiled):
            for p in range(P):
                low, high = _interval(self.grid[i], delta[p, i], threshold)
                widths[p, i] = 100.0 * (high - low) / (self.upper[i] - self.lower[i])
        return widths


def _interval(grid: np.ndarray, delta: np.ndarray, threshold: float) -> tuple[float, float]:
    """The ends of ``{Δχ² ≤ threshold}`` around the profile's minimum, linear between points."""
    best = int(np.nanargmin(delta))
    low = high = grid[best]
    k = best
    while k > 0 and delta[k - 1] <= threshold:
        k -= 1
    low = grid[k] if k == 0 or not np.isfinite(delta[k - 1]) else grid[k] - (
        (threshold - delta[k]) / (delta[k - 1] - delta[k]) * (grid[k] - grid[k - 1]))
    k = best
    while k < grid.size - 1 and delta[k + 1] <= threshold:
        k += 1
    high = grid[k] if k == grid.size - 1 or not np.isfinite(delta[k + 1]) else grid[k] + (
        (threshold - delta[k]) / (delta[k + 1] - delta[k]) * (grid[k + 1] - grid[k]))
    return float(low), float(high)


def profile_likelihood(
    forward: Forward,
    targets: np.ndarray,
    output_sigma: np.ndarray,
    lower: Sequence[float] | np.ndarray,
    upper: Sequence[float] | np.ndarray,
    *,
    points: int = 11,
    profiled: Sequence[bool] | np.ndarray | None = None,
    estimate: Sequence[bool] | np.ndarray | None = None,
    fixed_values: np.ndarray | None = None,
    solver: dict | None = None,
    seed: int = 0,
) -> Profiles:
    """Profiles of the ``profiled`` inputs (default: every estimated one) of each problem.

    ``targets`` ``(P, m)``: measured outputs; ``output_sigma`` ``(m,)``: their standard
    deviations. ``estimate``/``fixed_values`` as in ``solve_inverse`` (inputs held fixed are
    neither estimated nor profiled). Each profiled input is held at ``points`` values evenly
    spaced on its range (ends 1e-3 of the range inside the bounds); ``solver``: keyword
    arguments of ``solve_inverse`` (starts, iterations, ...). One batch of
    ``P · n_profiled · points`` problems.
    """
    low = np.asarray(lower, float)
    high = np.asarray(upper, float)
    d = low.size
    targets = np.atleast_2d(np.asarray(targets, float))
    P = targets.shape[0]
    est = np.ones(d, bool) if estimate is None else np.asarray(estimate, bool)
    prof = est.copy() if profiled is None else np.asarray(profiled, bool) & est
    if not prof.any():
        raise ValueError("profile_likelihood: no estimated input to profile")
    if points < 3:
        raise ValueError(f"config field identifiability.profile_points: {points} must be >= 3")
    margin = 1e-3 * (high - low)
    grid = np.full((d, points), np.nan)
    for i in np.flatnonzero(prof):
        grid[i] = np.linspace(low[i] + margin[i], high[i] - margin[i], points)
    # rows: problem p, profiled input j (of the profiled list), grid point g
    inputs = np.flatnonzero(prof)
    p_idx, j_idx, g_idx = np.meshgrid(np.arange(P), np.arange(inputs.size), np.arange(points),
                                      indexing="ij")
    p_idx, j_idx, g_idx = p_idx.ravel(), j_idx.ravel(), g_idx.ravel()
    rows = p_idx.size
    pin_mask = np.zeros((rows, d))
    pin_mask[np.arange(rows), inputs[j_idx]] = 1.0
    pin_value = np.zeros((rows, d))
    pin_value[np.arange(rows), inputs[j_idx]] = grid[inputs[j_idx], g_idx]
    settings = dict(solver or {})
    starts = int(settings.get("starts", 4))
    mask_t = tf.constant(np.repeat(pin_mask, starts, axis=0), tf.float32)
    value_t = tf.constant(np.repeat(pin_value, starts, axis=0), tf.float32)

    def pinned(x: tf.Tensor) -> tf.Tensor:
        x = tf.cast(x, tf.float32)
        return forward(x * (1.0 - mask_t) + value_t)

    fixed = None
    if fixed_values is not None:
        fixed = np.asarray(fixed_values, float)
        fixed = fixed[p_idx] if fixed.ndim == 2 else np.broadcast_to(fixed, (rows, d))
    sigma = np.asarray(output_sigma, float).reshape(-1)
    with warnings.catch_warnings():  # a pinned input far from the optimum misses the data
        warnings.simplefilter("ignore", UnreachedTargetWarning)
        result = solve_inverse(pinned, targets[p_idx], low, high, sigma, seed=seed,
                               estimate=est if not est.all() else None, fixed_values=fixed,
                               **settings)
    chi2 = (result.misfit.min(axis=1) * sigma.size).reshape(P, inputs.size, points)
    estimates = result.estimates * (1.0 - pin_mask) + pin_value
    full_chi2 = np.full((P, d, points), np.nan)
    full_chi2[:, inputs] = chi2
    full_estimates = np.full((P, d, points, d), np.nan)
    full_estimates[:, inputs] = estimates.reshape(P, inputs.size, points, d)
    return Profiles(grid, full_chi2, full_estimates, prof, low, high, result.seconds)


def identifiability_table(
    names: Sequence[str], widths: np.ndarray, crlb: np.ndarray | None = None,
    identifiable_width: float = 50.0, profiled: np.ndarray | None = None,
) -> pd.DataFrame:
    """One row per input: median (and 90th percentile) over problems of the profile's 95 %
    width (% of range), the median Cramér–Rao sd (% of range) where given, and
    ``identifiable``: median width <= ``identifiable_width`` % of the range."""
    widths = np.atleast_2d(np.asarray(widths, float))
    rows = []
    for k, name in enumerate(names):
        column = widths[:, k]
        finite = column[np.isfinite(column)]
        row = {"parameter": name,
               "profiled": bool(finite.size) if profiled is None else bool(profiled[k]),
               "profile_width_95_percent": float(np.median(finite)) if finite.size else np.nan,
               "profile_width_95_percent_p90": (float(np.quantile(finite, 0.9))
                                                if finite.size else np.nan),
               "profiled_problems": int(finite.size)}
        if crlb is not None:
            bound = 100.0 * np.atleast_2d(crlb)[:, k]
            row["crlb_sd_percent_median"] = float(np.median(bound))
        row["identifiable"] = bool(finite.size) and row["profile_width_95_percent"] <= \
            identifiable_width
        rows.append(row)
    return pd.DataFrame(rows)


def severity_band_labels(edges: Sequence[float]) -> list[str]:
    """Labels ``[a, b)`` of the bands between consecutive ``edges`` (the last ``[a, b]``)."""
    return [f"[{a:g}, {b:g})" if k < len(edges) - 2 else f"[{a:g}, {b:g}]"
            for k, (a, b) in enumerate(itertools.pairwise(edges))]


def severity_band(values: np.ndarray, edges: Sequence[float]) -> np.ndarray:
    """The band label of each value (bands ``[e_k, e_k+1)``, the last closed; a value
    outside the edges falls in the nearest end band)."""
    labels = severity_band_labels(edges)
    index = np.clip(np.searchsorted(np.asarray(edges)[1:-1], values, side="right"), 0,
                    len(labels) - 1)
    return np.array(labels, dtype=object)[index]


@dataclass
class SeverityIdentifiability:
    """Per severity band: ``table`` (``band``, ``lower``, ``upper``, ``cases``, median and
    p90 of the profile's 95 % width in % of range, ``identified_share``), and
    ``threshold``: the lowest band's lower edge from which every band with cases has at
    least ``share`` of them identified (``None``: not even the top band does)."""

    table: pd.DataFrame
    threshold: float | None


def severity_identifiability(reference: np.ndarray, widths: np.ndarray,
                             edges: Sequence[float], identifiable_width: float = 50.0,
                             share: float = 0.9) -> SeverityIdentifiability:
    """From which severity on the data identify an input: its profiles' 95 % widths
    ``widths`` (% of range, one per case) binned by the cases' true values ``reference``
    into the bands of ``edges``; a case is identified when its width is at most
    ``identifiable_width`` % of the range (a NaN width counts as not identified). Bands
    without cases carry no evidence and are skipped by the threshold."""
    edges = [float(e) for e in edges]
    if len(edges) < 2 or any(b <= a for a, b in itertools.pairwise(edges)):
        raise ValueError(f"severity band edges must be at least 2 ascending values, got {edges}")
    if not 0.0 < share <= 1.0:
        raise ValueError(f"identified share must be in (0, 1], got {share}")
    reference = np.asarray(reference, float).reshape(-1)
    widths = np.asarray(widths, float).reshape(-1)
    if reference.shape != widths.shape:
        raise ValueError(f"reference {reference.shape} and widths {widths.shape} differ")
    band = severity_band(reference, edges)
    rows = []
    for (low, high), label in zip(itertools.pairwise(edges), severity_band_labels(edges),
                                  strict=True):
        here = widths[band == label]
        finite = here[np.isfinite(here)]
        identified = np.isfinite(here) & (here <= identifiable_width)
        rows.append({
            "band": label, "lower": low, "upper": high, "cases": int(here.size),
            "profile_width_95_percent_median": float(np.median(finite)) if finite.size
            else np.nan,
            "profile_width_95_percent_p90": float(np.quantile(finite, 0.9)) if finite.size
            else np.nan,
            "identified_share": float(identified.mean()) if here.size else np.nan,
        })  # fmt: skip
    table = pd.DataFrame(rows)
    threshold = None
    for row in reversed(rows):  # down from the most severe band while every band holds
        if row["cases"] == 0:
            continue
        if row["identified_share"] < share:
            break
        threshold = row["lower"]
    table["identified"] = table["identified_share"] >= share
    table["threshold"] = np.nan if threshold is None else threshold
    return SeverityIdentifiability(table, threshold)
