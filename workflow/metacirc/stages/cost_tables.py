"""The cost tables, rebuilt from this study's measured times (the paper's Table t:cost and
appendix Table t:cost_models), with the paper's figures beside ours.

Measured: the fit time of every method at every training size (the sweep's timings
table, ``assessment/timings.csv``), the
seconds of each Sobol' source, of the batched inverse problems and of the UQ, and the
0D model's own cost from the simulation shards' Snakemake ``benchmark:`` files (wall
seconds of one-thread shards over the runs they made). Where a task was not run on the
0D model (an inverse problem of Model 1 or 3, the UQ of the inverse problem), its cost
is extrapolated from the measured per-run cost and the number of runs the task needs, and
the table says so.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pandas as pd

#: The paper's Table t:cost_models (seconds), by model name.
PAPER_ZERO_D = {
    "liver": {"one simulation": 1.93, "sensitivity analysis": 3 * 86400,
              "inverse problem": 20 * 60, "uncertainty quantification": 8 * 3600,
              "UQ of the inverse problem": 97 * 86400},
    "pah": {"one simulation": 0.3, "sensitivity analysis": 4 * 3600,
            "inverse problem": 5 * 60, "uncertainty quantification": 50 * 60,
            "UQ of the inverse problem": 34 * 86400},
    "perfusion": {"one simulation": 5.6, "sensitivity analysis": 2 * 86400,
                  "inverse problem": 5 * 3600, "uncertainty quantification": 15.5 * 3600,
                  "UQ of the inverse problem": 59 * 7 * 86400},
}
#: The paper's Table t:cost (qualitative), by task and method.
PAPER_METAMODEL = {
    "metamodel building (full training set)": {"nn": "Low", "pce": "Medium", "gp": "High"},
    "sensitivity analysis": {"nn": "Minutes", "pce": "Free", "gp": "Minutes"},
    "inverse problem": {"nn": "< a minute", "pce": "requires additional setup",
                        "gp": "requires additional setup"},
    "uncertainty quantification": {"nn": "Low", "pce": "requires additional setup",
                                   "gp": "requires additional setup"},
}


def zero_d_run_seconds(shard_seconds: list[float], runs: int) -> float:
    """Seconds of one 0D run on one core: the shards' wall time over the runs they made."""
    return float(np.sum(shard_seconds)) / max(1, runs)


def metamodel_costs(
    key: str,
    timings: pd.DataFrame | None,
    sensitivity: dict[str, Any] | None,
    inverse: dict[str, Any] | None,
    uq: dict[str, Any] | None,
) -> pd.DataFrame:
    """Rows ``model, task, method, seconds, detail, paper`` of one study entry.

    ``timings``: one row per (method, n_train) with ``fit_seconds``; a method that fitted
    no size (capped below every size) has no row."""
    rows = []

    def add(task: str, method: str, seconds: float, detail: str) -> None:
        paper = PAPER_METAMODEL.get(task, {}).get(method, "")
        rows.append({"model": key, "task": task, "method": method,
                     "seconds": round(float(seconds), 3), "detail": detail, "paper": paper})

    if timings is not None and not timings.empty:
        fits = timings.drop_duplicates(["method", "n_train"])
        for method, rows_of in fits.groupby("method", sort=False):
            largest = rows_of.loc[rows_of["n_train"].idxmax()]
            add("metamodel building (full training set)", method, largest["fit_seconds"],
                f"n = {int(largest['n_train'])}")
            add("metamodel building (whole sweep)", method, rows_of["fit_seconds"].sum(),
                f"{len(rows_of)} sizes")
    if sensitivity is not None:
        for source, seconds in sensitivity.get("seconds", {}).items():
            if source != "0d":
                add("sensitivity analysis", source, seconds, "Sobol' indices")
    if inverse is not None:
        add("inverse problem", inverse["method"], inverse["seconds"],
            f"{inverse['problems']} problems x {inverse['starts']} starts in one batch")
    if uq is not None:
        add("uncertainty quantification", "nn", uq["inverse_seconds"] + uq["forward_nn_seconds"],
            f"{uq['problems']} inverse problems x {uq['starts']} starts, then forward")
    return pd.DataFrame(rows)


def zero_d_costs(
    key: str,
    model: str,
    run_seconds: float,
    design_runs: int,
    design_seconds: float,
    inverse_reference: dict[str, Any] | None,
    uq: dict[str, Any] | None,
    estimated_inputs: int,
    test_runs: int = 0,
    test_seconds: float = 0.0,
    scheme: str = "saltelli",
) -> pd.DataFrame:
    """Rows ``model, task, seconds, how, paper_seconds, ratio`` of the 0D model's costs.

    ``test_runs`` and ``test_seconds``: the entry's independent test set (its shards'
    wall seconds), the assessment's cost, reported apart from the design's; ``scheme``:
    the design's scheme (only a Saltelli design gives the 0D Sobol' indices)."""
    paper = PAPER_ZERO_D.get(model, {})
    if inverse_reference:
        inverse_seconds = inverse_reference["seconds_per_problem"]
        inverse_how = (f"measured on {inverse_reference['problems']} problems (batched least "
                       f"squares, per problem)")
        runs_per_problem = inverse_reference["runs_per_problem"]
    else:
        runs_per_problem = 30 * (estimated_inputs + 1)  # 30 evaluations of a batched Jacobian
        inverse_seconds = runs_per_problem * run_seconds
        inverse_how = f"extrapolated: {runs_per_problem} runs x measured run cost"
    samples = uq["problems"] if uq else 2048
    if uq and uq.get("model") == key:
        uq_seconds, uq_how = uq["forward_0d_seconds"], f"measured: {samples} runs"
    else:
        uq_seconds, uq_how = samples * run_seconds, f"extrapolated: {samples} runs"
    rows = [
        ("one simulation", run_seconds, "measured (one core, in a batch)"),
        ("sensitivity analysis" if scheme == "saltelli" else "design", design_seconds,
         f"measured: the {design_runs}-run {scheme} design"),
        ("inverse problem", inverse_seconds, inverse_how),
        ("uncertainty quantification", uq_seconds, uq_how),
        ("UQ of the inverse problem", samples * inverse_seconds,
         f"measured: all {samples} inverse problems"
         if inverse_reference and inverse_reference["problems"] == samples
         else f"extrapolated: {samples} inverse problems"),
    ]
    if test_runs:
        rows.append(("assessment (independent test set)", test_seconds,
                     f"measured: the {test_runs}-run test design"))
    table = pd.DataFrame(rows, columns=["task", "seconds", "how"])
    table.insert(0, "model", key)
    table["paper_seconds"] = [paper.get(task, np.nan) for task in table["task"]]
    table["ratio"] = table["paper_seconds"] / table["seconds"]
    return table
