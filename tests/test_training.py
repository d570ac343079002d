"""The network training loop (in-graph early stopping, fused Adam) and the LSTM network's
shorter route, against what they replace: Keras' Adam, the epoch of lowest validation
loss, the LSTM's layer graph; and fits that do not depend on TensorFlow's threads."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

tf_setup = pytest.importorskip("metacirc.surrogates.tensorflow_setup")
from keras.src.models.functional import Functional  # noqa: E402
from metacirc.surrogates.lstm import few_to_sequence_network  # noqa: E402
from metacirc.surrogates.nn import dense_network  # noqa: E402
from metacirc.surrogates.registry import method_settings  # noqa: E402
from metacirc.surrogates.training import (  # noqa: E402
    _TRAINERS,
    FusedAdam,
    train_network,
    validation_split,
)

keras, tf = tf_setup.keras, tf_setup.tf
REPO = Path(__file__).resolve().parents[1]


def toy(n: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Scaled inputs (n, 3) in [-1, 1] and two standardised-looking outputs."""
    x = np.random.default_rng(seed).uniform(-1.0, 1.0, size=(n, 3))
    y = np.column_stack([np.sin(3 * x[:, 0]) + x[:, 1] ** 2, x[:, 2] * x[:, 0]])
    return x, y


def fitted(epochs: int, patience: int, seed: int = 4):
    """A small dense network trained on noisy ``toy`` data at a high constant rate (it
    overfits: the best epoch is not the last)."""
    x, y = toy(300, seed=1)
    y = y + np.random.default_rng(0).normal(0.0, 0.3, y.shape)
    settings = {**method_settings("nn"), "schedule": "constant", "learning_rate": 0.05,
                "batch_size": 32, "epochs": epochs, "patience": patience}  # fmt: skip
    tf_setup.seed_everything(seed)
    network = dense_network(3, 2, [16, 16], "silu")
    report = train_network(network, x, y, settings, seed)
    return network, report, (x, y, settings)


def test_training_ends_with_the_weights_of_its_best_epoch():
    network, report, (x, y, settings) = fitted(epochs=40, patience=40)
    assert report.epochs == 40 and report.best_epoch < 40  # later epochs were worse
    # trained again for exactly best_epoch epochs, the last epoch is the best: its weights
    again, again_report, _ = fitted(epochs=report.best_epoch, patience=40)
    assert again_report.best_epoch == report.best_epoch
    for kept, last in zip(network.get_weights(), again.get_weights(), strict=True):
        np.testing.assert_array_equal(kept, last)
    _, validation = validation_split(len(x), settings["validation_fraction"], 4)
    loss = np.mean((network(x[validation].astype("float32")).numpy() - y[validation]) ** 2)
    assert loss == pytest.approx(report.best_validation_loss, rel=1e-5)


def test_training_stops_patience_epochs_after_its_best():
    _, report, _ = fitted(epochs=400, patience=3)
    assert report.epochs == report.best_epoch + 3 < 400
    assert report.steps == report.epochs * 9  # 270 fitting rows in batches of 32


def test_fits_of_one_architecture_share_one_trace_and_give_what_a_fit_alone_gives():
    """Other sizes and settings in between, a fit through the shared trainer is the fit
    of a trainer of its own, bit for bit; the shared one is traced once."""
    key = ("test", 3, 2, "[16, 16]")

    def fit(n: int, settings: dict, shared: bool) -> list[np.ndarray]:
        x, y = toy(n, seed=n)
        tf_setup.seed_everything(7)
        network = dense_network(3, 2, [16, 16], "silu")
        build = lambda: dense_network(3, 2, [16, 16], "silu")  # noqa: E731
        train_network(network, x, y, settings, seed=7,
                      architecture=(key, build) if shared else None)  # fmt: skip
        return network.get_weights()

    first = {**method_settings("nn"), "epochs": 30, "batch_size": 32}
    other = {**first, "schedule": "constant", "batch_size": 50, "patience": 2, "epochs": 9}
    shared = fit(300, first, shared=True)
    fit(120, other, shared=True)
    for again in (fit(300, first, shared=True), fit(300, first, shared=False)):
        for a, b in zip(shared, again, strict=True):
            np.testing.assert_array_equal(a, b)
    assert _TRAINERS[key].run.experimental_get_tracing_count() == 1


