"""The network surrogates (nn, nn_paper, lstm, nn_signal) on cheap functions with known answers."""

from __future__ import annotations

import re

import numpy as np
import pandas as pd
import pytest
from metacirc.analysis.metrics import q2_score, signal_relative_l2
from metacirc.surrogates import (
    ExtrapolationWarning,
    SurrogateFileError,
    SurrogateInputError,
    build_surrogate,
    load_surrogate,
)
from metacirc.surrogates.base import InputBound

pytest.importorskip("tensorflow")

BOUNDS = [InputBound(f"x{k}", -np.pi, np.pi) for k in range(1, 4)]
NAMES = [b.name for b in BOUNDS]
FAST = {"epochs": 400, "patience": 40, "max_steps": 3000, "batch_size": 64}


def ishigami(x: np.ndarray) -> np.ndarray:
    return np.sin(x[:, 0]) + 7.0 * np.sin(x[:, 1]) ** 2 + 0.1 * x[:, 2] ** 4 * np.sin(x[:, 0])


def table(n: int, seed: int) -> tuple[pd.DataFrame, pd.DataFrame]:
    x = np.random.default_rng(seed).uniform(-np.pi, np.pi, size=(n, 3))
    y = ishigami(x)
    outputs = pd.DataFrame({"y": y, "y_positive": y + 20.0})
    return pd.DataFrame(x, columns=NAMES), outputs


@pytest.fixture(scope="module")
def test_set():
    return table(2000, seed=99)


def q2_of(surrogate, test_set) -> float:
    x_test, y_test = test_set
    predicted = surrogate.predict(x_test)
    return min(q2_score(y_test[c].to_numpy(), predicted[c].to_numpy()) for c in y_test)


def test_q2_rises_with_training_size_on_ishigami(test_set):
    scores = []
    for n in (60, 300, 1500):
        x, y = table(n, seed=n)
        nn = build_surrogate("nn", BOUNDS, ["y", "y_positive"], FAST, seed=1).fit(x, y)
        scores.append(q2_of(nn, test_set))
    assert scores[0] < scores[1] < scores[2]
    assert scores[2] > 0.98


def test_paper_network_is_the_64_32_32_relu_preset(test_set):
    x, y = table(800, seed=5)
    paper = build_surrogate("nn_paper", BOUNDS, ["y", "y_positive"], FAST, seed=1).fit(x, y)
    widths = [layer.units for layer in paper.network.layers]
    assert widths == [64, 32, 32, 2]
    assert paper.network.layers[0].activation.__name__ == "relu"
    assert q2_of(paper, test_set) > 0.8


def test_save_and_load_give_identical_predictions_and_fits_are_deterministic(tmp_path, test_set):
    x, y = table(300, seed=3)
    first = build_surrogate("nn", BOUNDS, ["y", "y_positive"], FAST, seed=7).fit(x, y)
    second = build_surrogate("nn", BOUNDS, ["y", "y_positive"], FAST, seed=7).fit(x, y)
    x_test = test_set[0]
    np.testing.assert_array_equal(first.predict(x_test), second.predict(x_test))
    first.save(tmp_path / "nn")
    loaded = load_surrogate(tmp_path / "nn")
    assert loaded.method_name == "nn" and loaded.n_train == 300
    np.testing.assert_array_equal(first.predict(x_test), loaded.predict(x_test))
    other_seed = build_surrogate("nn", BOUNDS, ["y", "y_positive"], FAST, seed=8).fit(x, y)
    assert not np.array_equal(first.predict(x_test), other_seed.predict(x_test))


def test_tensorflow_forward_matches_predict(test_set):
    x, y = table(200, seed=4)
    nn = build_surrogate("nn", BOUNDS, ["y", "y_positive"], FAST, seed=1).fit(x, y)
    forward = nn.tensorflow_forward()
    x_test = test_set[0].iloc[:50]
    np.testing.assert_allclose(
        forward(x_test.to_numpy()).numpy(), nn.predict(x_test).to_numpy(), rtol=1e-5, atol=1e-5
    )


@pytest.mark.parametrize(
    ("change", "message"),
    [
        (lambda x: x.drop(columns="x2"), "missing input column(s) ['x2']"),
        (lambda x: x.assign(x4=0.0), "unknown input column(s) ['x4']"),
        (lambda x: x.assign(x3=np.where(x.index == 2, np.nan, x.x3)), "input column 'x3'"),
        (lambda x: x.assign(x1="abc"), "['x1'] are not numeric"),
    ],
)
def test_bad_input_is_rejected_naming_the_column(change, message):
    x, y = table(50, seed=1)
    nn = build_surrogate("nn", BOUNDS, ["y", "y_positive"], {**FAST, "max_steps": 10})
    with pytest.raises(SurrogateInputError) as error:
        nn.fit(change(x), y)
    assert message in str(error.value)


def test_mismatched_lengths_and_unknown_settings_are_rejected():
    x, y = table(50, seed=1)
    nn = build_surrogate("nn", BOUNDS, ["y", "y_positive"], {**FAST, "max_steps": 10})
    with pytest.raises(SurrogateInputError, match="50 input rows but 49 output rows"):
        nn.fit(x, y.iloc[:49])
    with pytest.raises(ValueError, match=r"hidden: unknown setting of method .nn.; allowed"):
        build_surrogate("nn", BOUNDS, ["y"], {"hidden": [3]})


