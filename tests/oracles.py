"""Oracles of the tests (and benchmarks): slow, independent solutions to check the package by.

Not part of the package: no study runs them. ``pah_reference_solution`` solves one sample of
Model 2 with scipy's LSODA beat by beat (no acceleration, no fixed step), for the batched
solver's results to be compared with (tests/test_pah.py, benchmarks/bench_pah.py).
``second_order_from_design`` gives second-order Sobol' indices of a simulated second-order
Saltelli design by SALib's own ``analyze`` (tests/test_sobol.py): no stage reports them.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import pandas as pd
from metacirc.analysis.sobol import SECOND_ORDER_COLUMNS
from metacirc.models import pah
from metacirc.models.base import OK
from SALib.analyze import sobol as salib_sobol
from scipy.integrate import solve_ivp


def pah_reference_solution(
    params_row: np.ndarray,
    y0_row: np.ndarray,
    samples_per_cycle: int = 200,
    rtol: float = 1e-8,
    atol: float = 1e-9,
    tolerance: float = 1e-7,
    max_cycles: int = 400,
) -> tuple[np.ndarray, int]:
    """One sample solved by scipy's LSODA (stiff/non-stiff switching), for checks.

    The same equations as the batched solver (:func:`metacirc.models.pah.pah_rhs`; states
    in mL and µm, time in s), integrated beat by beat from ``y0_row`` without acceleration
    until no state changes by more than ``tolerance`` (relative) over a beat. Returns the
    observables of the final beat on the output grid, (samples_per_cycle + 1,
    :data:`metacirc.models.pah.N_OBSERVED`), in the model's units (mmHg, mL/s, mL), and the
    beats integrated. Slow (about 10 ms per beat).
    """
    p = np.ascontiguousarray(params_row, dtype=np.float64)
    period = p[pah.PERIOD]

    def fun(t: float, y: np.ndarray) -> np.ndarray:
        dydt = np.empty(pah.N_STATES)
        pah.pah_rhs(t, np.ascontiguousarray(y), p, dydt)
        return dydt

    y = np.array(y0_row, dtype=np.float64)
    grid = np.linspace(0.0, period, samples_per_cycle + 1)
    for cycle in range(max_cycles):
        t0 = cycle * period
        run = solve_ivp(fun, (t0, t0 + period), y, method="LSODA", t_eval=t0 + grid,
                        rtol=rtol, atol=atol)
        if not run.success:
            raise RuntimeError(
                f"pah_reference_solution: LSODA failed in beat {cycle}: {run.message}")
        y_next = run.y[:, -1]
        change = np.max(np.abs(y_next - y) / np.maximum(np.abs(y_next), 1e-6))
        y = y_next
        if change < tolerance:
            break
    observed = np.empty((samples_per_cycle + 1, pah.N_OBSERVED))
    for k in range(samples_per_cycle + 1):
        pah.pah_observe(t0 + grid[k], np.ascontiguousarray(run.y[:, k]), p, observed[k])
    return observed, cycle + 1


def second_order_from_design(
    design: pd.DataFrame,
    results: pd.DataFrame,
    problem: Mapping[str, Any],
    output_names: Sequence[str],
    seed: int,
    conf_level: float = 0.95,
    num_resamples: int = 100,
) -> tuple[pd.DataFrame, dict[str, int]]:
    """Second-order indices S2 (dimensionless) of a second-order Saltelli design, by SALib.

    ``design``: ``sample_id`` plus the inputs of ``problem``, ``(2d + 2)·N`` rows in SALib's
    order by ``sample_id``; ``results``: ``sample_id``, ``status`` and the
    ``output_names`` columns, rows in any order. A base-sample block with a missing run, a
    status other than ``ok`` or a non-finite output is dropped (the same blocks for every
    output), as :func:`metacirc.analysis.sobol.sobol_from_design` drops them; each output
    is then analysed by ``SALib.analyze.sobol.analyze`` (bootstrap seeded with
    ``seed + 1``: SALib ignores a seed of 0). Returns the table of
    :data:`~metacirc.analysis.sobol.SECOND_ORDER_COLUMNS`, one row per output and input
    pair ``input < input_2`` in the order of ``problem["names"]``, and
    ``{"blocks_total", "blocks_kept", "blocks_dropped"}``.
    """
    names = list(problem["names"])
    block = 2 * len(names) + 2
    if len(design) % block:
        raise ValueError(f"second_order_from_design: {len(design)} rows are not a second-order "
                         f"Saltelli design of {len(names)} inputs (blocks of {block} rows)")
    ids = pd.DataFrame({"sample_id": np.sort(design["sample_id"].to_numpy())})
    runs = ids.merge(results[["sample_id", "status", *output_names]], on="sample_id",
                     how="left")
    values = runs[list(output_names)].to_numpy(dtype=float)
    ok = (runs["status"] == OK).to_numpy() & np.isfinite(values).all(axis=1)
    kept = ok.reshape(-1, block).all(axis=1)
    values = values.reshape(-1, block, len(output_names))[kept].reshape(-1, len(output_names))
    rows = []
    for k, output in enumerate(output_names):
        indices = salib_sobol.analyze(dict(problem), values[:, k], calc_second_order=True,
                                      num_resamples=num_resamples, conf_level=conf_level,
                                      seed=int(seed) + 1)
        for i in range(len(names)):
            for j in range(i + 1, len(names)):
                rows.append((output, names[i], names[j], indices["S2"][i, j],
                             indices["S2_conf"][i, j]))
    info = {"blocks_total": int(kept.size), "blocks_kept": int(kept.sum()),
            "blocks_dropped": int((~kept).sum())}
    return pd.DataFrame(rows, columns=list(SECOND_ORDER_COLUMNS)), info
