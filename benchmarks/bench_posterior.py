"""Speed of the patient posterior's sampler on a study's saved nn_ensemble (run `make run`
first, or point `--study` at a finished study folder).

- one log-probability call (half the walkers, the batch emcee's vectorised call gets)
  through the TensorFlow compiled predictor and through the NumPy forward pass, in the same
  process on the same batches;
- the sampler's seconds per 1,000 steps (the configured walkers and moves) with each, and
  with a log-probability that costs nothing (emcee's own time).

Usage: ``python benchmarks/bench_posterior.py [--study DIR] [--steps N] [--threads T]``.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np
import yaml

sys.path.insert(0, str(Path(__file__).resolve().parent))
from metacirc.analysis.posterior import log_posterior_function, sample_posterior
from metacirc.io import read_table
from metacirc.stages.patient_posterior import measurement_sigma
from metacirc.study.schema import validate_config
from metacirc.surrogates.predictors import ensemble_predictor
from metacirc.surrogates.saved import load_largest
from metacirc.surrogates.tensorflow_setup import configure_tensorflow
from metacirc.surrogates.threads import limit_threads
from record import record

REPO = Path(__file__).resolve().parents[1]


#: exit status of a benchmark that cannot run here (run_all.py reports it, not as a failure)
SKIPPED = 77


def study_config(study: Path) -> dict:
    path = study / "config" / "config.yaml"
    return validate_config(yaml.safe_load(path.read_text()) if path.exists() else {})


def call_ms(function, batches: list[np.ndarray], rounds: int = 5) -> float:
    """Median over ``rounds`` of the mean milliseconds per call over ``batches``."""
    function(batches[0])
    times = []
    for _ in range(rounds):
        start = time.perf_counter()
        for batch in batches:
            function(batch)
        times.append((time.perf_counter() - start) / len(batches) * 1e3)
    return float(np.median(times))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--study", type=Path, default=REPO)
    parser.add_argument("--steps", type=int, default=3000)
    parser.add_argument("--threads", type=int, default=1)
    args = parser.parse_args()
    limit_threads(args.threads)
    configure_tensorflow(args.threads)
    config = study_config(args.study)
    uq, posterior = config["uq"], config["posterior"]
    folder = args.study / "results" / uq["pre_model"] / "surrogates" / "nn_ensemble"
    if not folder.exists():
        print(f"skipped: {folder} is missing: run `make run` first (or pass --study)",
              file=sys.stderr)
        raise SystemExit(SKIPPED)
    ensemble = load_largest(folder, threads=args.threads)
    measured, values, half = measurement_sigma(uq)
    names = ensemble.input_names
    estimate = np.array([n not in uq["fixed_inputs"] for n in names])
    fixed = np.array([uq["fixed_inputs"].get(n, low) for n, low in
                      zip(names, ensemble.lower, strict=True)])
    estimated = [n for n, e in zip(names, estimate, strict=True) if e]
    two_step = read_table(args.study / "results" / uq["post_model"] / "uq" / "estimates.csv")
    pool = two_step[estimated].to_numpy(float)
    walkers = int(posterior["walkers"])
    rng = np.random.default_rng(1)
    batches = [pool[rng.choice(len(pool), walkers // 2)] for _ in range(500)]
    log_probs = {
        backend: log_posterior_function(
            ensemble_predictor(ensemble, measured, backend), values, half, ensemble.lower,
            ensemble.upper, estimate, fixed, posterior["likelihood"])
        for backend in ("tensorflow", "numpy")
    }  # fmt: skip
    agreement = np.max(np.abs(log_probs["numpy"](batches[0])
                              - log_probs["tensorflow"](batches[0])))
    measurements: dict[str, object] = {
        "study": str(args.study), "threads": args.threads, "walkers": walkers,
        "batch_rows": walkers // 2, "members": len(ensemble.members),
        "moves": posterior["moves"], "max_log_prob_difference": float(agreement),
    }  # fmt: skip
    for backend, log_prob in log_probs.items():
        measurements[f"log_prob_ms_{backend}"] = round(call_ms(log_prob, batches), 4)
    measurements["log_prob_speedup"] = round(
        measurements["log_prob_ms_tensorflow"] / measurements["log_prob_ms_numpy"], 2)
    low, high = ensemble.lower[estimate], ensemble.upper[estimate]
    centre = np.median(pool, axis=0)
    sampler_log_probs = {"free": lambda theta: np.zeros(len(theta)), **log_probs}
    for label, log_prob in sampler_log_probs.items():
        result = sample_posterior(log_prob, centre, low, high, estimated, walkers=walkers,
                                  steps=args.steps, burn_in=0, thin=1, seed=1,
                                  start_draws=pool, moves=posterior["moves"])  # fmt: skip
        measurements[f"sampler_s_per_1000_steps_{label}"] = round(
            1000.0 * result.seconds / args.steps, 3)
    default_steps = int(posterior["steps"])
    measurements["default_steps"] = default_steps
    measurements["sampler_s_default_steps_numpy"] = round(
        measurements["sampler_s_per_1000_steps_numpy"] * default_steps / 1000.0, 1)
    record("bench_posterior", measurements)


if __name__ == "__main__":
    main()
