"""What the Sobol' stages no longer compute gives the numbers they gave: the 0D indices of a
second-order design without its second-order estimates, and the ensemble's members on one
shared design."""

from __future__ import annotations

import numpy as np
import pandas as pd
from metacirc.analysis.saltelli_estimators import saltelli_indices
from metacirc.analysis.sobol import (
    _analyze,
    _kept_outputs,
    ensemble_sobol,
    saltelli_evaluations,
    sobol_from_design,
    sobol_indices,
)
from SALib.sample import sobol as sobol_sample

PROBLEM = {"num_vars": 4, "names": ["a", "b", "c", "e"], "bounds": [[0.0, 1.0]] * 4}


def _model(X: np.ndarray) -> np.ndarray:
    return np.column_stack([np.sin(3.0 * X[:, 0]) + X[:, 1] * X[:, 2],
                            X[:, 3] ** 2 + 0.5 * X[:, 0] * X[:, 3]])


def test_first_and_total_indices_are_the_same_without_the_pairs():
    X = sobol_sample.sample(PROBLEM, 128, calc_second_order=True, seed=2)
    Y = _model(X)
    full = saltelli_indices(Y, 4, True, 9, 0.9, 40)
    lean = saltelli_indices(Y, 4, True, 9, 0.9, 40, pairs=False)
    assert "S2" in full and "S2" not in lean and "S2_conf" not in lean
    for key in ("S1", "S1_conf", "ST", "ST_conf"):
        np.testing.assert_array_equal(lean[key], full[key])


def test_zero_d_indices_of_a_second_order_design_are_unchanged():
    design, results = saltelli_evaluations(_model, PROBLEM, 64, seed=3, second_order=True,
                                           output_names=["y", "z"])
    results.loc[5, "status"] = "failed"  # one block dropped, as for a failed 0D run
    table, info = sobol_from_design(design, results, PROBLEM, ["y", "z"], True, seed=3)
    Y, _ = _kept_outputs(design, results, PROBLEM, ["y", "z"], True)
    with_pairs, pairs = _analyze(PROBLEM, Y, ["y", "z"], True, 3, 0.95, 100)
    assert pairs is not None and info["blocks_dropped"] == 1
    pd.testing.assert_frame_equal(table, with_pairs, check_exact=True)


def test_ensemble_members_share_one_design_and_give_each_members_indices():
    seen: list[np.ndarray] = []

    def member(scale: float):
        def predict(X: np.ndarray) -> np.ndarray:
            seen.append(X)
            return scale * _model(X) + X[:, :1]
        return predict

    functions = [member(s) for s in (0.9, 1.0, 1.1)]
    ensemble = ensemble_sobol(functions, PROBLEM, 128, seed=4, output_names=["y", "z"],
                              num_resamples=50)
    assert len(seen) == 3 and all(np.array_equal(seen[0], X) for X in seen[1:])
    tables = [sobol_indices(f, PROBLEM, 128, 4, False, ["y", "z"], 0.95, 50)
              for f in functions]  # each member alone, on its own draw of the design
    members = pd.concat(tables, ignore_index=True)
    grouped = members.assign(low=members["ST"] - members["ST_conf"]).groupby(
        ["output", "input"], sort=False)
    np.testing.assert_array_equal(ensemble["ST"].to_numpy(), grouped["ST"].mean().to_numpy())
    np.testing.assert_array_equal(ensemble["ST_low"].to_numpy(),
                                  grouped["low"].quantile(0.025).to_numpy())
