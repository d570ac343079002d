"""Batched inverse problems: recovery, bounds, non-identifiability, fixed inputs, seeds."""

from __future__ import annotations

import os
import warnings

import numpy as np
import pandas as pd
import pytest

os.environ.setdefault("TF_CPP_MIN_LOG_LEVEL", "2")
import tensorflow as tf
from metacirc.analysis.inverse import (
    ERROR_COLUMNS,
    UnreachedTargetWarning,
    error_table,
    errors_percent_of_range,
    solve_inverse,
)
from metacirc.plots.inverse import plot_inverse_history, plot_recovered

LOWER = np.array([0.0, 10.0, -5.0])
UPPER = np.array([1.0, 30.0, 5.0])
MIXING = np.array([[1.0, 0.5, 0.0], [0.0, 1.0, 0.3], [0.4, 0.0, 1.0], [0.2, 0.2, 0.2]])


def _unit(x: tf.Tensor) -> tf.Tensor:
    return (x - tf.constant(LOWER, x.dtype)) / tf.constant(UPPER - LOWER, x.dtype)


def identifiable(x: tf.Tensor) -> tf.Tensor:
    """Four outputs: u = A·z (A full rank, z the normalised inputs), y = 10·u + 0.5·u²."""
    u = tf.matmul(_unit(x), tf.constant(MIXING.T, x.dtype))
    return 10.0 * u + 0.5 * tf.square(u)


def sum_only(x: tf.Tensor) -> tf.Tensor:
    """Two outputs: z1 + z2 (so z1 and z2 are not identifiable apart) and z3."""
    z = _unit(x)
    return tf.stack([z[:, 0] + z[:, 1], z[:, 2]], axis=1)


def _truth(n: int, seed: int) -> np.ndarray:
    unit = np.random.default_rng(seed).uniform(0.1, 0.9, size=(n, LOWER.size))
    return LOWER + unit * (UPPER - LOWER)


def _targets(forward, truth: np.ndarray) -> np.ndarray:
    return forward(tf.constant(truth, tf.float64)).numpy()


def test_recovers_identifiable_parameters_within_one_percent_of_range(tmp_path):
    truth = _truth(20, seed=1)
    targets = _targets(identifiable, truth)
    result = solve_inverse(identifiable, targets, LOWER, UPPER, targets.std(axis=0),
                           starts=3, iterations=1500, learning_rate=0.05, seed=0)
    errors = errors_percent_of_range(result.estimates, truth, LOWER, UPPER)
    assert np.abs(errors).max() < 1.0
    assert result.estimates.shape == (20, 3)
    assert result.start_estimates.shape == (20, 3, 3)
    assert result.misfit.shape == (20, 3)
    assert (result.start_estimates >= LOWER).all() and (result.start_estimates <= UPPER).all()
    np.testing.assert_array_equal(result.best_start, result.misfit.argmin(axis=1))
    assert result.history.shape == (result.history_iterations.size, 3, 3)
    assert result.history_iterations[-1] == result.iterations_run

    table = error_table(errors, ["a", "b", "c"])
    assert list(table.columns) == list(ERROR_COLUMNS)
    assert list(table["parameter"]) == ["a", "b", "c"]
    assert (table["max_abs_error_percent"] >= table["mean_abs_error_percent"]).all()

    history_png = tmp_path / "history.png"
    plot_inverse_history(result.history, ["a", "b", "c"], truth[0], history_png,
                         iterations=result.history_iterations, lower=LOWER, upper=UPPER)
    recovered_png = tmp_path / "recovered.png"
    plot_recovered(truth[:, 1], result.estimates[:, 1], "b", recovered_png)
    for png in (history_png, recovered_png):
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        assert png.stat().st_size > 5000
        assert png.with_suffix(".pdf").stat().st_size > 1000


def test_non_identifiable_direction_shows_as_spread_across_starts():
    truth = _truth(6, seed=2)
    targets = _targets(sum_only, truth)
    result = solve_inverse(sum_only, targets, LOWER, UPPER, np.ones(2), starts=6,
                           iterations=800, learning_rate=0.05, seed=3)
    assert result.misfit.min(axis=1).max() < 1e-6
    spread = result.spread()
    assert np.median(spread[:, 0]) > 0.05 and np.median(spread[:, 1]) > 0.05
    assert spread[:, 2].max() < 0.01


def test_fixed_inputs_stay_at_their_values_and_stopping_rule_stops_early():
    truth = _truth(5, seed=4)
    truth[:, 1] = 22.5
    targets = _targets(identifiable, truth)
    result = solve_inverse(identifiable, targets, LOWER, UPPER, targets.std(axis=0),
                           starts=2, iterations=5000, tolerance=1e-4, patience=50, seed=0,
                           estimate=[True, False, True], fixed_values=[0.0, 22.5, 0.0])
    np.testing.assert_array_equal(result.start_estimates[:, :, 1], 22.5)
    np.testing.assert_array_equal(result.history[:, :, 1], 22.5)
    assert result.converged and result.iterations_run < 5000
    assert np.abs(errors_percent_of_range(result.estimates, truth, LOWER, UPPER)).max() < 1.0
    assert (result.spread()[:, 1] == 0).all()


