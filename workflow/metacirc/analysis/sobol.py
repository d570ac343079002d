"""Sobol' sensitivity indices: from a Saltelli design (0D model or emulator), or from a PCE.

Three routes give the same long table, one row per (output, input), columns
:data:`COLUMNS` (``S1``, ``ST`` first-order and total indices, dimensionless, in [0, 1] up to
estimator noise; ``*_conf`` the half-width of their bootstrap confidence interval at
``conf_level``):

* :func:`sobol_indices`: sample the SALib ``problem`` with Saltelli's scheme
  (``SALib.sample.sobol``), evaluate a batched function once on the whole design, analyse
  all outputs at once with :mod:`metacirc.analysis.saltelli_estimators` (SALib's
  ``SALib.analyze.sobol`` estimators and bootstrap, the same numbers);
* :func:`sobol_from_design`: the same analysis on a design that was simulated elsewhere (the
  0D model), where failed runs are dropped block by block;
* :func:`sobol_from_pce`: the indices of a polynomial chaos expansion, read from its
  coefficients by OpenTURNS (no confidence interval: ``*_conf`` is NaN).

Second-order indices S2 (design with ``second_order=True``) have the table layout
:data:`SECOND_ORDER_COLUMNS` (no stage reports them; the tests' oracle computes them).

Design layout: SALib writes, for each base sample, one *block* of consecutive rows
``A, AB_1..AB_d, [BA_1..BA_d,] B`` (``2d + 2`` rows with second order, ``d + 2`` without).
A run that failed (status not ``ok`` or a non-finite output) breaks the estimator for its
whole block, so the block is dropped and the analysis runs on the kept blocks (SALib infers
the base size from the row count).

Bootstrap seed: ``SALib.analyze.sobol.analyze`` ignores a seed of 0 (it falls back to the
global NumPy generator), so the seed given here is turned into a nonzero one with
``numpy.random.SeedSequence`` (:func:`_bootstrap_seed`), which seeds SALib's resample draw;
the same seed always gives the same confidence intervals.
"""

from __future__ import annotations

import logging
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np
import pandas as pd
from SALib.sample import sobol as sobol_sample

from metacirc.analysis.saltelli_estimators import saltelli_indices
from metacirc.models.base import OK

log = logging.getLogger(__name__)

#: Columns of the first-order/total table, in order.
COLUMNS = ("output", "input", "S1", "S1_conf", "ST", "ST_conf")
#: Columns of the second-order table, in order (one row per output and pair of inputs).
SECOND_ORDER_COLUMNS = ("output", "input", "input_2", "S2", "S2_conf")
#: Columns of the ensemble table of :func:`ensemble_sobol`, in order.
ENSEMBLE_COLUMNS = ("output", "input", "S1", "S1_low", "S1_high", "ST", "ST_low", "ST_high",
                    "members")

#: A batched model: inputs ``(n, d)`` in physical units to outputs ``(n, m)``.
BatchFunction = Callable[[np.ndarray], np.ndarray]


def block_size(n_inputs: int, second_order: bool) -> int:
    """Rows per base sample of a Saltelli design: ``2d + 2`` or ``d + 2``."""
    return 2 * n_inputs + 2 if second_order else n_inputs + 2


def saltelli_evaluations(
    function: BatchFunction,
    problem: Mapping[str, Any],
    base_samples: int,
    seed: int,
    second_order: bool = False,
    output_names: Sequence[str] | None = None,
) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Sample ``problem`` with Saltelli's scheme and evaluate ``function`` once on it.

    Returns ``(design, results)`` in the layout of :func:`sobol_from_design`: ``design`` has
    ``sample_id`` plus one column per input (SALib row order), ``results`` has ``sample_id``,
    ``status`` (``ok`` where every output is finite, ``non_finite`` elsewhere) and one column
    per output (``output_names``, or ``y0, y1, ...``).
    """
    values = _saltelli_values(problem, base_samples, seed, second_order)
    return _evaluated(function, values, problem, output_names)


def _saltelli_values(problem: Mapping[str, Any], base_samples: int, seed: int,
                     second_order: bool) -> np.ndarray:
    """SALib's Saltelli design of ``problem`` (rows in SALib order, physical units)."""
    _check_problem(problem)
    if base_samples < 2 or base_samples & (base_samples - 1):
        raise ValueError(f"base_samples must be a power of two (2, 4, 8, ...), got {base_samples}")
    return sobol_sample.sample(
        dict(problem), base_samples, calc_second_order=second_order, seed=seed
    )


