"""UQ helpers: measurement samples, running moments, summaries, distances, and their plots."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from metacirc.analysis.uq import (
    DISTANCE_COLUMNS,
    MOMENT_COLUMNS,
    SUMMARY_COLUMNS,
    measurement_samples,
    running_moments,
    summary,
    two_sample_distance,
)
from metacirc.plots.patient_uq import plot_prediction_histograms, plot_running_moments

MEASURED = {"p_ao_dias": 53.0, "p_pa_sys": 112.0, "sv_lv": 51.0}
ERRORS = {"p_ao_dias": 0.025, "p_pa_sys": 0.025, "sv_lv": 0.08}


def test_measurement_samples_fill_their_intervals_and_are_reproducible():
    samples = measurement_samples(MEASURED, ERRORS, n=1024, seed=3)
    assert list(samples.columns) == list(MEASURED)
    assert len(samples) == 1024
    for name, value in MEASURED.items():
        low, high = value * (1 - ERRORS[name]), value * (1 + ERRORS[name])
        column = samples[name]
        assert column.between(low, high).all()
        # a balanced Sobol' set covers its interval evenly: every tenth holds ~10 %
        counts = np.histogram(column, bins=10, range=(low, high))[0]
        assert counts.min() >= 95 and counts.max() <= 110
        assert column.mean() == pytest.approx(value, rel=1e-3)
    pd.testing.assert_frame_equal(samples, measurement_samples(MEASURED, ERRORS, 1024, 3))
    assert not samples.equals(measurement_samples(MEASURED, ERRORS, 1024, 4))
    with pytest.warns(UserWarning, match="power of 2"):
        assert len(measurement_samples(MEASURED, ERRORS, n=100, seed=0)) == 100


def test_measurement_samples_reject_mismatched_errors():
    with pytest.raises(ValueError, match="missing \\['sv_lv'\\]"):
        measurement_samples(MEASURED, {"p_ao_dias": 0.1, "p_pa_sys": 0.1})
    with pytest.raises(ValueError, match="sv_lv"):
        measurement_samples(MEASURED, {**ERRORS, "sv_lv": 1.5})


def test_running_moments_match_direct_moments(tmp_path):
    rng = np.random.default_rng(0)
    samples = pd.DataFrame({"pvr": 1000.0 + rng.normal(0, 2, 500), "svr": rng.uniform(0, 1, 500)})
    moments = running_moments(samples)
    assert list(moments.columns) == list(MOMENT_COLUMNS)
    assert len(moments) == 2 * 500
    pvr = moments[moments["quantity"] == "pvr"].set_index("samples")
    for n in (2, 37, 500):
        assert pvr.loc[n, "mean"] == pytest.approx(samples["pvr"][:n].mean(), rel=1e-12)
        assert pvr.loc[n, "variance"] == pytest.approx(samples["pvr"][:n].var(), rel=1e-9)
    assert np.isnan(pvr.loc[1, "variance"])
    thinned = running_moments(samples, every=100)
    assert sorted(set(thinned["samples"])) == [1, 101, 201, 301, 401, 500]

    target = tmp_path / "uq_inputs.png"
    plot_running_moments(moments, target)
    _assert_figure(target)


def test_summary_and_two_sample_distance(tmp_path):
    rng = np.random.default_rng(1)
    a = pd.DataFrame({"q": rng.normal(0, 1, 4000), "r": rng.normal(5, 2, 4000)})
    b = pd.DataFrame({"q": rng.normal(0, 1, 3000), "r": rng.normal(7, 2, 3000), "s": 1.0})
    table = summary(a, "nn")
    assert list(table.columns) == list(SUMMARY_COLUMNS)
    q = table.set_index("quantity").loc["q"]
    assert q["label"] == "nn" and q["samples"] == 4000
    assert q["q05"] == pytest.approx(-1.645, abs=0.1) and q["q95"] == pytest.approx(1.645, abs=0.1)
    distance = two_sample_distance(a, b).set_index("quantity")
    assert list(distance.reset_index().columns) == list(DISTANCE_COLUMNS)
    assert list(distance.index) == ["q", "r"]
    assert distance.loc["q", "ks_statistic"] < 0.05
    assert distance.loc["r", "ks_statistic"] > 0.3
    assert distance.loc["r", "standardised_mean_difference"] == pytest.approx(-1.0, abs=0.1)

    target = tmp_path / "uq_predictions.png"
    plot_prediction_histograms(a, b, target)
    _assert_figure(target)


def _assert_figure(png):
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert png.stat().st_size > 5000
    assert png.with_suffix(".pdf").read_bytes()[:4] == b"%PDF"


def test_the_uq_job_checks_held_inputs_against_the_networks_it_loaded(repo):
    """The job's own check (after the parse-time one) names the field, value and bounds."""
    from metacirc.parameters import load_parameter_space
    from metacirc.stages.patient_uq import check_uq_settings
    from metacirc.surrogates.registry import build_surrogate

    space = load_parameter_space(repo / "config" / "models" / "pah.yaml")
    outputs = [o.name for o in space.scalar_outputs]
    pre = build_surrogate("gp", space.sampled_inputs, outputs)
    post = build_surrogate("gp", space.sampled_inputs, outputs)
    uq = {"measurements": {"mean_pa_pressure": {}}, "fixed_inputs": {"shunt_diameter": 7.6},
          "intervention": {"shunt_diameter": 10.0}}
    check_uq_settings(uq, pre, post)
    with pytest.raises(ValueError, match=r"uq\.fixed_inputs\.shunt_diameter: 4 is outside "
                                         r"the input's bounds \[5, 10\]"):
        check_uq_settings({**uq, "fixed_inputs": {"shunt_diameter": 4.0}}, pre, post)
    with pytest.raises(ValueError, match=r"uq\.intervention\.heart_rate: not an input of the "
                                         r"post-intervention NN"):
        check_uq_settings({**uq, "intervention": {"heart_rate": 80.0}}, pre, post)