def test_same_seed_gives_the_same_result_and_another_seed_other_starts():
    truth = _truth(4, seed=5)
    targets = _targets(identifiable, truth)
    runs = [solve_inverse(identifiable, targets, LOWER, UPPER, np.ones(4), starts=2,
                          iterations=60, seed=seed) for seed in (7, 7, 8)]
    np.testing.assert_array_equal(runs[0].start_estimates, runs[1].start_estimates)
    np.testing.assert_array_equal(runs[0].misfit, runs[1].misfit)
    np.testing.assert_array_equal(runs[0].history, runs[1].history)
    assert not np.array_equal(runs[0].history[0], runs[2].history[0])


def test_rejects_bad_arguments_with_the_field_named():
    targets = np.zeros((2, 4))
    with pytest.raises(ValueError, match="output_scale"):
        solve_inverse(identifiable, targets, LOWER, UPPER, np.zeros(4), iterations=1)
    with pytest.raises(ValueError, match="fixed_values"):
        solve_inverse(identifiable, targets, LOWER, UPPER, np.ones(4), iterations=1,
                      estimate=[True, False, True])
    with pytest.raises(ValueError, match="fixed_values"):
        solve_inverse(identifiable, targets, LOWER, UPPER, np.ones(4), iterations=1,
                      estimate=[True, False, True], fixed_values=[0.0, 99.0, 0.0])
    with pytest.raises(ValueError, match="bounds"):
        solve_inverse(identifiable, targets, UPPER, LOWER, np.ones(4), iterations=1)


def test_a_misfit_that_is_never_finite_leaves_each_start_at_its_starting_point_in_bounds():
    truth = _truth(3, seed=6)
    targets = _targets(identifiable, truth)
    with pytest.warns(UnreachedTargetWarning, match="3 of 3 inverse problems did not reach"):
        result = solve_inverse(identifiable, targets + 1.0, LOWER, UPPER, np.full(4, 1e-30),
                               starts=2, iterations=20, seed=0)
    assert not np.isfinite(result.misfit).any() and not result.reached.any()
    for estimates in (result.estimates, result.start_estimates):
        assert np.isfinite(estimates).all()
        assert (estimates >= LOWER).all() and (estimates <= UPPER).all()
    # the second input lies in [10, 30]: not the zeros the best-estimate array starts from
    assert (result.estimates[:, 1] >= 10.0).all()
    # the estimates are the starts: the first recorded iterate of problem 0's starts
    np.testing.assert_array_equal(result.start_estimates[0], result.history[0])


def test_an_unreachable_target_is_flagged_and_warned_about_naming_the_problem():
    truth = _truth(3, seed=7)
    targets = _targets(identifiable, truth)
    targets[1] = [1e3, -1e3, 1e3, 1e3]  # far outside what the forward map can produce
    with pytest.warns(UnreachedTargetWarning) as caught:
        result = solve_inverse(identifiable, targets, LOWER, UPPER, np.ones(4), starts=2,
                               iterations=400, seed=0)
    (message,) = [str(w.message) for w in caught]
    assert "1 of 3 inverse problems" in message and "problems 1 (misfit" in message
    np.testing.assert_array_equal(result.reached, [True, False, True])
    assert result.misfit[1].min() > 1e4
    assert result.at_bound[1].any() and not result.at_bound[[0, 2]].any()
    assert result.at_bound.shape == (3, 3)
    # reachable problems stay silent, and inputs held fixed are never at a bound
    with warnings.catch_warnings():
        warnings.simplefilter("error", UnreachedTargetWarning)
        fixed = solve_inverse(identifiable, targets[[0, 2]], LOWER, UPPER, np.ones(4),
                              starts=2, iterations=400, seed=0, estimate=[True, True, False],
                              fixed_values=truth[[0, 2]])
    assert fixed.reached.all() and not fixed.at_bound[:, 2].any()
    with pytest.raises(ValueError, match="misfit_limit"):
        solve_inverse(identifiable, targets, LOWER, UPPER, np.ones(4), misfit_limit=0)


def test_errors_percent_of_range_is_the_papers_formula():
    errors = errors_percent_of_range(np.array([[0.5, 20.0, 1.0]]),
                                     np.array([[0.4, 25.0, 1.0]]), LOWER, UPPER)
    np.testing.assert_allclose(errors, [[10.0, -25.0, 0.0]])
    table = error_table(np.array([[10.0, -25.0, 0.0], [-30.0, 5.0, 0.0]]), ["a", "b", "c"])
    expected = pd.DataFrame({"parameter": ["a", "b", "c"],
                             "mean_abs_error_percent": [20.0, 15.0, 0.0],
                             "max_abs_error_percent": [30.0, 25.0, 0.0],
                             "mean_error_percent": [-10.0, -10.0, 0.0],
                             "problems": [2, 2, 2]})
    pd.testing.assert_frame_equal(table, expected)
