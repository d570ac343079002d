"""Emulator uncertainty: the NN ensemble (its members trained as one stacked network, each
as if fitted alone), the split-conformal calibration of a spread and its coverage, and
Sobol' intervals from the ensemble's members."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from metacirc.stages.assess_coverage import coverage_summary, coverage_table
from metacirc.surrogates.base import InputBound
from metacirc.surrogates.calibration import SpreadCalibration, gaussian_half_width
from metacirc.surrogates.registry import (
    METHODS,
    build_surrogate,
    load_surrogate,
    method_settings,
    methods_serving,
)

REPO = Path(__file__).resolve().parents[1]

ISHIGAMI_ST = {"x1": 0.5576, "x2": 0.4424, "x3": 0.2437}
BOUNDS = [InputBound(f"x{k}", -np.pi, np.pi) for k in range(1, 4)]
NAMES = [b.name for b in BOUNDS]
TINY = {"members": 3, "epochs": 200, "patience": 30, "max_steps": 1500, "batch_size": 64}


def ishigami(x: np.ndarray) -> np.ndarray:
    return np.sin(x[:, 0]) + 7.0 * np.sin(x[:, 1]) ** 2 + 0.1 * x[:, 2] ** 4 * np.sin(x[:, 0])


def toy_table(n: int, seed: int) -> tuple[pd.DataFrame, pd.DataFrame]:
    x = np.random.default_rng(seed).uniform(-np.pi, np.pi, size=(n, 3))
    y = ishigami(x)
    return pd.DataFrame(x, columns=NAMES), pd.DataFrame({"y": y, "y_pos": y + 20.0})


# ---------------------------------------------------------------------- calibration (no TF)
def heteroscedastic(n: int, seed: int, df: float | None = None):
    """Errors of scale ``sigma`` (Gaussian, or Student-t with ``df``) and a spread that
    reports half of it: the raw intervals are too narrow by a factor 2."""
    rng = np.random.default_rng(seed)
    sigma = rng.uniform(0.5, 2.0, size=(n, 2))
    noise = rng.standard_normal((n, 2)) if df is None else rng.standard_t(df, (n, 2))
    return np.zeros((n, 2)), 0.5 * sigma, sigma * noise


@pytest.mark.parametrize("df", [None, 3.0])
def test_conformal_calibration_reaches_the_nominal_coverage_where_the_raw_spread_misses(df):
    mean, std, observed = heteroscedastic(5000, seed=1, df=df)
    calibration = SpreadCalibration.fit(mean, std, observed)
    test_mean, test_std, test_observed = heteroscedastic(40000, seed=2, df=df)
    table = coverage_table("toy", ["a", "b"], test_observed, test_mean, test_std, calibration,
                           levels=(0.5, 0.9, 0.95))
    assert (table["coverage_raw"] < table["level"] - 0.1).all()  # too narrow by 2x
    np.testing.assert_allclose(table["coverage_calibrated"], table["level"], atol=0.015)
    summary = coverage_summary(table)
    assert summary["calibrated_in_band"].all() and not (summary["raw_min"] > 0.88).any()


def test_calibrated_std_of_a_gaussian_is_the_true_sigma():
    mean, std, observed = heteroscedastic(20000, seed=3)
    calibration = SpreadCalibration.fit(mean, std, observed)
    # the spread reported half the sigma: the calibrated std (one-sigma half-width) doubles it
    np.testing.assert_allclose(calibration.calibrated_std(std) / std, 2.0, rtol=0.04)
    np.testing.assert_allclose(calibration.variance_scale(), 2.0, rtol=0.04)
    assert gaussian_half_width(0.9) == pytest.approx(1.6449, abs=1e-4)


def test_calibration_of_a_zero_spread_stays_finite_and_saves(tmp_path):
    observed = np.random.default_rng(0).normal(1.0, 1e-5, size=(200, 1))  # "constant" output
    calibration = SpreadCalibration.fit(np.ones((200, 1)), np.zeros((200, 1)), observed)
    assert np.isfinite(calibration.scores).all()
    half = calibration.half_width(np.zeros((1000, 1)), 0.9)
    fresh = np.random.default_rng(1).normal(1.0, 1e-5, size=(1000, 1))
    assert 0.85 < float((np.abs(fresh - 1.0) <= half).mean()) < 0.95
    calibration.save(tmp_path / "c.npz")
    again = SpreadCalibration.load(tmp_path / "c.npz")
    np.testing.assert_array_equal(again.scores, calibration.scores)
    with pytest.raises(ValueError, match="strictly between 0 and 1"):
        calibration.quantile(1.0)


def test_registry_serves_std_methods_and_checks_the_ensemble_settings():
    assert methods_serving(list(METHODS), predicts_std=True) == ["gp", "nn_ensemble"]
    assert METHODS["nn_ensemble"].targets == "scalars"
    assert not METHODS["nn_ensemble"].differentiable  # never chosen for the inverse problems
    with pytest.raises(ValueError, match="members: 1 is not allowed"):
        method_settings("nn_ensemble", {"members": 1})
    with pytest.raises(ValueError, match="sizes: 'some' is not allowed"):
        method_settings("nn_ensemble", {"sizes": "some"})


# ---------------------------------------------------------------------- the ensemble (TF)
@pytest.fixture(scope="module")
def ensemble():
    pytest.importorskip("tensorflow")
    x, y = toy_table(1500, seed=5)
    return build_surrogate("nn_ensemble", BOUNDS, ["y", "y_pos"], TINY, seed=11).fit(x, y)


def test_ensemble_mean_spread_and_saved_state(ensemble, tmp_path):
    x_test, y_test = toy_table(2000, seed=6)
    members = ensemble.predict_members(x_test)
    assert len(members) == 3 and not np.allclose(members[0], members[1])  # own seeds
    losses = [m.info["best_validation_loss"] for m in ensemble.members]
    assert len(set(losses)) == 3  # own initial weights, validation rows and batch order
    mean = ensemble.predict(x_test)
    np.testing.assert_allclose(mean, np.mean([m.to_numpy() for m in members], axis=0))
    q2 = 1 - ((y_test - mean) ** 2).sum() / ((y_test - y_test.mean()) ** 2).sum()
    assert (q2 > 0.9).all()
    raw = ensemble.predict_std(x_test, calibrated=False)
    calibrated = ensemble.predict_std(x_test)
    assert (raw.to_numpy() > 0).all() and calibrated.shape == (2000, 2)
    assert ensemble.info["n_calibration"] == 150 and ensemble.info["n_fit"] == 1350
    low, high = ensemble.predict_interval(x_test, 0.9)
    inside = ((y_test >= low) & (y_test <= high)).mean()
    assert (inside > 0.8).all()  # 150 calibration rows: near 90 %
    ensemble.save(tmp_path / "e")
    again = load_surrogate(tmp_path / "e")
    np.testing.assert_array_equal(again.predict(x_test), mean)
    np.testing.assert_array_equal(again.predict_std(x_test), calibrated)
    assert sorted(p.name for p in (tmp_path / "e" / "members").iterdir()) == ["0", "1", "2"]


def test_stacked_members_are_the_nn_members_fitted_alone(ensemble):
    """Member k of the stacked fit is the nn surrogate of member k's seed fitted alone on
    the ensemble's fitting rows: same early stopping, same accuracy (float rounding apart)."""
    from metacirc.surrogates.ensemble import calibration_rows, member_seed

    x, y = toy_table(1500, seed=5)
    x_test, y_test = toy_table(2000, seed=6)
    fit_rows, _ = calibration_rows(len(x), 0.1, 11)
    settings = {k: v for k, v in TINY.items() if k != "members"}
    for k, member in enumerate(ensemble.members):
        alone = build_surrogate("nn", BOUNDS, ["y", "y_pos"], settings,
                                seed=member_seed(11, k)).fit(x.iloc[fit_rows], y.iloc[fit_rows])
        for key in ("epochs", "best_epoch", "steps", "n_fit", "n_validation"):
            assert member.info[key] == alone.info[key], key
        assert member.info["best_validation_loss"] == pytest.approx(
            alone.info["best_validation_loss"], rel=1e-3)
        stacked, single = member.predict(x_test), alone.predict(x_test)
        rmse = lambda p: np.sqrt(((p - y_test) ** 2).mean())  # noqa: E731
        np.testing.assert_allclose(rmse(stacked), rmse(single), rtol=0.02)
        np.testing.assert_allclose(stacked, single, rtol=1e-3, atol=1e-3)


