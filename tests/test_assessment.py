"""Metrics on hand-made predictions, signal features, and the sweep on a cheap function."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from metacirc.analysis.features import signal_features
from metacirc.analysis.metrics import output_metrics, q2_score, signal_relative_l2
from metacirc.stages.assess_surrogates import combine_metrics, worst_samples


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


# ---------------------------------------------------------------------- the sweep
def _space(signal: bool = False):
    from metacirc.parameters import parse_parameter_space

    outputs = [{"name": "y", "unit": "1", "description": "a cheap function"}]
    if signal:
        outputs += [
            {"name": "pulse", "unit": "1", "description": "a pulse", "size": 10,
             "time": {"start": 0.0, "end": 1.0, "unit": "s"}, "features": {"peak": "peak_value"}},
            {"name": "peak_value", "unit": "1", "description": "its peak"},
        ]
    return parse_parameter_space({
        "name": "cheap",
        "inputs": [{"name": f"x{k}", "unit": "1", "low": 0.0, "high": 1.0, "default": 0.5,
                    "description": "an input"} for k in (1, 2)],
        "outputs": outputs,
    })  # fmt: skip


def _tables(n: int, seed: int, signal: bool = False) -> pd.DataFrame:
    rng = np.random.default_rng(seed)
    x = rng.uniform(0.0, 1.0, (n, 2))
    table = pd.DataFrame({"sample_id": np.arange(n), "x1": x[:, 0], "x2": x[:, 1],
                          "y": 1.0 + x[:, 0] + x[:, 1] ** 2})
    if signal:
        times = np.linspace(0.0, 1.0, 10)
        pulses = np.exp(-((times[None, :] - 0.3 - 0.4 * x[:, :1]) ** 2) / 0.02)
        for k in range(10):
            table[f"pulse_{k}"] = pulses[:, k]
        table["peak_value"] = pulses.max(axis=1)
    return table


def test_a_cap_below_every_size_fits_nothing_and_says_so(tmp_path, caplog):
    from metacirc.stages.assess_surrogates import cap_notes
    from metacirc.stages.fit_surrogates import SWEEP_COLUMNS, run_sweep

    space = _space()
    result = run_sweep(space, "gp", _tables(60, 1), _tables(20, 2), [25, 50],
                       {"max_train": 20}, lambda n: n, tmp_path / "gp")  # fmt: skip
    assert result.fitted_sizes == [] and result.skipped_sizes == [25, 50]
    assert result.capped and result.metrics.empty and list(result.metrics) == SWEEP_COLUMNS
    assert result.summary() == {"fitted_sizes": [], "skipped_sizes": [25, 50], "max_train": 20}
    assert "no training size fitted" in caplog.text
    note = cap_notes({"gp": result.summary()})["gp"]
    assert note == ("gp: capped, no size fitted: max_train = 20 is below every training size "
                    "(25, 50)")


def test_the_sweep_keeps_timings_apart_from_its_metrics(tmp_path):
    from metacirc.stages.assess_surrogates import cap_notes
    from metacirc.stages.fit_surrogates import TIMING_COLUMNS, run_sweep

    result = run_sweep(_space(), "gp", _tables(60, 1), _tables(20, 2), [20, 40, 60],
                       {"max_train": 40}, lambda n: n, tmp_path / "gp")  # fmt: skip
    assert result.fitted_sizes == [20, 40] and result.skipped_sizes == [60]
    assert not {"fit_seconds", "predict_seconds"} & set(result.metrics)
    assert list(result.timings) == TIMING_COLUMNS
    assert list(result.timings["n_train"]) == [20, 40]
    assert (result.timings["fit_seconds"] > 0).all()
    assert cap_notes({"gp": result.summary()})["gp"] == (
        "gp: capped at max_train = 40, fitted up to n = 40, not at n = 60")
    assert (tmp_path / "gp" / "40" / "timing.json").is_file()


def test_a_signal_method_predicts_the_signal_and_assesses_its_declared_features(tmp_path):
    from metacirc.stages.fit_surrogates import run_sweep, sweep_targets
    from metacirc.surrogates.registry import methods_for

    space = _space(signal=True)
    targets = sweep_targets(space, "nn_signal")
    assert targets.signal == "pulse" and len(targets.columns) == 10
    assert targets.features == {"peak": "peak_value"}
    assert methods_for(space, ["pce", "lstm", "nn_signal"]) == ["pce", "lstm", "nn_signal"]
    assert methods_for(_space(), ["pce", "lstm", "nn_signal"]) == ["pce"]
    pytest.importorskip("tensorflow")
    result = run_sweep(space, "nn_signal", _tables(40, 1, True), _tables(20, 2, True), [40],
                       {"epochs": 2, "hidden_layers": [4]}, lambda n: n, tmp_path / "s")
    # the features' times are the signal's own grid (its time: in the parameter space)
    assert list(result.metrics["output"]) == ["pulse", "peak_value"]