def _evaluated(function: BatchFunction, values: np.ndarray, problem: Mapping[str, Any],
               output_names: Sequence[str] | None) -> tuple[pd.DataFrame, pd.DataFrame]:
    """``(design, results)`` of :func:`saltelli_evaluations` for the design ``values``."""
    names = list(problem["names"])
    outputs = _evaluate(function, values)
    output_names = _output_names(output_names, outputs.shape[1])
    sample_id = np.arange(len(values), dtype=np.int64)
    design = pd.DataFrame(values, columns=names)
    design.insert(0, "sample_id", sample_id)
    results = pd.DataFrame(outputs, columns=output_names)
    finite = np.isfinite(outputs).all(axis=1)
    results.insert(0, "status", np.where(finite, OK, "non_finite"))
    results.insert(0, "sample_id", sample_id)
    return design, results


def sobol_indices(
    function: BatchFunction,
    problem: Mapping[str, Any],
    base_samples: int,
    seed: int,
    second_order: bool = False,
    output_names: Sequence[str] | None = None,
    conf_level: float = 0.95,
    num_resamples: int = 100,
) -> pd.DataFrame:
    """First-order and total Sobol' indices of every output of a batched ``function``.

    ``function(X)`` maps a ``(n, d)`` array of inputs (physical units, columns in the order
    of ``problem["names"]``) to a ``(n, m)`` (or ``(n,)``) array of outputs; it is called
    once on the whole Saltelli design of ``base_samples`` (a power of two) base samples,
    ``(d + 2)·N`` rows, or ``(2d + 2)·N`` with ``second_order``. ``seed`` seeds the design
    and the bootstrap. Returns the table of :data:`COLUMNS`; blocks with a non-finite output
    are dropped as in :func:`sobol_from_design` (a warning is logged).
    """
    design, results = saltelli_evaluations(
        function, problem, base_samples, seed, second_order, output_names
    )
    return _indices_of_evaluations(design, results, problem, second_order, seed, conf_level,
                                   num_resamples)


def _indices_of_evaluations(design: pd.DataFrame, results: pd.DataFrame,
                            problem: Mapping[str, Any], second_order: bool, seed: int,
                            conf_level: float, num_resamples: int) -> pd.DataFrame:
    """The table of :func:`sobol_indices` from its ``(design, results)``."""
    names = [c for c in results.columns if c not in ("sample_id", "status")]
    table, info = sobol_from_design(
        design, results, problem, names, second_order, seed,
        conf_level=conf_level, num_resamples=num_resamples,
    )
    if info["blocks_dropped"]:
        log.warning("sobol_indices: %d of %d base samples gave a non-finite output; dropped",
                    info["blocks_dropped"], info["blocks_total"])
    return table


def sobol_from_design(
    design: pd.DataFrame,
    results: pd.DataFrame,
    problem: Mapping[str, Any],
    output_names: Sequence[str],
    second_order: bool,
    seed: int,
    conf_level: float = 0.95,
    num_resamples: int = 100,
) -> tuple[pd.DataFrame, dict[str, int]]:
    """Indices from a Saltelli design that was already simulated.

    ``design``: ``sample_id`` plus the inputs of ``problem`` (SALib row order by
    ``sample_id``: ``(2d + 2)·N`` rows with ``second_order``, else ``(d + 2)·N``).
    ``results``: ``sample_id``, ``status`` and the ``output_names`` columns, rows in any
    order; missing rows, a status other than ``ok`` or a non-finite value of any of the
    ``output_names`` mark a run as failed, and its whole base-sample block is dropped (the
    same blocks for every output). Returns the table of :data:`COLUMNS` and
    ``{"blocks_total", "blocks_kept", "blocks_dropped"}``.
    """
    Y, info = _kept_outputs(design, results, problem, output_names, second_order)
    # first and total order only: the second-order estimates are not computed (pairs=False)
    table, _ = _analyze(problem, Y, output_names, second_order, seed, conf_level, num_resamples,
                        pairs=False)
    return table, info