def test_the_0d_reference_matches_scipy_per_problem_with_fewer_runs():
    """The batched 0D reference against the former per-problem scipy least_squares (the
    oracle, tests/scipy_uq_reference.py) on two of the default study's inverse problems.

    The eight measurements pin the vascular resistances; the chambers' inputs (the RV's
    activation onset above all) are sloppy, and there scipy's own answer moves by up to
    0.6 of the range when its start moves by 0.01: those are compared by their cost only.
    """
    from metacirc.models import load_model
    from metacirc.stages.patient_uq import reference_count, reference_least_squares
    from metacirc.study.schema import validate_config
    from scipy_uq_reference import scipy_reference

    uq = validate_config({})["uq"]
    model = load_model("pah", variant="pre")
    names = [p.name for p in model.sampled_inputs]
    lower = np.array([p.low for p in model.sampled_inputs])
    upper = np.array([p.high for p in model.sampled_inputs])
    estimated = [n for n in names if n not in uq["fixed_inputs"]]
    targets = measurement_samples({k: v["value"] for k, v in uq["measurements"].items()},
                                  {k: v["relative_error"] for k, v in uq["measurements"].items()},
                                  n=64, seed=1).iloc[:2]
    # the measured outputs' standard deviations over the prior box (mmHg, mL)
    scale = np.array([13.0, 14.9, 17.7, 15.2, 17.2, 20.8, 9.2, 9.2])
    arguments = (model, targets, names, lower, upper, estimated, uq["fixed_inputs"], scale)
    reference = reference_least_squares(*arguments)
    oracle, _ = scipy_reference(*arguments)
    table = reference.estimates
    assert list(table.columns) == [*estimated, "cost", "evaluations", "jacobians", "status",
                                   "runs"]
    assert table["status"].isin([1, 2, 3]).all() and (table["evaluations"] <= 30).all()
    assert (table["cost"] <= oracle["cost"] + np.maximum(2e-3, 0.05 * oracle["cost"])).all()
    width = upper - lower
    for name in ("pulmonary_vascular_resistance", "systemic_vascular_resistance"):
        k = names.index(name)
        assert (np.abs(table[name] - oracle[name]) / width[k]).max() < 0.05, name
    assert reference.runs_per_problem < 0.7 * oracle["runs"].mean()
    assert reference.calls < oracle["evaluations"].sum()
    assert reference_count({"reference_problems": "all"}, 2048) == 2048
    assert reference_count({"reference_problems": 64}, 32) == 32
