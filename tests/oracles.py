"""Oracles of the tests (and benchmarks): slow, independent solutions to check the models by.

Not part of the package: no study runs them. ``pah_reference_solution`` solves one sample of
Model 2 with scipy's LSODA beat by beat (no acceleration, no fixed step), for the batched
solver's results to be compared with (tests/test_pah.py, benchmarks/bench_pah.py).
"""

from __future__ import annotations

import numpy as np
from metacirc.models import pah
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
