"""Saltelli estimators of Sobol' indices for many outputs at once, equal to SALib's.

:func:`saltelli_indices` computes, for every column of an output array ``Y`` of a Saltelli
design (SALib row order, see :mod:`metacirc.analysis.sobol`), the first-order and total
indices (and, with ``second_order``, the second-order ones) with their bootstrap confidence
half-widths — the numbers ``SALib.analyze.sobol.analyze`` gives column by column, bit for
bit where NumPy's summation order allows it (the tests check agreement to 1e-12):

* each output is standardised, ``(y − mean) / std`` over all its rows;
* the rows are split into ``A``, ``B``, ``AB_j`` (and ``BA_j``);
* ``S1_j = mean(B·(AB_j − A)) / var([A, B])`` and ``ST_j = ½·mean((A − AB_j)²) / var([A, B])``
  (Saltelli et al. 2010), ``S2_jk = mean(BA_j·AB_k − A·B) / var([A, B]) − S1_j − S1_k``
  (Saltelli 2002); an estimate is 0 where ``var([A, B])`` is at most machine epsilon, and
  all are 0 where ``[A, B]`` spans at most machine epsilon;
* the bootstrap draws one ``(N, num_resamples)`` array of base-sample indices with
  ``numpy.random.default_rng(seed).integers(N, size=(N, num_resamples))`` (SALib's draw for
  a nonzero seed), shared by all outputs and inputs, and the half-width is
  ``z · std(resampled estimates, ddof=1)`` with ``z = Φ⁻¹(½ + conf_level / 2)``; ``S1_conf``
  and ``ST_conf`` are 0 where the resampled ``[A, B]`` values are all equal.

All outputs are handled together. The per-sample terms of each estimator (e.g.
``B·(AB_j − A)``) are formed once; their resampled sums are taken block by block (at most
``max_block_elements`` gathered floats at a time, the block size does not change the
result), in the row order NumPy uses on SALib's ``(N, resamples)`` arrays, so the rounding
is the same. The indices are dimensionless.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from scipy.stats import norm

#: Most floats in one gathered block of resampled terms (2**22 floats = 32 MiB); the other
#: arrays are the per-sample terms, ``2·d`` (first/total) or ``d`` (one input's pairs) times
#: the size of ``A``.
DEFAULT_BLOCK_ELEMENTS = 2**22

_EPS = np.finfo(float).eps
#: Floats of one gathered block of rows, sized for the CPU cache (2**18 floats = 2 MiB).
_CACHE_ELEMENTS = 2**18


def bootstrap_indices(base_samples: int, num_resamples: int, seed: int) -> np.ndarray:
    """Base-sample indices ``(base_samples, num_resamples)`` of SALib's bootstrap for ``seed``.

    ``seed`` must be nonzero: SALib ignores a seed of 0 and draws from NumPy's global
    generator instead, which cannot be reproduced.
    """
    if not seed:
        raise ValueError("bootstrap seed must be a nonzero integer (SALib ignores 0)")
    return np.random.default_rng(seed).integers(base_samples, size=(base_samples, num_resamples))


def saltelli_indices(
    Y: np.ndarray,
    n_inputs: int,
    second_order: bool,
    seed: int,
    conf_level: float = 0.95,
    num_resamples: int = 100,
    max_block_elements: int = DEFAULT_BLOCK_ELEMENTS,
    pairs: bool = True,
) -> dict[str, np.ndarray]:
    """Sobol' indices of every column of ``Y`` (rows of a Saltelli design, SALib row order).

    ``Y`` is ``(rows, m)`` (or ``(rows,)``, one output) with ``rows = (d + 2)·N``, or
    ``(2d + 2)·N`` with ``second_order``, ``d = n_inputs``; ``seed`` (nonzero) fixes the
    bootstrap as in ``SALib.analyze.sobol.analyze(..., seed=seed)``. Returns ``S1``,
    ``S1_conf``, ``ST``, ``ST_conf`` of shape ``(m, d)`` and, with ``second_order``, ``S2``
    and ``S2_conf`` of shape ``(m, d, d)`` (entries ``[k, j, i]`` with ``j < i``; NaN
    elsewhere). A constant output (all values equal) gets NaN everywhere. ``pairs=False``
    skips the second-order estimates of a second-order design (no ``S2`` keys; ``S1``,
    ``ST`` and their half-widths do not depend on them and are the same numbers).
    """
    Y = np.asarray(Y, dtype=float)
    if Y.ndim == 1:
        Y = Y[:, None]
    if Y.ndim != 2:
        raise ValueError(f"Y must be an array (rows, outputs), got shape {Y.shape}")
    d = int(n_inputs)
    if d < 1:
        raise ValueError(f"n_inputs must be at least 1, got {n_inputs}")
    step = 2 * d + 2 if second_order else d + 2
    rows, m = Y.shape
    if rows == 0 or rows % step:
        raise ValueError(
            f"Y has {rows} rows, not a positive multiple of the block size {step} "
            f"({'2d + 2' if second_order else 'd + 2'} with d = {d}); check second_order"
        )
    if not 0 < conf_level < 1:
        raise ValueError(f"conf_level must lie strictly between 0 and 1, got {conf_level}")
    if num_resamples < 1:
        raise ValueError(f"num_resamples must be at least 1, got {num_resamples}")
    if max_block_elements < 1:
        raise ValueError(f"max_block_elements must be at least 1, got {max_block_elements}")
    N = rows // step

    result = {key: np.full((m, d), np.nan) for key in ("S1", "S1_conf", "ST", "ST_conf")}
    if second_order and pairs:
        result["S2"] = np.full((m, d, d), np.nan)
        result["S2_conf"] = np.full((m, d, d), np.nan)
    varying = [k for k in range(m) if np.ptp(Y[:, k]) != 0.0]
    if not varying:
        return result

    # Standardise each output column as SALib does on its 1-D array.
    Yn = np.empty((rows, len(varying)))
    for c, k in enumerate(varying):
        y = Y[:, k]
        Yn[:, c] = (y - y.mean()) / y.std()
    blocks = Yn.reshape(N, step, len(varying))
    A = np.ascontiguousarray(blocks[:, 0, :])                     # (N, mv)
    B = np.ascontiguousarray(blocks[:, step - 1, :])              # (N, mv)
    AB = np.ascontiguousarray(blocks[:, 1:d + 1, :].transpose(1, 0, 2))       # (d, N, mv)
    BA = (np.ascontiguousarray(blocks[:, d + 1:2 * d + 1, :].transpose(1, 0, 2))
          if second_order and pairs else None)

    point = _point_estimates(A, B, AB, BA)
    r = bootstrap_indices(N, num_resamples, seed)
    # Range of the resampled [A, B] values of each output (np.ptp of SALib's stack).
    used = np.zeros(N, dtype=bool)
    used[r.ravel()] = True
    spread = (np.maximum(A[used].max(axis=0), B[used].max(axis=0))
              - np.minimum(A[used].min(axis=0), B[used].min(axis=0)))      # (mv,)
    boot = _bootstrap_estimates(A, B, AB, BA, r, spread <= _EPS, max_block_elements)
    z = norm.ppf(0.5 + conf_level / 2)
    # Resampled [A, B] all equal: SALib sets S1_conf = ST_conf = 0.
    for key in ("S1", "ST"):
        conf = z * boot[key].std(axis=-1, ddof=1)                  # (d, mv)
        conf[:, spread == 0.0] = 0.0
        result[key][varying] = point[key].T
        result[f"{key}_conf"][varying] = conf.T
    if BA is not None:
        upper_j, upper_i = np.triu_indices(d, k=1)
        conf = z * boot["S2"].std(axis=-1, ddof=1)                 # (pairs, mv)
        S2 = result["S2"][varying]
        S2_conf = result["S2_conf"][varying]
        S2[:, upper_j, upper_i] = point["S2"].T
        S2_conf[:, upper_j, upper_i] = conf.T
        result["S2"][varying] = S2
        result["S2_conf"][varying] = S2_conf
    return result


def _ratio(numerator: np.ndarray, variance: np.ndarray) -> np.ndarray:
    """``numerator / variance``, 0 where the variance is at most machine epsilon (SALib)."""
    numerator, variance = np.broadcast_arrays(numerator, variance)
    return np.divide(numerator, variance, out=np.zeros(numerator.shape), where=variance > _EPS)


def _point_estimates(A: np.ndarray, B: np.ndarray, AB: np.ndarray,
                     BA: np.ndarray | None) -> dict[str, np.ndarray]:
    """S1, ST ``(d, mv)`` (and S2 ``(pairs, mv)``) of the full sample.

    Computed on rows ``(mv, N)`` so that every mean is NumPy's pairwise sum over one
    contiguous row, as on SALib's 1-D arrays.
    """
    At, Bt = A.T.copy(), B.T.copy()                                # (mv, N)
    flat = np.concatenate([At, Bt], axis=1)                        # (mv, 2N)
    variance = np.var(flat, axis=1)
    flat_out = np.ptp(flat, axis=1) <= _EPS
    d = AB.shape[0]
    S1 = np.empty((d, At.shape[0]))
    ST = np.empty_like(S1)
    for j in range(d):
        ABj = AB[j].T.copy()
        S1[j] = _ratio(np.mean(Bt * (ABj - At), axis=1), variance)
        ST[j] = _ratio(0.5 * np.mean((At - ABj) ** 2, axis=1), variance)
    S1[:, flat_out] = 0.0
    ST[:, flat_out] = 0.0
    estimates = {"S1": S1, "ST": ST}
    if BA is not None:
        AtBt = At * Bt
        pairs = []
        for j in range(d):
            BAj = BA[j].T.copy()
            for i in range(j + 1, d):
                ABi = AB[i].T.copy()
                Vji = _ratio(np.mean(BAj * ABi - AtBt, axis=1), variance)
                pairs.append(Vji - S1[j] - S1[i])
        S2 = np.array(pairs).reshape(-1, At.shape[0])
        S2[:, flat_out] = 0.0
        estimates["S2"] = S2
    return estimates


def _bootstrap_estimates(A: np.ndarray, B: np.ndarray, AB: np.ndarray, BA: np.ndarray | None,
                         r: np.ndarray, flat_out: np.ndarray,
                         max_block_elements: int) -> dict[str, np.ndarray]:
    """Resampled S1, ST ``(d, mv, R)`` (and S2 ``(pairs, mv, R)``) for the indices ``r``.

    ``flat_out`` ``(mv,)`` marks the outputs whose resampled ``[A, B]`` span at most machine
    epsilon (their estimates are 0, as in SALib).

    SALib's resampled means are sums over axis 0 of ``(N, R)`` arrays such as
    ``B[r]·(AB_j[r] − A[r])``, which NumPy adds row after row; the product of the resampled
    values is the resampled product, so the per-sample terms are formed once and only their
    sequential resampled sums are taken (:func:`_resampled_sums`), with the same rounding.
    """
    N, R = r.shape
    d, _, mv = AB.shape
    # Variance of the resampled [A, B] (np.var over axis 0 of the (2N, R) stack, per output).
    sums = _resampled_sums(A, r, max_block_elements)
    sums = _resampled_sums(B, r, max_block_elements, start=sums)
    mean = sums / (2 * N)                                           # (R, mv)

    def squared_deviation(part: np.ndarray, columns: slice) -> None:
        np.subtract(part, mean[:, columns], out=part)
        np.multiply(part, part, out=part)

    squares = _resampled_sums(A, r, max_block_elements, transform=squared_deviation)
    squares = _resampled_sums(B, r, max_block_elements, start=squares,
                              transform=squared_deviation)
    variance = squares / (2 * N)                                    # (R, mv)

    # Per-sample terms of the first-order and total numerators, (N, d, mv) each.
    diff = AB.transpose(1, 0, 2) - A[:, None, :]                    # AB_j − A
    first = B[:, None, :] * diff
    total = diff * diff                                             # = (A − AB_j)²
    del diff
    terms = np.concatenate([first.reshape(N, -1), total.reshape(N, -1)], axis=1)
    del first, total
    numerators = _resampled_sums(terms, r, max_block_elements) / N  # (R, 2·d·mv)
    del terms
    numerators = numerators.reshape(R, 2, d, mv)
    S1 = _ratio(numerators[:, 0], variance[:, None, :])             # (R, d, mv)
    ST = _ratio(0.5 * numerators[:, 1], variance[:, None, :])
    # Resampled [A, B] spanning at most eps (flat_out): SALib returns zeros.
    S1[:, :, flat_out] = 0.0
    ST[:, :, flat_out] = 0.0
    estimates = {"S1": S1.transpose(1, 2, 0).copy(), "ST": ST.transpose(1, 2, 0).copy()}
    if BA is not None:
        upper_j, upper_i = np.triu_indices(d, k=1)
        AtB = A * B
        V = np.empty((R, len(upper_j) * mv))
        done = 0
        for j in range(d - 1):                                       # pairs (j, i > j)
            pair_terms = BA[j][:, None, :] * AB[j + 1:].transpose(1, 0, 2) - AtB[:, None, :]
            width = pair_terms.shape[1] * mv
            V[:, done:done + width] = _resampled_sums(pair_terms.reshape(N, -1), r,
                                                      max_block_elements) / N
            done += width
        V = _ratio(V.reshape(R, len(upper_j), mv), variance[:, None, :])
        S2 = V - S1[:, upper_j] - S1[:, upper_i]
        S2[:, :, flat_out] = 0.0
        estimates["S2"] = S2.transpose(1, 2, 0).copy()
    return estimates


def _resampled_sums(
    table: np.ndarray,
    r: np.ndarray,
    max_block_elements: int,
    start: np.ndarray | None = None,
    transform: Callable[[np.ndarray, slice], None] | None = None,
) -> np.ndarray:
    """``Σ_i table[r[i, s], c]`` for every resample ``s`` and column ``c``, shape ``(R, C)``.

    The terms are added in the order ``i = 0, 1, ...`` onto ``start`` (when given), one at a
    time, exactly as NumPy reduces axis 0 of ``table[r]`` (never pairwise). ``transform``
    may modify each gathered ``(rows, R, columns)`` block in place before it is added (it
    gets the block and the slice of columns it holds). Works on
    blocks of rows and columns of at most about ``max_block_elements`` floats.
    """
    N, R = r.shape
    C = table.shape[1]
    columns = max(1, min(C, max_block_elements // R))
    rows = max(1, min(N, max_block_elements // (R * columns), _CACHE_ELEMENTS // (R * columns)))
    out = np.empty((R, C))
    for c0 in range(0, C, columns):
        cs = slice(c0, min(C, c0 + columns))
        part_table = np.ascontiguousarray(table[:, cs])
        width = part_table.shape[1]
        buffer = np.empty((rows + 1, R, width))
        acc = None if start is None else start[:, cs]
        for i0 in range(0, N, rows):
            idx = r[i0:i0 + rows]
            n = len(idx)
            if acc is None:
                block = buffer[:n]
                np.take(part_table, idx, axis=0, out=block, mode="clip")
                if transform is not None:
                    transform(block, cs)
            else:
                block = buffer[:n + 1]
                block[0] = acc
                np.take(part_table, idx, axis=0, out=block[1:], mode="clip")
                if transform is not None:
                    transform(block[1:], cs)
            acc = np.add.reduce(block, axis=0)
        out[:, cs] = acc
    return out
