"""The NumPy forward pass of fitted dense networks (the posterior sampler's predictor)
against the Keras networks it copies: plain nn of every activation, log and constant
outputs, and the stacked members of an nn_ensemble with its calibrated spread."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from metacirc.surrogates import build_surrogate
from metacirc.surrogates.base import InputBound
from metacirc.surrogates.numpy_forward import (
    ensemble_forward,
    network_forward,
    stacked_networks,
    supports_numpy_forward,
)

pytest.importorskip("tensorflow")

BOUNDS = [InputBound("a", -2.0, 3.0), InputBound("b", 10.0, 20.0), InputBound("c", 0.1, 0.5)]
NAMES = [b.name for b in BOUNDS]
OUTPUTS = ["signed", "positive", "ratio"]
#: a few epochs of a small network: the weights need not be good, only the copy exact
TINY = {"hidden_layers": [16, 8], "epochs": 15, "patience": 15, "max_steps": 200,
        "batch_size": 64}


def toy(n: int, seed: int) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Inputs in the bounds; a signed output (not logged), a positive one spanning a
    decade (logged) and one constant up to noise (its training mean)."""
    rng = np.random.default_rng(seed)
    x = np.column_stack([rng.uniform(b.low, b.high, n) for b in BOUNDS])
    signed = np.sin(x[:, 0]) * x[:, 1] - 5.0
    positive = np.exp(x[:, 0] / 2.0) * x[:, 2] * 40.0
    ratio = 1.0 + rng.normal(0.0, 1e-5, n)
    return (pd.DataFrame(x, columns=NAMES),
            pd.DataFrame({"signed": signed, "positive": positive, "ratio": ratio}))


def assert_close_to_float32(actual: np.ndarray, expected: np.ndarray) -> None:
    """Agreement of a float32 network and its float64 copy: 1e-5 of each column's size."""
    size = np.max(np.abs(expected), axis=0, keepdims=True)
    error = np.max(np.abs(actual - expected) / size, axis=0)
    assert (error <= 1e-5).all(), f"relative errors {error}"


@pytest.fixture(scope="module")
def data():
    return toy(400, seed=1), toy(300, seed=2)[0]


@pytest.mark.parametrize("activation", ["silu", "relu", "tanh", "gelu"])
def test_numpy_forward_reproduces_the_keras_network(activation, data):
    (x, y), x_test = data
    nn = build_surrogate("nn", BOUNDS, OUTPUTS, {**TINY, "activation": activation},
                         seed=3).fit(x, y)  # fmt: skip
    scaler = nn.output_scaler
    assert list(scaler.logged) == [False, True, True] and list(scaler.constant) == [
        False, False, True]
    keras = nn.predict(x_test).to_numpy()
    forward = network_forward(nn)
    assert_close_to_float32(forward(x_test.to_numpy()), keras)
    assert_close_to_float32(network_forward(nn, np.float32)(x_test.to_numpy()), keras)
    np.testing.assert_allclose(forward(x_test.to_numpy())[:, 2], y["ratio"].mean(), rtol=1e-9)
    tf_forward = nn.tensorflow_forward()(x_test.to_numpy()).numpy()
    assert_close_to_float32(forward(x_test.to_numpy()), tf_forward)
    assert supports_numpy_forward(nn)
    for dtype in (np.float64, np.float32):  # the Surrogate hook: the same numbers, no spread
        mean, std = nn.numpy_predictor(dtype)(x_test.to_numpy())
        np.testing.assert_array_equal(mean, network_forward(nn, dtype)(x_test.to_numpy()))
        assert std.shape == mean.shape and not std.any()