def sobol_from_pce(
    chaos_results: Sequence[Any], output_names: Sequence[str], input_names: Sequence[str]
) -> pd.DataFrame:
    """Indices of polynomial chaos expansions, read from their coefficients by OpenTURNS.

    ``chaos_results`` are ``ot.FunctionalChaosResult`` objects, one per output or one with
    several output marginals; their marginals, in order, are the ``output_names``. Each has
    ``len(input_names)`` inputs. Returns the table of :data:`COLUMNS` with NaN ``*_conf``
    (the indices of a PCE are exact for the expansion).
    """
    import openturns as ot

    rows = []
    names = list(output_names)
    marginals = [
        (result, k)
        for result in chaos_results
        for k in range(result.getMetaModel().getOutputDimension())
    ]
    if len(marginals) != len(names):
        raise ValueError(
            f"sobol_from_pce: the chaos results have {len(marginals)} output marginals "
            f"but output_names has {len(names)} names"
        )
    for (result, k), output in zip(marginals, names, strict=True):
        d = result.getMetaModel().getInputDimension()
        if d != len(input_names):
            raise ValueError(
                f"sobol_from_pce: the chaos result of output {output!r} has {d} inputs "
                f"but input_names has {len(input_names)} names"
            )
        indices = ot.FunctionalChaosSobolIndices(result)
        for i, name in enumerate(input_names):
            rows.append((output, name, indices.getSobolIndex(i, k), np.nan,
                         indices.getSobolTotalIndex(i, k), np.nan))
    return pd.DataFrame(rows, columns=list(COLUMNS))


def ensemble_sobol(
    functions: Sequence[BatchFunction],
    problem: Mapping[str, Any],
    base_samples: int,
    seed: int,
    output_names: Sequence[str] | None = None,
    interval: tuple[float, float] = (0.025, 0.975),
    conf_level: float = 0.95,
    num_resamples: int = 100,
) -> pd.DataFrame:
    """Indices of each member of an ensemble of emulators on one design, with an interval.

    Every member is evaluated on the same Saltelli design (first and total order). For each
    (output, input), ``S1``/``ST`` are the means over members; ``*_low`` is the ``interval[0]``
    quantile over members of ``index − conf`` and ``*_high`` the ``interval[1]`` quantile of
    ``index + conf`` (member spread combined with each member's bootstrap half-width).
    Returns the table of :data:`ENSEMBLE_COLUMNS`.
    """
    if not functions:
        raise ValueError("ensemble_sobol: functions must hold at least one ensemble member")
    low_q, high_q = interval
    if not 0.0 <= low_q < high_q <= 1.0:
        raise ValueError(f"ensemble_sobol: interval must satisfy 0 <= low < high <= 1, "
                         f"got {interval}")
    tables = []
    # the members share the design: sampled once (what sobol_indices draws for this seed)
    values = _saltelli_values(problem, base_samples, seed, False)
    for member, function in enumerate(functions):
        design, results = _evaluated(function, values, problem, output_names)
        table = _indices_of_evaluations(design, results, problem, False, seed, conf_level,
                                        num_resamples)
        tables.append(table.assign(member=member))
    members = pd.concat(tables, ignore_index=True)
    for index in ("S1", "ST"):
        members[f"{index}_lower"] = members[index] - members[f"{index}_conf"]
        members[f"{index}_upper"] = members[index] + members[f"{index}_conf"]
    grouped = members.groupby(["output", "input"], sort=False)
    ensemble = pd.DataFrame({
        "S1": grouped["S1"].mean(),
        "S1_low": grouped["S1_lower"].quantile(low_q),
        "S1_high": grouped["S1_upper"].quantile(high_q),
        "ST": grouped["ST"].mean(),
        "ST_low": grouped["ST_lower"].quantile(low_q),
        "ST_high": grouped["ST_upper"].quantile(high_q),
        "members": grouped["member"].nunique(),
    }).reset_index()
    return ensemble[list(ENSEMBLE_COLUMNS)]


