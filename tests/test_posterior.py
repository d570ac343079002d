"""Bayesian posterior (emcee + ArviZ) and identifiability (Fisher information, profile
likelihood) on maps whose answers are known in closed form."""

import numpy as np
import pandas as pd
import pytest
import tensorflow as tf
from metacirc.analysis.identifiability import (
    CHI2_95,
    combination_text,
    fisher_information,
    fisher_summary,
    identifiability_table,
    jacobian,
    profile_likelihood,
)
from metacirc.analysis.posterior import (
    DIAGNOSTIC_COLUMNS,
    diagnostics_table,
    log_likelihood,
    log_posterior_function,
    sample_posterior,
    snooker_proposal,
)
from metacirc.analysis.shunt import outcome_comparison, outcome_samples


def _identity_predictor(x):
    return x, np.zeros_like(x)


def test_emcee_recovers_a_gaussian_posterior():
    # y = x measured with sigma = half-width: the posterior is N(v, h^2) (well inside bounds)
    measured = np.array([0.3, -0.2])
    half = np.array([0.05, 0.1])
    lower, upper = np.array([-2.0, -2.0]), np.array([2.0, 2.0])
    log_prob = log_posterior_function(_identity_predictor, measured, half, lower, upper,
                                      np.array([True, True]), np.zeros(2))
    result = sample_posterior(log_prob, measured, lower, upper, ["a", "b"], walkers=16,
                              steps=3000, burn_in=500, thin=5, seed=1)
    assert result.draws.shape == (2500 // 5 * 16, 2)
    np.testing.assert_allclose(result.draws.mean(axis=0), measured, atol=0.02)
    np.testing.assert_allclose(result.draws.std(axis=0), half, rtol=0.1)
    assert 0.2 < result.acceptance.mean() < 0.9
    again = sample_posterior(log_prob, measured, lower, upper, ["a", "b"], walkers=16,
                             steps=3000, burn_in=500, thin=5, seed=1)
    np.testing.assert_array_equal(result.chain, again.chain)  # seeded: bit-reproducible

    table = diagnostics_table(result.chain, ["a", "b"])
    assert list(table.columns) == list(DIAGNOSTIC_COLUMNS)
    assert list(table["parameter"]) == ["a", "b"]
    assert (table["r_hat"] < 1.05).all() and (table["ess_bulk"] > 400).all()
    assert table["converged"].dtype == bool


def test_batched_snooker_proposal_is_emcees_and_samples_a_correlated_gaussian():
    rng = np.random.default_rng(4)
    s, z, z1, z2 = rng.normal(size=(4, 12, 3))
    q, factor = snooker_proposal(s, z, z1, z2, 1.7)
    for i in range(12):  # emcee's DESnookerMove.get_proposal, one walker at a time
        norm = np.linalg.norm(s[i] - z[i])
        u = (s[i] - z[i]) / np.sqrt(norm)
        expected = s[i] + u * 1.7 * (np.dot(u, z1[i]) - np.dot(u, z2[i]))
        np.testing.assert_allclose(q[i], expected, rtol=1e-12)
        np.testing.assert_allclose(factor[i], (np.log(np.linalg.norm(expected - z[i]))
                                               - np.log(norm)), rtol=1e-12)
    # the snooker move alone (its weight 1) keeps a correlated Gaussian: mean, sd, correlation
    import emcee
    from metacirc.analysis.posterior import _batched_snooker_move

    covariance = np.array([[1.0, 0.8], [0.8, 1.0]])
    precision = np.linalg.inv(covariance)
    sampler = emcee.EnsembleSampler(
        32, 2, lambda x: -0.5 * np.einsum("ij,jk,ik->i", x, precision, x), vectorize=True,
        moves=_batched_snooker_move())
    sampler.random_state = np.random.RandomState(3).get_state()
    sampler.run_mcmc(np.random.default_rng(3).normal(size=(32, 2)), 4000, progress=False)
    draws = sampler.get_chain(discard=500, flat=True)
    np.testing.assert_allclose(draws.mean(axis=0), 0.0, atol=0.08)
    np.testing.assert_allclose(np.cov(draws.T), covariance, atol=0.08)


def test_diagnostics_flag_chains_that_disagree():
    rng = np.random.default_rng(0)
    chain = rng.normal(size=(500, 8, 1))
    chain[:, :4] += 3.0  # half the walkers elsewhere: R-hat far above 1.01
    table = diagnostics_table(chain, ["x"])
    assert table["r_hat"].iloc[0] > 1.5 and not table["converged"].iloc[0]


def test_uniform_likelihood_is_the_paper_box_and_gaussian_adds_emulator_variance():
    measured, half = np.array([10.0]), np.array([1.0])
    uniform = log_likelihood(np.array([[10.9], [11.1]]), np.zeros((2, 1)), measured, half,
                             "uniform")
    assert uniform[0] == 0.0 and uniform[1] == -np.inf
    narrow = log_likelihood(np.array([[12.0]]), np.zeros((1, 1)), measured, half)
    wide = log_likelihood(np.array([[12.0]]), np.full((1, 1), 3.0), measured, half)
    assert wide > narrow  # emulator variance widens the likelihood
    assert narrow[0] == pytest.approx(-2.0)
    with pytest.raises(ValueError, match=r"posterior\.likelihood"):
        log_likelihood(np.zeros((1, 1)), np.zeros((1, 1)), measured, half, "laplace")


def test_prior_is_minus_infinity_outside_the_bounds_and_fixed_inputs_are_held():
    seen = []

    def predictor(x):
        seen.append(x.copy())
        return x[:, :1], np.zeros((len(x), 1))

    log_prob = log_posterior_function(predictor, np.array([0.5]), np.array([0.1]),
                                      np.zeros(2), np.ones(2), np.array([True, False]),
                                      np.array([0.0, 0.7]))
    values = log_prob(np.array([[0.5], [1.5]]))
    assert np.isfinite(values[0]) and values[1] == -np.inf
    np.testing.assert_array_equal(seen[0], [[0.5, 0.7]])


def test_outcomes_of_the_shunt():
    pre = pd.DataFrame({"lv_stroke_volume": [50.0], "rv_stroke_volume": [40.0]})
    post = pd.DataFrame({"qp_qs_ratio": [0.8], "lv_stroke_volume": [45.0],
                         "rv_stroke_volume": [48.0]})
    out = outcome_samples(pre, post)
    np.testing.assert_allclose(out.iloc[0], [0.8, -10.0, 20.0])
    table = outcome_comparison({"a": out, "b": out})
    assert set(table["method"]) == {"a", "b"} and len(table) == 6


def test_fisher_information_of_a_linear_map_is_jt_j():
    A = np.array([[1.0, 2.0, 0.0], [0.0, 1.0, -1.0], [3.0, 0.0, 1.0], [0.5, 0.5, 0.5]])
    lower, upper = np.array([0.0, -1.0, 2.0]), np.array([2.0, 1.0, 6.0])
    sigma = np.array([0.1, 0.2, 0.5, 1.0])
    matrix = tf.constant(A.T, tf.float32)

    def forward(x):
        return tf.matmul(x, matrix)

    x = np.array([[1.0, 0.0, 3.0], [0.5, 0.5, 5.0]])
    jac = jacobian(forward, x, lower, upper, sigma)
    expected = A / sigma[:, None] * (upper - lower)[None, :]  # d(y/σ)/du
    np.testing.assert_allclose(jac, np.broadcast_to(expected, (2, 4, 3)), rtol=1e-5)
    fisher = fisher_information(jac)
    np.testing.assert_allclose(fisher[0], expected.T @ expected, rtol=1e-5)
    summary = fisher_summary(fisher)
    np.testing.assert_allclose(summary.crlb[0], np.sqrt(np.diag(np.linalg.inv(
        expected.T @ expected))), rtol=1e-4)
    assert (np.diff(summary.eigenvalues[0]) >= 0).all()


def test_fisher_of_a_map_blind_to_a_combination_has_a_null_direction():
    # y depends on a + b only: F is singular along (1, -1) in range-scaled inputs
    def forward(x):
        return tf.stack([x[:, 0] + x[:, 1], x[:, 2]], axis=1)

    jac = jacobian(forward, np.array([[0.3, 0.4, 0.5]]), np.zeros(3), np.ones(3),
                   np.array([0.01, 0.01]))
    summary = fisher_summary(fisher_information(jac))
    assert summary.eigenvalues[0, 0] == pytest.approx(0.0, abs=1e-6)
    null = summary.eigenvectors[0, :, 0]
    np.testing.assert_allclose(np.abs(null), [2**-0.5, 2**-0.5, 0.0], atol=1e-6)
    assert np.isinf(summary.crlb[0, :2]).all() and np.isfinite(summary.crlb[0, 2])
    text = combination_text(null, ["a", "b", "c"])
    assert "a" in text and "b" in text and "c" not in text


def test_profile_likelihood_is_flat_in_the_null_direction_and_closes_elsewhere():
    # outputs a + b and c: a and b trade off (flat profiles), c is pinned down
    def forward(x):
        return tf.stack([x[:, 0] + x[:, 1], x[:, 2]], axis=1)

    truth = np.array([[0.4, 0.5, 0.3]])
    targets = np.array([[0.9, 0.3]])
    sigma = np.array([0.01, 0.01])
    profiles = profile_likelihood(forward, targets, sigma, np.zeros(3), np.ones(3), points=11,
                                  solver={"starts": 2, "iterations": 1500, "learning_rate": 0.05,
                                          "tolerance": 1e-9, "patience": 200}, seed=3)
    assert profiles.chi2.shape == (1, 3, 11)
    delta = profiles.delta()[0]
    # a: a+b = 0.9 reachable for a in [0, 0.9] (b = 0.9 - a in [0, 1]): flat up to a = 0.9
    flat = profiles.grid[0] <= 0.85
    assert (delta[0, flat] < 0.5).all() and delta[0, -1] > CHI2_95
    assert delta[2, 0] > 100 and delta[2, -1] > 100  # c: closed on both sides
    widths = profiles.interval_width_percent()[0]
    assert widths[0] > 80 and widths[1] > 80 and widths[2] < 10
    assert np.argmin(delta[2]) == np.argmin(np.abs(profiles.grid[2] - truth[0, 2]))
    # pinned inputs are held at their grid values in the estimates
    np.testing.assert_allclose(profiles.estimates[0, 2, :, 2], profiles.grid[2], rtol=1e-6)
    table = identifiability_table(["a", "b", "c"], profiles.interval_width_percent())
    assert table["identifiable"].tolist() == [False, False, True]


def test_profile_holds_fixed_inputs_and_profiles_only_estimated_ones():
    def forward(x):
        return tf.stack([x[:, 0] * x[:, 1], x[:, 1]], axis=1)

    profiles = profile_likelihood(
        forward, np.array([[0.25, 0.5]]), np.array([0.01, 0.01]), np.zeros(2), np.ones(2),
        points=5, estimate=np.array([True, False]), fixed_values=np.array([0.0, 0.5]),
        solver={"starts": 1, "iterations": 300, "learning_rate": 0.05, "tolerance": 1e-9,
                "patience": 100})
    assert profiles.profiled.tolist() == [True, False]
    assert np.isnan(profiles.chi2[0, 1]).all()
    assert np.argmin(profiles.chi2[0, 0]) == 2  # a = 0.5


def test_forward_and_reverse_mode_jacobians_agree_on_a_nonlinear_map():
    def forward(x):
        return tf.stack([tf.sin(x[:, 0]) * x[:, 1], x[:, 1] ** 2, tf.exp(x[:, 0] - x[:, 1])],
                        axis=1)

    x = np.array([[0.3, 1.2], [1.0, -0.5]])
    lower, upper, sigma = np.array([0.0, -1.0]), np.array([2.0, 2.0]), np.array([0.1, 1.0, 2.0])
    reverse = jacobian(forward, x, lower, upper, sigma, mode="reverse")
    forward_mode = jacobian(forward, x, lower, upper, sigma, mode="forward")
    np.testing.assert_allclose(forward_mode, reverse, rtol=1e-5)
    a, b = x[0]
    expected_row0 = np.array([np.cos(a) * b, np.sin(a)]) / 0.1 * (upper - lower)
    np.testing.assert_allclose(reverse[0, 0], expected_row0, rtol=1e-5)


def test_walkers_start_from_a_given_sample_and_bad_settings_name_their_field():
    measured, half = np.array([0.5]), np.array([0.05])
    lower, upper = np.array([0.0]), np.array([1.0])
    log_prob = log_posterior_function(_identity_predictor, measured, half, lower, upper,
                                      np.array([True]), np.zeros(1))
    pool = np.random.default_rng(0).normal(0.5, 0.05, size=(100, 1))
    result = sample_posterior(log_prob, np.array([0.5]), lower, upper, ["a"], walkers=8,
                              steps=600, burn_in=100, seed=2, start_draws=pool,
                              moves="stretch")
    assert ((result.chain > 0) & (result.chain < 1)).all()  # logit coordinates: inside
    assert abs(result.draws.mean() - 0.5) < 0.03
    with pytest.raises(ValueError, match=r"posterior\.walkers"):
        sample_posterior(log_prob, np.array([0.5]), lower, upper, ["a"], walkers=1)
    with pytest.raises(ValueError, match=r"posterior\.moves"):
        sample_posterior(log_prob, np.array([0.5]), lower, upper, ["a"], walkers=4,
                         moves="hmc")
    with pytest.raises(ValueError, match=r"posterior\.burn_in"):
        sample_posterior(log_prob, np.array([0.5]), lower, upper, ["a"], walkers=4,
                         steps=10, burn_in=10)