def test_stacked_members_give_the_ensemble_mean_and_calibrated_spread(data):
    (x, y), x_test = data
    ensemble = build_surrogate("nn_ensemble", BOUNDS, OUTPUTS, {**TINY, "members": 3},
                               seed=5).fit(x, y)  # fmt: skip
    stacked = stacked_networks(ensemble.members)
    members = stacked(x_test.to_numpy())
    assert members.shape == (3, len(x_test), 3)
    for k, frame in enumerate(ensemble.predict_members(x_test)):
        assert_close_to_float32(members[k], frame.to_numpy())
    for dtype in (np.float64, np.float32):
        mean, std = ensemble_forward(ensemble, dtype)(x_test.to_numpy())
        assert_close_to_float32(mean, ensemble.predict(x_test).to_numpy())
        # the spread is a difference of members: float32 rounding of each shows relative to it
        calibrated = ensemble.predict_std(x_test).to_numpy()
        np.testing.assert_allclose(std[:, :2], calibrated[:, :2], rtol=1e-3)
        np.testing.assert_allclose(std[:, 2], calibrated[:, 2], rtol=1e-3, atol=1e-12)
    compiled_mean, compiled_std = ensemble.compiled_predictor()(x_test.to_numpy())
    mean, std = ensemble_forward(ensemble)(x_test.to_numpy())
    assert_close_to_float32(mean, compiled_mean)
    np.testing.assert_allclose(std[:, :2], compiled_std[:, :2], rtol=1e-3)


def test_the_posterior_predictors_agree_across_backends(data):
    from metacirc.surrogates.predictors import ensemble_predictor, network_predictor

    (x, y), x_test = data
    ensemble = build_surrogate("nn_ensemble", BOUNDS, OUTPUTS, {**TINY, "members": 2},
                               seed=7).fit(x, y)  # fmt: skip
    columns = ["positive", "signed"]
    batch = x_test.to_numpy()[:32]
    numpy_mean, numpy_std = ensemble_predictor(ensemble, columns)(batch)
    tf_mean, tf_std = ensemble_predictor(ensemble, columns, "tensorflow")(batch)
    assert numpy_mean.shape == (32, 2)
    assert_close_to_float32(numpy_mean, tf_mean)
    np.testing.assert_allclose(numpy_std, tf_std, rtol=1e-3)
    member = ensemble.members[0]
    numpy_single, zero = network_predictor(member, columns)(batch)
    tf_single, _ = network_predictor(member, columns, "tensorflow")(batch)
    assert_close_to_float32(numpy_single, tf_single)
    assert not zero.any()
    with pytest.raises(ValueError, match="backend 'torch' is not one of"):
        ensemble_predictor(ensemble, columns, "torch")


def test_unfitted_or_mismatched_networks_are_refused(data):
    (x, y), _ = data
    unfitted = build_surrogate("nn", BOUNDS, OUTPUTS, TINY, seed=1)
    assert unfitted.numpy_predictor() is None and not supports_numpy_forward(unfitted)
    with pytest.raises(TypeError, match="no fitted Keras network"):
        network_forward(unfitted)
    small = build_surrogate("nn", BOUNDS, OUTPUTS, {**TINY, "hidden_layers": [4]},
                            seed=1).fit(x, y)  # fmt: skip
    wide = build_surrogate("nn", BOUNDS, OUTPUTS, {**TINY, "hidden_layers": [6]},
                           seed=1).fit(x, y)  # fmt: skip
    with pytest.raises(TypeError, match="differ in layer shapes"):
        stacked_networks([small, wide])
    with pytest.raises(ValueError, match="dtype must be float64 or float32"):
        stacked_networks([small], np.float16)
    with pytest.raises(ValueError, match=r"inputs must be \(B, 3\)"):
        network_forward(small)(np.zeros((2, 4)))
    with pytest.raises(ValueError, match="dtype must be float64 or float32"):
        small.numpy_predictor(np.float16)


def test_a_network_of_other_layers_has_no_numpy_forward(data):
    """A fitted nn whose network is not a plain Dense stack (as an lstm's is not) declines
    the hook, and the forward passes that ask it refuse it by name."""
    from metacirc.surrogates.tensorflow_setup import keras

    (x, y), _ = data
    nn = build_surrogate("nn", BOUNDS, OUTPUTS, {**TINY, "hidden_layers": [4]},
                         seed=1).fit(x, y)  # fmt: skip
    nn.network = keras.Sequential([keras.Input(shape=(3,)), keras.layers.Dense(4),
                                   keras.layers.Dropout(0.1), keras.layers.Dense(3)])
    assert nn.numpy_predictor() is None and not supports_numpy_forward(nn)
    with pytest.raises(TypeError, match="nn: no fitted Keras network of plain Dense layers"):
        network_forward(nn)
    with pytest.raises(TypeError, match="no fitted Keras network"):
        stacked_networks([nn])
