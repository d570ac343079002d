"""Model 3's clinical inverse problem: the measured inputs' prior term, the severity from
which the profiles identify the target, and the config's treatment field."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
import tensorflow as tf
from metacirc.analysis.identifiability import severity_band, severity_identifiability
from metacirc.analysis.inverse import solve_inverse
from metacirc.stages.clinical_inverse import (
    clinical_inverse,
    measured_inputs,
    measurement_prior_sigma,
    with_measured_inputs,
)
from metacirc.study.schema import ConfigError, validate_config
from metacirc.surrogates.base import InputBound
from metacirc.surrogates.registry import build_surrogate

A = np.array([[1.0, 1.0], [1.0, 1.02]])  # two outputs that barely tell x0 from x1


def _linear(x):
    return tf.matmul(tf.cast(x, tf.float32), tf.constant(A.T, tf.float32))


def test_prior_sigma_is_the_uniform_errors_standard_deviation():
    measured = np.array([[50.0, -4.0], [100.0, 8.0]])
    sigma = measurement_prior_sigma(measured, [0.02, 0.1])
    np.testing.assert_allclose(sigma, [[1.0 / np.sqrt(3), 0.4 / np.sqrt(3)],
                                       [2.0 / np.sqrt(3), 0.8 / np.sqrt(3)]])
    # the sd of e·U, U uniform on [-1, 1], times the value
    draws = np.random.default_rng(0).uniform(-1, 1, 200_000) * 0.1 * 8.0
    assert abs(draws.std() - sigma[1, 1]) < 0.005
    with pytest.raises(ValueError, match=r"identifiability\.clinical\.held"):
        measurement_prior_sigma(measured, [0.0, 0.1])


def test_measured_inputs_are_the_truth_with_a_bounded_relative_error_and_reproducible():
    truth = np.column_stack([np.linspace(1, 2, 500), np.full(500, 70.0), np.full(500, 5.0)])
    names = ["a", "heart_rate", "cardiac_output"]
    errors = {"cardiac_output": 0.1, "heart_rate": 0.05}
    columns, measured = measured_inputs(truth, names, errors, np.random.default_rng(4))
    assert columns.tolist() == [2, 1]
    relative = measured / truth[:, columns] - 1.0
    assert (np.abs(relative) <= [0.1, 0.05]).all()
    assert np.abs(relative).max(axis=0) == pytest.approx([0.1, 0.05], rel=0.02)
    again = measured_inputs(truth, names, errors, np.random.default_rng(4))[1]
    np.testing.assert_array_equal(measured, again)


def test_extended_forward_appends_the_measured_inputs():
    x = np.array([[0.2, 0.7], [0.5, 0.1]])
    y = with_measured_inputs(_linear, [1])(x).numpy()
    np.testing.assert_allclose(y[:, :2], x @ A.T, rtol=1e-6)
    np.testing.assert_allclose(y[:, 2], x[:, 1], rtol=1e-6)


def test_prior_term_pulls_the_estimate_to_the_weighted_least_squares_answer():
    """Linear outputs with σ = s and a prior on x1: the estimate minimises
    Σ((Ax − y)/s)² + ((x1 − m)/σ)², a weighted least-squares problem in closed form; the
    data alone (exact solution ``A⁻¹y``) point far from it."""
    truth = np.array([0.3, 0.6])
    s = 0.01
    y = A @ truth + np.array([0.004, -0.004])  # noisy data: alone they miss x badly
    m, sigma = 0.62, 0.02
    design = np.vstack([A / s, [0.0, 1.0 / sigma]])
    expected = np.linalg.lstsq(design, np.append(y / s, m / sigma), rcond=None)[0]
    alone = np.linalg.solve(A, y)
    settings = {"starts": 2, "iterations": 4000, "learning_rate": 0.02, "tolerance": 1e-10,
                "patience": 200}
    with_prior = solve_inverse(with_measured_inputs(_linear, [1]), np.append(y, m)[None],
                               [0.0, 0.0], [1.0, 1.0], np.array([s, s, sigma]), **settings)
    without = solve_inverse(_linear, y[None], [0.0, 0.0], [1.0, 1.0], np.array([s, s]),
                            **settings)
    np.testing.assert_allclose(with_prior.estimates[0], expected, atol=3e-3)
    assert np.abs(alone - expected).max() > 0.1  # the data alone point elsewhere
    # and the descent without the prior, on a sloppy valley, ends far from the prior's answer
    assert abs(without.estimates[0, 1] - m) > abs(with_prior.estimates[0, 1] - m) + 0.05
    # the misfit gained the prior term: mean over 3 terms of the scaled residuals squared
    x = with_prior.estimates[0]
    terms = np.append((A @ x - y) / s, (x[1] - m) / sigma)
    assert with_prior.misfit.min() == pytest.approx(np.mean(terms**2), rel=2e-3)


def test_severity_threshold_is_the_lowest_band_from_which_every_band_is_identified():
    reference = np.array([0.05, 0.07, 0.15, 0.16, 0.25, 0.26, 0.27, 0.45, 0.46, 0.85])
    widths = np.array([90.0, 20.0, 60.0, 70.0, 10.0, 12.0, 48.0, 5.0, np.nan, 3.0])
    edges = [0.0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9]
    found = severity_identifiability(reference, widths, edges, identifiable_width=50.0)
    table = found.table.set_index("band")
    assert table["cases"].tolist() == [2, 2, 3, 0, 2, 0, 0, 0, 1]
    assert table.loc["[0, 0.1)", "identified_share"] == 0.5
    assert table.loc["[0.1, 0.2)", "identified_share"] == 0.0
    assert table.loc["[0.2, 0.3)", "identified_share"] == 1.0
    assert table.loc["[0.4, 0.5)", "identified_share"] == 0.5  # a NaN width: not identified
    assert table.loc["[0.2, 0.3)", "profile_width_95_percent_median"] == 12.0
    assert table.loc["[0.4, 0.5)", "profile_width_95_percent_median"] == 5.0
    assert found.threshold == 0.8  # [0.4, 0.5) fails; the empty bands above carry no evidence
    widths[8] = 40.0
    assert severity_identifiability(reference, widths, edges).threshold == 0.2
    assert severity_identifiability(reference, np.full(10, 80.0), edges).threshold is None
    assert severity_identifiability(reference, np.full(10, 80.0), edges,
                                    identifiable_width=90.0).threshold == 0.0
    assert np.isnan(severity_identifiability(reference, np.full(10, 80.0),
                                             edges).table["threshold"]).all()
    with pytest.raises(ValueError, match="ascending"):
        severity_identifiability(reference, widths, [0.0, 0.5, 0.3])


def test_severity_band_puts_the_top_edge_in_the_last_band():
    bands = severity_band(np.array([0.0, 0.29, 0.3, 0.9, 0.95]), [0.0, 0.3, 0.6, 0.9])
    assert bands.tolist() == ["[0, 0.3)", "[0, 0.3)", "[0.3, 0.6)", "[0.6, 0.9]", "[0.6, 0.9]"]


def test_schema_names_the_treatment_field_and_its_values():
    assert validate_config({})["identifiability"]["clinical"]["treatment"] == "prior"
    held = validate_config({"identifiability": {"clinical": {"treatment": "held"}}})
    assert held["identifiability"]["clinical"]["treatment"] == "held"
    with pytest.raises(ConfigError, match=r"identifiability\.clinical\.treatment.*'prior', "
                                          r"'held'"):
        validate_config({"identifiability": {"clinical": {"treatment": "fixed"}}})


def _pulses(n: int, seed: int) -> pd.DataFrame:
    """A pulse family with a signal: arrival (s), height, width (the 'severity')."""
    rng = np.random.default_rng(seed)
    x = pd.DataFrame({"arrival": rng.uniform(2, 6, n), "height": rng.uniform(1, 3, n),
                      "width": rng.uniform(1, 2, n)})
    times = np.linspace(0.0, 20.0, 40)
    shift = np.clip(times[None, :] - x["arrival"].to_numpy()[:, None], 0.0, None)
    w = x["width"].to_numpy()[:, None]
    y = x["height"].to_numpy()[:, None] * (shift / w) ** 2 * np.exp(-shift / w)
    return x.join(pd.DataFrame(y, columns=[f"signal_{k:02d}" for k in range(40)]))


@pytest.mark.slow
def test_clinical_inverse_estimates_measured_inputs_under_the_prior_and_holds_them_else():
    train, test = _pulses(400, 1), _pulses(60, 2)
    outputs = [c for c in train if c.startswith("signal_")]
    bounds = [InputBound("arrival", 2, 6), InputBound("height", 1, 3),
              InputBound("width", 1, 2)]
    surrogate = build_surrogate("nn_signal", bounds, outputs,
                                {"epochs": 40, "max_steps": 300, "batch_size": 64},
                                seed=3).fit(train[["arrival", "height", "width"]],
                                            train[outputs])
    identifiability = {"cases": 30, "signal_relative_error": 0.02, "relative_error": 0.05,
                       "profile_points": 5, "profile_starts": 1, "profile_iterations": 60,
                       "identifiable_width": 50.0}
    solver = {"iterations": 150, "learning_rate": 0.05, "tolerance": 1e-7, "patience": 50}
    clinical = {"held": {"height": 0.1}, "target": "width", "bands": [1.0, 1.5, 2.0],
                "severity_bands": [1.0, 1.25, 1.5, 1.75, 2.0], "profile_cases_per_band": 2,
                "starts": 2}
    found = {t: clinical_inverse(surrogate, train, test, {"measurements": {}}, identifiability,
                                 {**clinical, "treatment": t}, solver, seed=7)
             for t in ("prior", "held")}
    prior, held = found["prior"].estimates, found["held"].estimates
    np.testing.assert_array_equal(prior["height_measured"], held["height_measured"])
    np.testing.assert_allclose(held["height"], np.clip(held["height_measured"], 1, 3),
                               rtol=1e-6)
    assert not prior["height_held"].any() and held["height_held"].all()
    # the signal knows the height far better than a 10 % measurement: the prior lets it move
    assert (prior["height"] - held["height"]).abs().max() > 0.02
    assert prior["height_error_percent"].abs().mean() < held["height_error_percent"].abs().mean()
    for result in found.values():
        assert result.bands["cases"].sum() == 30
        assert len(result.profile_table) == result.severity.table["cases"].sum() <= 8
        assert result.profile_table["profile_width_95_percent"].between(0, 100).all()
    with pytest.raises(ValueError, match=r"identifiability\.clinical\.treatment"):
        clinical_inverse(surrogate, train, test, {"measurements": {}}, identifiability,
                         {**clinical, "treatment": "fixed"}, solver, seed=7)
