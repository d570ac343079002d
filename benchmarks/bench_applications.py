"""Speed of the applications on the default study's saved metamodels (run `make run` first).

- the patient UQ's inverse problems: 2048 measurement samples x 4 starts through the NN of
  the pre-intervention PAH model, one batch (the issue's budget: 60 s on 2 cores);
- the NN Sobol' study of every model (N = 16384, (d+2)N predictions, bootstrap included),
  against the 0D model's cost for the same design, extrapolated from the measured
  batched runs/s of `bench_<model>.json`;
- one inverse problem solved directly on the 0D model by bounded least squares (batched
  finite differences), per problem, from the UQ rule's reference subset.
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd

sys.path.insert(0, str(Path(__file__).resolve().parent))
from metacirc.analysis.sobol import sobol_indices
from metacirc.analysis.uq import measurement_samples
from metacirc.parameters import load_parameter_space
from metacirc.stages.patient_uq import measurement_inverse
from metacirc.study.schema import validate_config
from metacirc.surrogates.saved import load_largest
from metacirc.surrogates.tensorflow_setup import configure_tensorflow
from metacirc.surrogates.threads import limit_threads
from record import RESULTS_DIR, record

REPO = Path(__file__).resolve().parents[1]


def saved(model: str, method: str = "nn"):
    folder = REPO / "results" / model / "surrogates" / method
    if not folder.exists():
        raise SystemExit(f"{folder} is missing: run `make run` first")
    return load_largest(folder, threads=2)


def inverse_uq_batch() -> dict[str, float]:
    uq = validate_config({})["uq"]
    samples = measurement_samples({k: v["value"] for k, v in uq["measurements"].items()},
                                  {k: v["relative_error"] for k, v in uq["measurements"].items()},
                                  n=2048, seed=1)
    train = pd.read_parquet(REPO / "results" / "pah_pre" / "split" / "train.parquet")
    solver = {"starts": 4, "iterations": 2000}
    result, _ = measurement_inverse(saved("pah_pre"), samples, train, uq, solver, seed=1)
    return {"problems": 2048, "starts": 4, "iterations": result.iterations_run,
            "seconds": round(result.seconds, 2),
            "median_best_misfit": float(np.median(result.misfit.min(axis=1)))}


def nn_sobol(model: str, base_samples: int = 16384) -> dict[str, float]:
    nn = saved(model)
    space = load_parameter_space(REPO / "config" / "models" / f"{model}.yaml")
    problem = space.salib_problem()

    def predict(values: np.ndarray) -> np.ndarray:
        return nn.predict(pd.DataFrame(values, columns=problem["names"])).to_numpy()

    start = time.perf_counter()
    sobol_indices(predict, problem, base_samples, seed=1, output_names=nn.output_names)
    seconds = time.perf_counter() - start
    runs = (problem["num_vars"] + 2) * base_samples
    result = {"base_samples": base_samples, "predictions": runs, "seconds": round(seconds, 2)}
    model_bench = RESULTS_DIR / f"bench_{model}.json"
    if model_bench.exists():
        speed = json.loads(model_bench.read_text())["measurements"]
        per_second = speed.get("runs_per_s")  # batched, numba_threads of that benchmark
        if per_second:
            result["zero_d_seconds_extrapolated"] = round(runs / per_second, 1)
    return result


def main() -> None:
    limit_threads(2)
    configure_tensorflow(2)
    measurements: dict[str, object] = {"threads": 2}
    measurements["inverse_uq_2048x4"] = inverse_uq_batch()
    for model in ("liver", "pah", "perfusion"):
        measurements[f"nn_sobol_{model}"] = nn_sobol(model)
    reference = REPO / "results" / "pah" / "uq" / "reference_0d.csv"
    if reference.exists():
        table = pd.read_csv(reference)
        measurements["zero_d_least_squares_seconds_per_problem"] = float(
            table["seconds_per_problem"].iloc[0])
    record("bench_applications", measurements)


if __name__ == "__main__":
    main()