def test_fused_adam_is_keras_adam():
    x = tf.constant(toy(64, seed=2)[0], tf.float32)
    networks = []
    for _ in range(2):
        tf_setup.seed_everything(3)
        networks.append(dense_network(3, 2, [8], "tanh"))
    initial = networks[0].get_weights()
    keras_adam = keras.optimizers.Adam(keras.optimizers.schedules.CosineDecay(0.01, 20))
    fused = FusedAdam(networks[1].trainable_variables,
                      keras.optimizers.schedules.CosineDecay(0.01, 20))  # fmt: skip
    variables = networks[0].trainable_variables
    updates = [lambda g: keras_adam.apply_gradients(zip(g, variables, strict=True)),
               fused.apply]  # fmt: skip
    for _ in range(20):
        for network, update in zip(networks, updates, strict=True):
            with tf.GradientTape() as tape:
                loss = tf.reduce_mean(tf.square(network(x) - 1.0))
            update(tape.gradient(loss, network.trainable_variables))
    for a, b in zip(networks[0].get_weights(), networks[1].get_weights(), strict=True):
        np.testing.assert_allclose(a, b, rtol=1e-5, atol=1e-6)
    assert not np.allclose(networks[1].get_weights()[0], initial[0])


def test_the_lstm_network_computes_its_layer_graph(tmp_path):
    tf_setup.seed_everything(5)
    network = few_to_sequence_network(3, 40, 10, 6, 5)
    # weights trained a little, so that no gate sits at its initial value
    x, _ = toy(120, seed=3)
    y = np.sin(np.linspace(0, 3, 40))[None, :] * x[:, :1]
    settings = {**method_settings("lstm"), "epochs": 5, "batch_size": 32}
    train_network(network, x, y, settings, seed=5)
    inputs = tf.constant(x[:50], tf.float32)
    with tf.GradientTape(persistent=True) as tape:
        short = network(inputs)
        graph = Functional.call(network, inputs)  # Keras' layers, its LSTM loop
    np.testing.assert_allclose(short.numpy(), graph.numpy(), rtol=1e-5, atol=1e-6)
    for a, b in zip(tape.gradient(short, network.trainable_variables),
                    tape.gradient(graph, network.trainable_variables), strict=True):
        np.testing.assert_allclose(a.numpy(), b.numpy(), rtol=1e-4, atol=1e-5)
    # a weights file of the plain layer graph (what the LSTM surrogate saved before) loads
    plain = keras.Model(network.inputs, network.outputs)
    plain.save_weights(tmp_path / "plain.weights.h5")
    tf_setup.seed_everything(6)
    rebuilt = few_to_sequence_network(3, 40, 10, 6, 5)
    rebuilt.load_weights(tmp_path / "plain.weights.h5")
    np.testing.assert_array_equal(rebuilt(inputs).numpy(), short.numpy())


THREADS = """
import sys, json, numpy as np, pandas as pd
from metacirc.surrogates.base import InputBound
from metacirc.surrogates.registry import build_surrogate
rng = np.random.default_rng(8)
x = pd.DataFrame(rng.uniform(-1, 1, size=(300, 3)), columns=["a", "b", "c"])
bounds = [InputBound(name, -1.0, 1.0) for name in x]
times = np.linspace(0.0, 1.0, 40)
signal = np.sin(np.outer(x["a"] + 2.0, times)) * (x["b"].to_numpy()[:, None] + 2.0)
y = pd.DataFrame(signal, columns=[f"s{k}" for k in range(40)])
out = []
for method, settings in [("nn", {"hidden_layers": [32, 32]}),
                         ("lstm", {"steps": 10, "units": 8, "dense_head": 8})]:
    settings = {**settings, "epochs": 20, "max_steps": 60, "batch_size": 64}
    surrogate = build_surrogate(method, bounds, list(y.columns), settings, seed=3,
                                threads=int(sys.argv[1])).fit(x, y)
    out.append(surrogate.predict(x.iloc[:20]).to_numpy().tolist())
print(json.dumps(out))
"""


@pytest.mark.slow
def test_network_fits_do_not_depend_on_threads():
    """nn and lstm fitted on one TensorFlow thread or on two: the same bits."""
    outputs = [
        subprocess.run([sys.executable, "-c", THREADS, str(threads)], cwd=REPO,
                       capture_output=True, text=True, check=True, timeout=600).stdout
        for threads in (1, 2)
    ]  # fmt: skip
    one, two = (json.loads(o.strip().splitlines()[-1]) for o in outputs)
    assert one == two
