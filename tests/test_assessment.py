"""Metrics on hand-made predictions, signal features, and the sweep on a cheap function."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from metacirc.assessment.features import signal_features
from metacirc.assessment.metrics import output_metrics, q2_score, signal_relative_l2
from metacirc.assessment.tables import combine_metrics, worst_samples


def test_q2_is_one_for_exact_predictions_and_zero_for_the_mean():
    observed = np.array([1.0, 2.0, 3.0, 4.0])
    assert q2_score(observed, observed) == 1.0
    assert q2_score(observed, np.full(4, observed.mean())) == pytest.approx(0.0)
    # residual sum 4 * 0.25 = 1, total sum 5
    assert q2_score(observed, observed + 0.5) == pytest.approx(1.0 - 1.0 / 5.0)


def test_errors_on_hand_made_predictions():
    observed = np.array([10.0, 20.0, 40.0, 50.0])
    predicted = np.array([11.0, 20.0, 38.0, 50.0])
    metrics = output_metrics(observed, predicted, np.array([7, 8, 9, 10]))
    assert metrics["max_rel_error"] == pytest.approx(0.1)  # sample 7: 1/10
    assert metrics["max_abs_error"] == pytest.approx(2.0)
    assert metrics["max_range_error"] == pytest.approx(2.0 / 40.0)
    assert metrics["rmse"] == pytest.approx(np.sqrt((1 + 4) / 4))
    assert metrics["worst_sample_id"] == 7
    assert not metrics["crosses_zero"]


def test_an_output_that_crosses_zero_is_judged_by_its_range():
    observed = np.array([-2.0, 0.001, 2.0])
    predicted = np.array([-2.0, 0.101, 2.0])
    metrics = output_metrics(observed, predicted, np.array([1, 2, 3]))
    assert metrics["crosses_zero"]
    assert metrics["max_rel_error"] == pytest.approx(100.0)  # meaningless near zero
    assert metrics["max_range_error"] == pytest.approx(0.1 / 4.0)
    assert metrics["worst_sample_id"] == 2


def test_signal_relative_l2():
    observed = np.array([[3.0, 4.0], [1.0, 0.0]])
    predicted = np.array([[3.0, 4.5], [1.0, 0.0]])
    assert signal_relative_l2(observed, predicted) == pytest.approx([0.1, 0.0])


def test_signal_features_find_a_peak_between_samples():
    times = np.linspace(0.0, 10.0, 201)
    signal = np.exp(-((times - 4.0123) ** 2) / 2.0)[None, :]
    features = signal_features(times, signal)
    assert features["peak_time"][0] == pytest.approx(4.0123, abs=1e-3)
    assert features["peak"][0] == pytest.approx(1.0, abs=1e-4)
    assert features["area"][0] == pytest.approx(np.sqrt(2 * np.pi), rel=1e-3)


def test_tables_keep_method_order_and_find_the_worst_samples():
    metrics = pd.DataFrame(
        {
            "method": ["pce", "nn", "nn", "pce"],
            "n_train": [10, 20, 10, 20],
            "output": ["y"] * 4,
            "max_rel_error": [0.1, 0.2, 0.3, 0.4],
            "max_range_error": [np.nan] * 4,
            "worst_sample_id": [1, 2, 1, 2],
        }
    )
    combined = combine_metrics([metrics])
    assert list(combined["method"]) == ["pce", "pce", "nn", "nn"]
    assert list(combined["n_train"]) == [10, 20, 10, 20]
    test = pd.DataFrame({"sample_id": [1, 2], "a": [0.5, 0.7]})
    worst = worst_samples(combined, test, ["a"])
    assert list(worst["a"]) == [0.7, 0.7]
    assert list(worst["n_train"]) == [20, 20]


def test_an_output_constant_up_to_solver_noise_has_no_q2():
    """Qp:Qs = 1 ± 1e-5 without a shunt: Q² would compare the error with the noise."""
    rng = np.random.default_rng(4)
    observed = 1.0 + 1e-5 * rng.standard_normal(200)
    predicted = np.full(200, 1.0)
    metrics = output_metrics(observed, predicted, np.arange(200))
    assert metrics["constant"] and np.isnan(metrics["q2"])
    assert metrics["max_rel_error"] < 1e-4
    varied = output_metrics(1.0 + 0.1 * rng.standard_normal(200), np.full(200, 1.0),
                            np.arange(200))
    assert not varied["constant"] and np.isfinite(varied["q2"])
