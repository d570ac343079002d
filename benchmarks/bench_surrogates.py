"""Metamodel fit times on the default study's datasets (run `make run` first).

Measures, on this machine, with the study's default settings and 1 thread (what a fit job
of the default study gets):
- NN (`nn`) fit at Model 1's and Model 2's full training size, and the same network
  trained through Keras' ``Model.fit`` for the same number of epochs in the same process:
  the ratio is what the compiled epoch loop saves;
- PCE at Model 1's full training size (least squares on the truncated basis, the default
  there) and at 1,000 points both ways (the default, and LARS selection forced), so the
  ratio shows what choosing the strategy by sample size saves;
- GP at its cap (`max_train`) on Models 1 and 2;
- LSTM and the dense signal network at Model 3's full size.
Every fit also reports its lowest test Q² (or mean relative L2 error of the signal).
"""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd

sys.path.insert(0, str(Path(__file__).resolve().parent))
from metacirc.analysis.metrics import q2_score, signal_relative_l2
from metacirc.parameters import load_parameter_space
from metacirc.surrogates import build_surrogate
from metacirc.surrogates.registry import method_settings
from metacirc.surrogates.threads import limit_threads
from record import record

REPO = Path(__file__).resolve().parents[1]


def dataset(model: str) -> tuple[pd.DataFrame, pd.DataFrame, list, list[str], list[str]]:
    split = REPO / "results" / model / "split"
    if not (split / "train.parquet").exists():
        raise SystemExit(f"{split}/train.parquet is missing: run `make run` first")
    space = load_parameter_space(REPO / "config" / "models" / f"{model}.yaml")
    signal = [o for o in space.outputs if o.size > 1]
    return (
        pd.read_parquet(split / "train.parquet"),
        pd.read_parquet(split / "test.parquet"),
        list(space.sampled_inputs),
        [o.name for o in space.scalar_outputs],
        signal[0].columns if signal else [],
    )


def fit(model: str, method: str, n: int | None = None, overrides: dict | None = None,
        signal: bool = False) -> dict[str, float]:
    train, test, inputs, scalars, signal_columns = dataset(model)
    outputs = signal_columns if signal else scalars
    names = [p.name for p in inputs]
    rows = train if n is None else train.iloc[:n]
    surrogate = build_surrogate(method, inputs, outputs, overrides, seed=1, threads=1)
    surrogate.fit(rows[names], rows[outputs])
    predicted = surrogate.predict(test[names])
    result = {"n_train": len(rows), "fit_seconds": round(surrogate.fit_seconds, 2)}
    if signal:
        error = signal_relative_l2(test[outputs].to_numpy(), predicted.to_numpy())
        result["mean_signal_rel_l2"] = float(np.nanmean(error))
    else:
        result["lowest_q2"] = min(
            q2_score(test[c].to_numpy(), predicted[c].to_numpy()) for c in outputs
        )
    print(model, method, result, flush=True)
    return result


def keras_fit_baseline(model: str, epochs: int = 20) -> dict[str, float]:
    """Seconds per epoch of the `nn` network: our compiled epoch loop against Model.fit."""
    from metacirc.surrogates.nn import dense_network
    from metacirc.surrogates.tensorflow_setup import keras
    from metacirc.surrogates.training import train_network

    train, _, inputs, scalars, _ = dataset(model)
    settings = method_settings("nn", {"epochs": epochs, "patience": epochs})
    x = np.random.default_rng(0).uniform(-1, 1, size=(len(train), len(inputs)))
    y = train[scalars].to_numpy()
    y = (y - y.mean(axis=0)) / y.std(axis=0)
    network = dense_network(x.shape[1], y.shape[1], settings["hidden_layers"], "silu")
    start = time.perf_counter()
    train_network(network, x, y, settings, seed=1)
    ours = (time.perf_counter() - start) / epochs
    network = dense_network(x.shape[1], y.shape[1], settings["hidden_layers"], "silu")
    network.compile(optimizer=keras.optimizers.Adam(settings["learning_rate"]), loss="mse")
    start = time.perf_counter()
    network.fit(x, y, batch_size=settings["batch_size"], epochs=epochs, verbose=0,
                validation_split=settings["validation_fraction"])
    keras_fit = (time.perf_counter() - start) / epochs
    return {"epoch_seconds_compiled_loop": round(ours, 4),
            "epoch_seconds_keras_model_fit": round(keras_fit, 4),
            "speedup": round(keras_fit / ours, 2)}


def main() -> None:
    os.environ.setdefault("TF_CPP_MIN_LOG_LEVEL", "2")
    limit_threads(1)
    from metacirc.surrogates.tensorflow_setup import configure_tensorflow

    configure_tensorflow(1)
    measurements: dict[str, object] = {"threads": 1}
    measurements["nn_liver_full"] = fit("liver", "nn")
    measurements["nn_pah_full"] = fit("pah", "nn")
    measurements["nn_paper_liver_full"] = fit("liver", "nn_paper")
    measurements["nn_epoch_loop_vs_keras_fit_liver"] = keras_fit_baseline("liver")
    measurements["pce_liver_full"] = fit("liver", "pce")
    # the same candidate bases (at most 300 terms) both ways
    measurements["pce_liver_1000_default_basis_300"] = fit("liver", "pce", 1000,
                                                           {"max_basis_size": 300})
    measurements["pce_liver_1000_lars_forced_basis_300"] = fit(
        "liver", "pce", 1000,
        {"max_basis_size": 300, "lars_max_ratio": 1e9, "lars_max_train": 10**9},
    )
    cap = method_settings("gp")["max_train"]
    measurements["gp_liver_cap"] = fit("liver", "gp", cap)
    measurements["gp_pah_cap"] = fit("pah", "gp", cap)
    measurements["lstm_perfusion_full"] = fit("perfusion", "lstm", signal=True)
    measurements["nn_signal_perfusion_full"] = fit("perfusion", "nn_signal", signal=True)
    record("bench_surrogates", measurements)


if __name__ == "__main__":
    main()