def coverage(reference: pd.DataFrame, interval: pd.DataFrame, index: str = "ST") -> float:
    """Fraction of (output, input) pairs whose reference ``index`` lies in the interval.

    ``reference`` has ``output``, ``input`` and ``index`` (e.g. the 0D model's indices);
    ``interval`` has ``output``, ``input``, ``{index}_low`` and ``{index}_high`` (e.g. from
    :func:`ensemble_sobol`). Pairs present in only one table are ignored; none in common is
    an error.
    """
    if index not in ("S1", "ST"):
        raise ValueError(f"coverage: index must be 'S1' or 'ST', got {index!r}")
    low, high = f"{index}_low", f"{index}_high"
    for name, table, needed in (("reference", reference, index), ("interval", interval, low),
                                ("interval", interval, high)):
        if needed not in table.columns:
            raise ValueError(f"coverage: the {name} table has no column {needed!r}")
    merged = reference[["output", "input", index]].merge(
        interval[["output", "input", low, high]], on=["output", "input"], how="inner"
    )
    if merged.empty:
        raise ValueError("coverage: the reference and interval tables share no (output, input)")
    inside = (merged[index] >= merged[low]) & (merged[index] <= merged[high])
    return float(inside.mean())


def _check_problem(problem: Mapping[str, Any]) -> None:
    for key in ("num_vars", "names", "bounds"):
        if key not in problem:
            raise ValueError(f"SALib problem: missing key {key!r} (needs num_vars, names, bounds)")
    if problem["num_vars"] != len(problem["names"]):
        raise ValueError(
            f"SALib problem: num_vars is {problem['num_vars']} but there are "
            f"{len(problem['names'])} names"
        )
    if "groups" in problem and problem["groups"] is not None:
        raise ValueError("SALib problem: groups are not supported here")


def _output_names(names: Sequence[str] | None, m: int) -> list[str]:
    if names is None:
        return [f"y{k}" for k in range(m)]
    if len(names) != m:
        raise ValueError(f"output_names has {len(names)} names but the function gives {m} outputs")
    return [str(n) for n in names]


def _evaluate(function: BatchFunction, values: np.ndarray) -> np.ndarray:
    outputs = np.asarray(function(values), dtype=float)
    if outputs.ndim == 1:
        outputs = outputs[:, None]
    if outputs.ndim != 2 or outputs.shape[0] != len(values):
        raise ValueError(
            f"the function must return an array of shape (n, m) with n = {len(values)} rows, "
            f"got shape {outputs.shape}"
        )
    return outputs


def _kept_outputs(
    design: pd.DataFrame,
    results: pd.DataFrame,
    problem: Mapping[str, Any],
    output_names: Sequence[str],
    second_order: bool,
) -> tuple[np.ndarray, dict[str, int]]:
    """Outputs ``(kept rows, m)`` of the complete blocks, and the block counts."""
    _check_problem(problem)
    names = list(problem["names"])
    for table, label, needed in ((design, "design", ["sample_id", *names]),
                                 (results, "results", ["sample_id", "status", *output_names])):
        missing = [c for c in needed if c not in table.columns]
        if missing:
            raise ValueError(f"{label} table lacks column(s) {missing}")
    if not output_names:
        raise ValueError("output_names must name at least one output column")
    if results["sample_id"].duplicated().any():
        raise ValueError("results table: sample_id values must be unique")
    design = design.sort_values("sample_id", kind="stable").reset_index(drop=True)
    if not np.array_equal(design["sample_id"].to_numpy(), np.arange(len(design))):
        raise ValueError("design table: sample_id must be 0, 1, ..., n − 1 (SALib row order)")
    size = block_size(len(names), second_order)
    if len(design) == 0 or len(design) % size:
        raise ValueError(
            f"design table has {len(design)} rows, not a positive multiple of the block size "
            f"{size} ({'2d + 2' if second_order else 'd + 2'} with d = {len(names)}); "
            "check second_order"
        )
    _check_block_structure(design[names].to_numpy(dtype=float), size, second_order)
    merged = design[["sample_id"]].merge(
        results[["sample_id", "status", *output_names]], on="sample_id", how="left"
    )
    Y = merged[list(output_names)].to_numpy(dtype=float)
    good = (merged["status"] == OK).to_numpy() & np.isfinite(Y).all(axis=1)
    keep = good.reshape(-1, size).all(axis=1)
    info = {
        "blocks_total": int(keep.size),
        "blocks_kept": int(keep.sum()),
        "blocks_dropped": int(keep.size - keep.sum()),
    }
    if info["blocks_kept"] < 2:
        raise ValueError(
            f"only {info['blocks_kept']} of {info['blocks_total']} base-sample blocks have "
            "every run ok with finite outputs; at least 2 are needed"
        )
    rows = np.repeat(keep, size)
    return Y[rows], info


