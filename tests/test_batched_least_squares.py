"""Batched bounded least squares (metacirc.analysis.batched_least_squares) on analytic
problems with known solutions: bounds inactive and active, failed runs, shared points,
scipy's least_squares as the oracle."""

from __future__ import annotations

import numpy as np
import pytest
from metacirc.analysis.batched_least_squares import (
    FTOL,
    GTOL,
    MAX_EVALUATIONS,
    START_FAILED,
    XTOL,
    batched_least_squares,
)
from scipy.optimize import least_squares

CONVERGED = (GTOL, FTOL, XTOL)


def rosenbrock(points: np.ndarray) -> np.ndarray:
    """Rosenbrock's function as two outputs, ``(10 x0², x0)``; with targets ``(10 x1, 1)``
    the residuals are ``10(x0² − x1)`` and ``x0 − 1``, whose minimum is at (1, 1)."""
    x = np.atleast_2d(points)
    return np.stack([10.0 * x[:, 0] ** 2, x[:, 0]], axis=1)


def shifted_rosenbrock(targets_x1: np.ndarray):
    """Rosenbrock with ``x1`` moved into the forward map: every problem its own valley."""

    def forward(points: np.ndarray) -> np.ndarray:
        return np.stack([10.0 * (points[:, 0] ** 2 - points[:, 1]), points[:, 0]], axis=1)

    return forward, np.stack([np.zeros_like(targets_x1), targets_x1], axis=1)


def monotone(points: np.ndarray) -> np.ndarray:
    """Separable and increasing: output ``i`` is ``x_i + 0.3 x_i³``."""
    return points + 0.3 * points**3


def test_rosenbrock_valleys_are_solved_with_the_bounds_inactive():
    # residuals 10(x0² − x1), x0 − a: the minimum (a, a²), zero cost, inside the box
    a = np.array([-0.8, -0.2, 0.3, 0.9, 1.4])
    forward, targets = shifted_rosenbrock(a)
    result = batched_least_squares(forward, targets, np.array([-2.0, -1.0]),
                                   np.array([2.0, 3.0]), max_evaluations=200)
    np.testing.assert_allclose(result.x, np.stack([a, a**2], axis=1), atol=1e-5)
    assert result.cost.max() < 1e-10
    assert np.isin(result.status, CONVERGED).all()
    assert (result.evaluations <= 200).all()


def test_an_active_bound_gives_the_constrained_minimum():
    # Rosenbrock, x0 <= 0.5: the valley x1 = x0² meets the bound at (0.5, 0.25), cost ½·0.25
    forward, targets = shifted_rosenbrock(np.array([1.0, 1.0]))
    result = batched_least_squares(forward, targets, np.array([-2.0, -1.0]),
                                   np.array([0.5, 3.0]), x0=np.array([[-1.5, 2.0], [0.0, 0.0]]),
                                   max_evaluations=200)
    np.testing.assert_allclose(result.x, [[0.5, 0.25], [0.5, 0.25]], atol=1e-5)
    np.testing.assert_allclose(result.cost, 0.125, rtol=1e-6)
    assert np.isin(result.status, CONVERGED).all()


def test_separable_problems_end_at_the_clipped_inverse():
    # each output is increasing in its own input: the bounded solution is the inverse clipped
    rng = np.random.default_rng(4)
    truth = rng.uniform(-2.0, 2.0, size=(40, 3))
    lower, upper = np.array([-1.0, -1.5, -0.5]), np.array([1.0, 1.5, 2.0])
    result = batched_least_squares(monotone, monotone(truth), lower, upper,
                                   scale=np.array([1.0, 2.0, 0.5]), max_evaluations=100)
    np.testing.assert_allclose(result.x, np.clip(truth, lower, upper), atol=1e-6)
    inside = ((truth > lower) & (truth < upper)).all(axis=1)
    assert inside.any() and (~inside).any()
    assert result.cost[inside].max() < 1e-12
    assert np.isin(result.status, CONVERGED).all()


def test_agrees_with_scipy_on_random_nonlinear_problems():
    def forward(points: np.ndarray) -> np.ndarray:
        x = np.atleast_2d(points)
        return np.stack([x[:, 0], x[:, 1], np.exp(0.5 * x[:, 0]) + x[:, 1] ** 2,
                         x[:, 0] * x[:, 1]], axis=1)

    rng = np.random.default_rng(0)
    targets = forward(rng.uniform(-1.0, 2.0, size=(30, 2))) + rng.normal(0, 0.05, (30, 4))
    lower, upper = np.array([-1.0, -0.5]), np.array([1.5, 1.5])
    result = batched_least_squares(forward, targets, lower, upper, max_evaluations=100)
    for x, cost, target in zip(result.x, result.cost, targets, strict=True):
        oracle = least_squares(lambda v, t=target: forward(v)[0] - t, 0.5 * (lower + upper),
                               bounds=(lower, upper), x_scale=upper - lower)
        np.testing.assert_allclose(x, oracle.x, atol=1e-3)
        assert cost == pytest.approx(oracle.cost, rel=1e-4, abs=1e-10)