def test_a_member_out_of_patience_stops_alone_and_keeps_its_best_weights():
    """A member whose validation loss stops falling (all weights zero: only the output bias
    learns) stops after ``patience`` epochs with its best weights while the other trains
    on; each ends as when trained in a stack of its own: the same epochs, the same best
    epoch, the same weights up to the last float32 bits (which on some CPUs depend on the
    stack's size: on AMD EPYC about 1e-7, so the stacks are fixed by the number of members,
    see test_the_stacks_are_fixed_by_the_number_of_members_not_by_threads)."""
    pytest.importorskip("tensorflow")
    from metacirc.surrogates.nn import dense_network
    from metacirc.surrogates.stacked import train_stacked_networks
    from metacirc.surrogates.tensorflow_setup import seed_everything, tf
    from metacirc.surrogates.training import validation_split

    rng = np.random.default_rng(0)
    x = rng.uniform(-1.0, 1.0, size=(300, 3))
    y = np.column_stack([np.sin(2.0 * x[:, 0]) + x[:, 1] ** 2, x[:, 2] * x[:, 0]])
    y = (y - y.mean(axis=0)) / y.std(axis=0)
    settings = {"learning_rate": 3e-3, "schedule": "cosine", "batch_size": 32,
                "epochs": 120, "patience": 10, "validation_fraction": 0.2, "max_steps": 10**6}
    seeds = [3, 4]

    def networks(which: list[int]) -> list:
        built = []
        for k in which:
            seed_everything(seeds[k])
            network = dense_network(3, 2, [16, 16], "silu")
            if k == 1:
                network.set_weights([np.zeros_like(w) for w in network.get_weights()])
            built.append(network)
        return built

    pair = networks([0, 1])
    reports = train_stacked_networks(pair, x, y, settings, seeds)
    learning, stuck = reports
    assert stuck.epochs == stuck.best_epoch + settings["patience"] < learning.epochs
    _, rows = validation_split(len(x), settings["validation_fraction"], seeds[1])
    predicted = pair[1](tf.constant(x[rows], tf.float32)).numpy()
    assert float(np.mean((predicted - y[rows]) ** 2)) == pytest.approx(
        stuck.best_validation_loss, rel=1e-5)  # the best weights, not the last
    for k in (0, 1):
        (single,) = networks([k])
        (report,) = train_stacked_networks([single], x, y, settings, [seeds[k]])
        assert (report.epochs, report.best_epoch) == (reports[k].epochs, reports[k].best_epoch)
        assert report.best_validation_loss == pytest.approx(reports[k].best_validation_loss,
                                                            rel=1e-5)
        for a, b in zip(single.get_weights(), pair[k].get_weights(), strict=True):
            np.testing.assert_allclose(a, b, rtol=1e-4, atol=1e-6)