def pulses(n: int, seed: int) -> tuple[pd.DataFrame, pd.DataFrame, np.ndarray]:
    """A signal family like an indicator-dilution curve: a gamma-variate of known shape."""
    rng = np.random.default_rng(seed)
    bounds = {"arrival": (2.0, 6.0), "height": (1.0, 3.0), "width": (1.0, 2.0)}
    x = pd.DataFrame({k: rng.uniform(*b, size=n) for k, b in bounds.items()})
    times = np.linspace(0.0, 20.0, 40)
    shift = np.clip(times[None, :] - x["arrival"].to_numpy()[:, None], 0.0, None)
    width = x["width"].to_numpy()[:, None]
    signal = x["height"].to_numpy()[:, None] * (shift / width) ** 2 * np.exp(-shift / width)
    columns = [f"signal_{k:02d}" for k in range(times.size)]
    return x, pd.DataFrame(signal, columns=columns), times


@pytest.mark.parametrize("method", ["lstm", "nn_signal"])
def test_signal_surrogates_learn_a_pulse_family(method, tmp_path):
    x, y, _ = pulses(600, seed=1)
    x_test, y_test, _ = pulses(300, seed=2)
    bounds = [InputBound("arrival", 2, 6), InputBound("height", 1, 3), InputBound("width", 1, 2)]
    settings = {"epochs": 150, "max_steps": 1200, "batch_size": 64}
    if method == "lstm":
        settings["steps"] = 10
    surrogate = build_surrogate(method, bounds, list(y.columns), settings, seed=3).fit(x, y)
    error = signal_relative_l2(y_test.to_numpy(), surrogate.predict(x_test).to_numpy())
    assert np.nanmean(error) < 0.15
    surrogate.save(tmp_path / method)
    np.testing.assert_array_equal(
        surrogate.predict(x_test), load_surrogate(tmp_path / method).predict(x_test)
    )


def test_lstm_steps_must_divide_the_signal():
    x, y, _ = pulses(50, seed=1)
    bounds = [InputBound("arrival", 2, 6), InputBound("height", 1, 3), InputBound("width", 1, 2)]
    lstm = build_surrogate("lstm", bounds, list(y.columns), {"steps": 7})
    with pytest.raises(SurrogateInputError, match=r"steps: 7 does not divide.*40 samples"):
        lstm.fit(x, y)


def test_an_output_constant_up_to_noise_is_its_mean_and_does_not_stop_the_others(test_set):
    x, y = table(800, seed=6)
    noise = np.random.default_rng(0).normal(0.0, 1e-5, len(y))
    y = y.assign(ratio=1.0 + noise)  # like Qp:Qs without a shunt: 1 up to solver noise
    nn = build_surrogate("nn", BOUNDS, ["y", "y_positive", "ratio"], FAST, seed=1).fit(x, y)
    assert nn.info["constant_outputs"] == ["ratio"]
    predicted = nn.predict(test_set[0])
    np.testing.assert_allclose(predicted["ratio"], y["ratio"].mean(), rtol=1e-9)  # log mean
    forward = nn.tensorflow_forward()(test_set[0].to_numpy()[:5]).numpy()
    np.testing.assert_allclose(forward[:, 2], y["ratio"].mean(), rtol=1e-6)
    assert q2_score(test_set[1]["y"].to_numpy(), predicted["y"].to_numpy()) > 0.9


@pytest.mark.parametrize("method", ["nn", "lstm"])
def test_the_same_fit_saves_the_same_bytes_and_timings_apart(method, tmp_path):
    """Fitted twice in one process (Keras' layer counters and object ids move on), saved
    files are byte-identical; the fit time is in timing.json alone."""
    if method == "nn":
        x, y = table(80, seed=2)
        bounds, outputs, settings = BOUNDS, ["y", "y_positive"], {"hidden_layers": [8]}
    else:
        x, y, _ = pulses(80, seed=2)
        bounds = [InputBound("arrival", 2, 6), InputBound("height", 1, 3),
                  InputBound("width", 1, 2)]
        outputs, settings = list(y.columns), {"steps": 10, "units": 4, "dense_head": 4}
    settings = {**settings, "epochs": 3, "max_steps": 20}
    for k in range(2):
        surrogate = build_surrogate(method, bounds, outputs, settings, seed=5).fit(x, y)
        surrogate.save(tmp_path / str(k))
    names = sorted(p.name for p in (tmp_path / "0").iterdir())
    assert "timing.json" in names
    assert "fit_seconds" not in (tmp_path / "0" / "surrogate.json").read_text()
    for name in names:
        if name != "timing.json":
            first, second = ((tmp_path / k / name).read_bytes() for k in ("0", "1"))
            assert first == second, name
    loaded = load_surrogate(tmp_path / "1")
    assert loaded.fit_seconds == pytest.approx(surrogate.fit_seconds)
    np.testing.assert_array_equal(loaded.predict(x), surrogate.predict(x))


def test_a_truncated_network_file_is_an_error_naming_it(tmp_path):
    x, y = table(60, seed=2)
    nn = build_surrogate("nn", BOUNDS, ["y"], {"hidden_layers": [4], "epochs": 2}, seed=1)
    nn.fit(x, y[["y"]]).save(tmp_path / "nn")
    network = tmp_path / "nn" / "network.keras"
    network.write_bytes(network.read_bytes()[:200])
    with pytest.raises(SurrogateFileError, match=re.escape(str(network))):
        load_surrogate(tmp_path / "nn")


def test_nn_warns_when_it_extrapolates():
    x, y = table(60, seed=2)
    nn = build_surrogate("nn", BOUNDS, ["y"], {"hidden_layers": [4], "epochs": 2}, seed=1)
    nn.fit(x, y[["y"]])
    with pytest.warns(ExtrapolationWarning, match=r"x1 up to 100 % of its range below"):
        nn.predict(x.iloc[:4].assign(x1=-3 * np.pi))