def test_without_broyden_updates_every_accepted_point_gets_differences():
    forward, targets = shifted_rosenbrock(np.array([0.3, 0.9]))
    lower, upper = np.array([-2.0, -1.0]), np.array([2.0, 3.0])
    plain = batched_least_squares(forward, targets, lower, upper, broyden=False,
                                  max_evaluations=200)
    updated = batched_least_squares(forward, targets, lower, upper, max_evaluations=200)
    np.testing.assert_allclose(plain.x, updated.x, atol=1e-5)
    assert (plain.jacobians > updated.jacobians).all()


def test_failed_runs_are_far_from_every_target():
    # runs fail (NaN) for x0 > 0.6; the minimum (0.5, 0.25) lies just beside the region
    def forward(points: np.ndarray) -> np.ndarray:
        values = monotone(points)
        values[points[:, 0] > 0.6] = np.nan
        return values

    targets = monotone(np.array([[0.5, 0.25], [0.5, 0.25]]))
    result = batched_least_squares(forward, targets, np.array([-1.0, -1.0]),
                                   np.array([1.0, 1.0]), x0=np.array([[0.55, 0.0], [-0.9, 0.9]]),
                                   max_evaluations=100)
    np.testing.assert_allclose(result.x, [[0.5, 0.25], [0.5, 0.25]], atol=1e-6)
    assert np.isin(result.status, CONVERGED).all()

    started_in_failure = batched_least_squares(forward, targets, np.array([-1.0, -1.0]),
                                               np.array([1.0, 1.0]),
                                               x0=np.array([[0.9, 0.0], [0.0, 0.0]]))
    assert started_in_failure.status[0] == START_FAILED
    assert np.isinf(started_in_failure.cost[0]) and started_in_failure.evaluations[0] == 1
    assert started_in_failure.status[1] in CONVERGED


def test_one_call_per_stage_and_shared_points_run_once():
    calls: list[int] = []

    def forward(points: np.ndarray) -> np.ndarray:
        calls.append(len(points))
        return monotone(points)

    one = batched_least_squares(forward, np.full((1, 3), 0.4), -np.ones(3), np.ones(3))
    single_calls, single_runs = len(calls), sum(calls)
    calls.clear()
    many = batched_least_squares(forward, np.full((25, 3), 0.4), -np.ones(3), np.ones(3))
    assert len(calls) == single_calls == many.calls  # 25 problems, no more calls than one
    assert sum(calls) == single_runs == many.simulated  # identical points simulated once
    assert (many.runs == one.runs[0]).all()  # each problem still counts what it asked for
    np.testing.assert_allclose(many.x, np.repeat(one.x, 25, axis=0))


def test_the_evaluation_budget_holds():
    forward, targets = shifted_rosenbrock(np.array([-0.9, 1.2, 0.4]))
    result = batched_least_squares(forward, targets, np.array([-2.0, -1.0]),
                                   np.array([2.0, 3.0]), x0=np.array([-1.9, 2.9]),
                                   max_evaluations=5)
    assert (result.evaluations <= 5).all()
    assert (result.status == MAX_EVALUATIONS).any()
    start_cost = 0.5 * np.sum((forward(np.array([[-1.9, 2.9]])) - targets) ** 2, axis=1)
    assert (result.cost <= start_cost).all()  # only steps that reduce the cost are taken


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"lower": np.array([0.0, 1.0]), "upper": np.array([1.0, 1.0])}, "upper bound"),
        ({"lower": np.zeros(2), "upper": np.ones(3)}, "one shape"),
        ({"max_evaluations": 0}, "max_evaluations"),
        ({"jacobian_step": 0.7}, "jacobian_step"),
        ({"scale": np.array([1.0, -1.0])}, "scale"),
    ],
)
def test_bad_arguments_name_what_is_allowed(kwargs, message):
    arguments = {"lower": np.zeros(2), "upper": np.ones(2), **kwargs}
    with pytest.raises(ValueError, match=message):
        batched_least_squares(monotone, np.zeros((3, 2)), **arguments)