def _check_block_structure(X: np.ndarray, size: int, second_order: bool) -> None:
    """Check each block is ``A, AB_j, [BA_j,] B`` (catches a wrong ``second_order`` flag)."""
    d = X.shape[1]
    blocks = X.reshape(-1, size, d)
    A, B = blocks[:, 0, :], blocks[:, -1, :]
    for j in range(d):
        expected = A.copy()
        expected[:, j] = B[:, j]
        if not np.array_equal(blocks[:, 1 + j, :], expected):
            raise ValueError(
                f"design table is not a Saltelli design in SALib row order with "
                f"second_order={second_order}: row AB_{j} of a block is not A with input {j} "
                "taken from B"
            )
        if second_order:
            expected = B.copy()
            expected[:, j] = A[:, j]
            if not np.array_equal(blocks[:, 1 + d + j, :], expected):
                raise ValueError(
                    f"design table is not a second-order Saltelli design in SALib row order: "
                    f"row BA_{j} of a block is not B with input {j} taken from A"
                )


def _bootstrap_seed(seed: int) -> int:
    """A nonzero seed for SALib's analyze (which ignores 0), fixed by ``seed``."""
    value = int(np.random.SeedSequence(seed).generate_state(1, dtype=np.uint32)[0])
    return value or 1


def _analyze(
    problem: Mapping[str, Any],
    Y: np.ndarray,
    output_names: Sequence[str],
    second_order: bool,
    seed: int,
    conf_level: float,
    num_resamples: int,
    pairs: bool = True,
) -> tuple[pd.DataFrame, pd.DataFrame | None]:
    """SALib's Sobol' analysis of every column of ``Y`` at once; a constant output gives NaN.

    The numbers are those of ``SALib.analyze.sobol.analyze`` on each column with
    ``seed=_bootstrap_seed(seed)``, computed for all outputs together by
    :func:`metacirc.analysis.saltelli_estimators.saltelli_indices`. ``pairs=False``: no
    second-order table (``None``) even for a second-order design, its estimates skipped.
    """
    names = list(problem["names"])
    d = len(names)
    for k, output in enumerate(output_names):
        if np.ptp(Y[:, k]) == 0.0:
            log.warning("Sobol' analysis: output %s is constant; its indices are NaN", output)
    S = saltelli_indices(Y, d, second_order, _bootstrap_seed(seed), conf_level, num_resamples,
                         pairs=pairs)
    m = len(output_names)
    table = pd.DataFrame({
        "output": np.repeat(np.asarray(output_names, dtype=object), d),
        "input": np.tile(np.asarray(names, dtype=object), m),
        "S1": S["S1"].ravel(), "S1_conf": S["S1_conf"].ravel(),
        "ST": S["ST"].ravel(), "ST_conf": S["ST_conf"].ravel(),
    })[list(COLUMNS)]
    if not second_order or not pairs:
        return table, None
    upper_j, upper_i = np.triu_indices(d, k=1)
    second = pd.DataFrame({
        "output": np.repeat(np.asarray(output_names, dtype=object), len(upper_j)),
        "input": np.tile(np.asarray(names, dtype=object)[upper_j], m),
        "input_2": np.tile(np.asarray(names, dtype=object)[upper_i], m),
        "S2": S["S2"][:, upper_j, upper_i].ravel(),
        "S2_conf": S["S2_conf"][:, upper_j, upper_i].ravel(),
    })[list(SECOND_ORDER_COLUMNS)]
    return table, second