def test_the_stacks_are_fixed_by_the_number_of_members_not_by_threads():
    from metacirc.surrogates.ensemble import STACK_SIZE, member_stacks

    assert [list(s) for s in member_stacks(5)] == [[0, 1, 2, 3, 4]]  # the default: one stack
    assert [list(s) for s in member_stacks(7)] == [[0, 1, 2, 3], [4, 5, 6]]
    for members in range(1, 23):
        stacks = member_stacks(members)
        assert np.array_equal(np.concatenate(stacks), np.arange(members))
        assert max(len(s) for s in stacks) <= STACK_SIZE
        assert len(stacks) == -(-members // STACK_SIZE)


def test_the_compiled_predictor_gives_the_ensemble_mean_and_calibrated_std(ensemble):
    # the posterior's sampler asks it thousands of times: one TensorFlow call, same numbers
    x_test, _ = toy_table(300, seed=8)
    mean, std = ensemble.compiled_predictor()(x_test[ensemble.input_names].to_numpy())
    np.testing.assert_allclose(mean, ensemble.predict(x_test).to_numpy(), rtol=1e-4, atol=1e-5)
    np.testing.assert_allclose(std, ensemble.predict_std(x_test).to_numpy(), rtol=1e-3,
                               atol=1e-6)


def test_the_ensemble_answers_the_optional_hooks_and_a_member_only_its_numpy_pass(ensemble):
    # callers ask the Surrogate hooks, never probe attributes
    x_test, _ = toy_table(50, seed=9)
    assert ensemble.member_surrogates() == ensemble.members
    assert ensemble.spread_calibration() is ensemble.calibration
    np.testing.assert_allclose(ensemble.predict_raw_std(x_test),
                               ensemble.predict_std(x_test, calibrated=False))
    x = x_test[ensemble.input_names].to_numpy()
    for predictor in (ensemble.batched_predictor(), ensemble.numpy_predictor()):
        mean, std = predictor(x)
        np.testing.assert_allclose(mean, ensemble.predict(x_test).to_numpy(), rtol=1e-4,
                                   atol=1e-5)
        np.testing.assert_allclose(std, ensemble.predict_std(x_test).to_numpy(), rtol=1e-3,
                                   atol=1e-6)
    member = ensemble.members[0]
    assert member.member_surrogates() is None and member.spread_calibration() is None
    assert member.batched_predictor() is None
    mean, std = member.numpy_predictor()(x)  # one network: its NumPy pass, no spread
    np.testing.assert_allclose(mean, member.predict(x_test).to_numpy(), rtol=1e-4, atol=1e-5)
    assert not std.any()


def test_ensemble_sobol_interval_holds_the_analytic_ishigami_indices(ensemble):
    from metacirc.stages.ensemble_sensitivity import ensemble_sensitivity

    problem = {"num_vars": 3, "names": NAMES, "bounds": [[-np.pi, np.pi]] * 3}
    zero_d = pd.DataFrame({"output": "y", "input": NAMES, "S1": np.nan,
                           "ST": [ISHIGAMI_ST[n] for n in NAMES], "ST_conf": 0.0})
    result = ensemble_sensitivity(problem, ["y", "y_pos"], ensemble.members, zero_d,
                                  {"nn_base_samples": 2048, "bootstrap_resamples": 50,
                                   "conf_level": 0.95}, seed=3)  # fmt: skip
    rows = result.table[result.table["output"] == "y"]
    assert rows["inside"].all(), rows
    assert result.summary["pairs_compared"] == 3  # y_pos has no reference: left out
    assert result.summary["coverage_strict"] == 1.0
    # an interval that does not hold a wrong reference
    wrong = zero_d.assign(ST=zero_d["ST"] + 0.3)
    assert ensemble_sensitivity(problem, ["y", "y_pos"], ensemble.members, wrong,
                                {"nn_base_samples": 2048, "bootstrap_resamples": 50,
                                 "conf_level": 0.95}, seed=3).summary["coverage_strict"] == 0.0


DETERMINISM = """
import sys, json, numpy as np, pandas as pd
from metacirc.surrogates.base import InputBound
from metacirc.surrogates.registry import build_surrogate
BOUNDS = [InputBound(f"x{k}", -np.pi, np.pi) for k in range(1, 4)]
def toy_table(n, seed):
    x = np.random.default_rng(seed).uniform(-np.pi, np.pi, size=(n, 3))
    y = np.sin(x[:, 0]) + 7.0 * np.sin(x[:, 1]) ** 2
    return pd.DataFrame(x, columns=["x1", "x2", "x3"]), pd.DataFrame({"y": y, "y_pos": y + 20})
x, y = toy_table(300, seed=8)
settings = {"members": 7, "epochs": 30, "patience": 30, "max_steps": 150, "batch_size": 64}
e = build_surrogate("nn_ensemble", BOUNDS, ["y", "y_pos"], settings, seed=4,
                    threads=int(sys.argv[1])).fit(x, y)
x_test, _ = toy_table(50, seed=9)
print(json.dumps([e.predict(x_test).to_numpy().tolist(),
                  e.predict_std(x_test).to_numpy().tolist()]))
"""


@pytest.mark.slow
def test_ensemble_fit_does_not_depend_on_threads():
    """Seven members as stacks of four and three (STACK_SIZE 5), one after the other in
    this process (1 thread) or side by side in two worker processes (2 threads): the same
    bits. (Two processes that agree are also a rerun that agrees; the same seed in one
    process is test_same_seed_same_ensemble_and_same_saved_spec.)"""
    pytest.importorskip("tensorflow")
    outputs = [
        subprocess.run([sys.executable, "-c", DETERMINISM, str(threads)], cwd=REPO,
                       capture_output=True, text=True, check=True, timeout=600).stdout
        for threads in (1, 2)
    ]  # fmt: skip
    one, two = (json.loads(o.strip().splitlines()[-1]) for o in outputs)
    assert one == two


def test_same_seed_same_ensemble_and_same_saved_spec(tmp_path):
    pytest.importorskip("tensorflow")
    x, y = toy_table(300, seed=8)
    settings = {"members": 2, "epochs": 30, "patience": 30, "max_steps": 120, "batch_size": 64}
    x_test, _ = toy_table(50, seed=9)
    fits = []
    for k in range(2):
        e = build_surrogate("nn_ensemble", BOUNDS, ["y", "y_pos"], settings, seed=4).fit(x, y)
        e.save(tmp_path / str(k))
        fits.append((e.predict(x_test), e.predict_std(x_test)))
    pd.testing.assert_frame_equal(fits[0][0], fits[1][0], check_exact=True)
    pd.testing.assert_frame_equal(fits[0][1], fits[1][1], check_exact=True)
    saved = sorted(p.relative_to(tmp_path / "0") for p in (tmp_path / "0").rglob("*")
                   if p.is_file() and p.name != "timing.json")  # fmt: skip
    assert {"surrogate.json", "calibration.npz"} <= {str(p) for p in saved}
    assert {p.name for p in saved if p.parts[0] == "members"} >= {"network.keras",
                                                                  "output_scaler.npz"}
    for name in saved:  # every file but the fit times: the same bytes
        assert (tmp_path / "0" / name).read_bytes() == (tmp_path / "1" / name).read_bytes()
    other = build_surrogate("nn_ensemble", BOUNDS, ["y", "y_pos"], settings, seed=5).fit(x, y)
    assert not np.allclose(other.predict(x_test), fits[0][0])
