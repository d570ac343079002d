"""Benchmark: the PCE's LARS selection, OpenTURNS' (old) against the package's NumPy LARS (new).

On the default study's data (``make run`` first, or ``--results`` naming another study's
``results/``), for Model 1 (liver), Model 2 (pah) and Model 3 (perfusion) at n = 100, 200
and 500 rows (the first n of the study's training split, where the PCE selects terms by
LARS), fits the PCE of the scalar outputs the sweep fits (``sweep_targets``) with the
study's default settings and one thread, twice in one process, interleaved:

- ``old``: the candidate scoring of ``metacirc/surrogates/pce.py`` at commit ``OLD_COMMIT``
  (OpenTURNS' ``LeastSquaresMetaModelSelection`` with ``LARS`` and ``CorrectedLeaveOneOut``,
  once per output and candidate basis), loaded from git into a temporary module and put in
  place of :func:`metacirc.surrogates.pce._lars_candidates` for that fit;
- ``new``: the package's :func:`metacirc.surrogates.pce._lars_candidates` (its own LARS
  path with the LOO error updated one term at a time).

Everything else of the fit (candidate search, least squares, truncation, the OpenTURNS
results for Sobol') is the package's in both. Recorded per model and n: the fit's CPU
seconds (``time.process_time``, which other jobs on the same cores disturb less than the
wall time) old and new, their ratio, the lowest test Q² and the worst 99th-percentile
relative test error over the outputs (test split of the study), and how many outputs
ended with the same terms (same multi-indices after truncation) and the same winning
candidate (q, degree), the largest relative difference of the recorded LOO errors, and
whether the test predictions are bit-identical. The q-enumerations are built before
timing, for both.

Run as ``PYTHONPATH=workflow python benchmarks/bench_pce_lars.py [--results DIR]
[--config FILE] [--sizes 100 200 500] [--models liver pah perfusion]``.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import time
import types
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import yaml

sys.path.insert(0, str(Path(__file__).resolve().parent))
from metacirc.analysis.metrics import output_metrics
from metacirc.stages.fit_surrogates import sweep_targets
from metacirc.study.entries import build_model, model_settings
from metacirc.study.schema import validate_config
from metacirc.surrogates import pce
from metacirc.surrogates.registry import build_surrogate, method_settings
from metacirc.surrogates.threads import limit_threads
from record import record

REPO = Path(__file__).resolve().parents[1]
#: the last commit whose PCE ran OpenTURNS' LARS
OLD_COMMIT = "f3209b5490c7faf50a0a93c8235466219060b9da"
MODULE_PATH = "workflow/metacirc/surrogates/pce.py"


def old_pce_module(commit: str = OLD_COMMIT) -> types.ModuleType:
    """``metacirc/surrogates/pce.py`` at ``commit``, imported as a module of its own.

    Its enumeration helpers are replaced by the package's, so that both share one cache of
    the (slowly built) hyperbolic enumerations and the timings compare the selection only.
    """
    source = subprocess.run(["git", "show", f"{commit}:{MODULE_PATH}"], cwd=REPO, check=True,
                            capture_output=True, text=True).stdout  # fmt: skip
    module = types.ModuleType("metacirc_pce_old")
    sys.modules[module.__name__] = module  # dataclasses look their module up there
    exec(compile(source, f"{commit[:10]}:{MODULE_PATH}", "exec"), module.__dict__)
    module._enumeration = pce._enumeration
    module._multi_indices = pce._multi_indices
    return module


#: exit status of a benchmark that cannot run here (run_all.py reports it, not as a failure)
SKIPPED = 77


def study_data(results: Path, entry: str) -> tuple[pd.DataFrame, pd.DataFrame]:
    """The study's training and test splits of ``entry``."""
    split = results / entry / "split"
    if not (split / "train.parquet").exists():
        print(f"skipped: {split}/train.parquet is missing: run `make run` first (or pass "
              "--results)", file=sys.stderr)
        raise SystemExit(SKIPPED)
    return pd.read_parquet(split / "train.parquet"), pd.read_parquet(split / "test.parquet")


def warm_enumerations(d: int) -> None:
    """Build the q-enumerations of every candidate basis of the default settings."""
    settings = method_settings("pce", {})
    for q in np.atleast_1d(settings["q_values"]):
        _, sizes = pce._candidate_sizes(d, float(q), int(settings["max_degree"]),
                                        int(settings["max_basis_size"]))  # fmt: skip
        if sizes:
            pce._multi_indices(d, float(q), sizes[-1])


def fit(inputs: list, outputs: list[str], rows: pd.DataFrame, candidates: Any) -> tuple[Any, float]:
    """A PCE fitted on ``rows`` with ``candidates`` as its LARS scoring; its CPU seconds."""
    original = pce._lars_candidates
    pce._lars_candidates = candidates
    try:
        surrogate = build_surrogate("pce", inputs, outputs, {}, seed=0, threads=1)
        start = time.process_time()
        surrogate.fit(rows[[p.name for p in inputs]], rows[outputs])
        seconds = time.process_time() - start
    finally:
        pce._lars_candidates = original
    return surrogate, seconds


def accuracy(surrogate: Any, test: pd.DataFrame, outputs: list[str]) -> tuple[float, float]:
    """Lowest test Q² and worst test p99 relative error over ``outputs``."""
    predicted = surrogate.predict(test[[p.name for p in surrogate.inputs]])
    metrics = [output_metrics(test[o].to_numpy(), predicted[o].to_numpy(), np.arange(len(test)))
               for o in outputs]  # fmt: skip
    return (float(np.nanmin([m["q2"] for m in metrics])),
            float(np.nanmax([m["p99_rel_error"] for m in metrics])))  # fmt: skip


def same_terms(a: Any, b: Any) -> tuple[int, int, list[str]]:
    """Outputs with the same final terms, with the same winning (q, degree), names of others."""
    terms = candidate = 0
    different = []
    for name, x, y in zip(a.output_names, a._expansions, b._expansions, strict=True):
        equal = x.terms.shape == y.terms.shape and np.array_equal(x.terms, y.terms)
        terms += equal
        candidate += (x.q, x.degree, x.strategy) == (y.q, y.degree, y.strategy)
        if not equal:
            different.append(name)
    return terms, candidate, different


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--results", type=Path, default=REPO / "results")
    parser.add_argument(
        "--config",
        type=Path,
        default=None,
        help="the study's config.yaml (default: next to --results)",
    )
    parser.add_argument("--sizes", type=int, nargs="+", default=[100, 200, 500])
    parser.add_argument("--models", nargs="+", default=["liver", "pah", "perfusion"])
    parser.add_argument("--old-commit", default=OLD_COMMIT)
    args = parser.parse_args()
    config_path = args.config or args.results.parent / "config" / "config.yaml"
    config = validate_config(yaml.safe_load(config_path.read_text()))
    limit_threads(1)
    old = old_pce_module(args.old_commit)
    measurements: dict[str, Any] = {"old_commit": args.old_commit, "threads": 1}
    totals = {"old": 0.0, "new": 0.0}
    for entry in args.models:
        space = build_model(model_settings(config, entry)).space
        targets = sweep_targets(space, "pce")
        if targets is None:
            continue
        outputs = list(targets.columns)
        inputs = list(space.sampled_inputs)
        train, test = study_data(args.results, entry)
        warm_enumerations(len(inputs))
        for n in args.sizes:
            rows = train.iloc[:n]
            new_fit, new_s = fit(inputs, outputs, rows, pce._lars_candidates)
            old_fit, old_s = fit(inputs, outputs, rows, old._lars_candidates)
            totals["old"] += old_s
            totals["new"] += new_s
            x_test = test[[p.name for p in inputs]]
            identical = bool(np.array_equal(old_fit.predict(x_test).to_numpy(),
                                            new_fit.predict(x_test).to_numpy()))  # fmt: skip
            old_q2, old_p99 = accuracy(old_fit, test, outputs)
            new_q2, new_p99 = accuracy(new_fit, test, outputs)
            terms, candidate, different = same_terms(old_fit, new_fit)
            loo = max(abs(new_fit.info["outputs"][o]["loo_error"]
                          - old_fit.info["outputs"][o]["loo_error"])
                      / max(old_fit.info["outputs"][o]["loo_error"], 1e-300)
                      for o in outputs)  # fmt: skip
            key = f"{entry}_n{n}"
            measurements[key] = {
                "outputs": len(outputs),
                "inputs": len(inputs),
                "fit_cpu_s_old": round(old_s, 3),
                "fit_cpu_s_new": round(new_s, 3),
                "speedup": round(old_s / new_s, 1) if new_s > 0 else None,
                "min_q2_old": old_q2,
                "min_q2_new": new_q2,
                "worst_p99_rel_error_old": old_p99,
                "worst_p99_rel_error_new": new_p99,
                "outputs_same_terms": terms,
                "outputs_same_candidate": candidate,
                "outputs_other_terms": different,
                "max_relative_loo_difference": loo,
                "test_predictions_identical": identical,
            }
            print(key, measurements[key], flush=True)
    measurements["fit_cpu_s_old_total"] = round(totals["old"], 2)
    measurements["fit_cpu_s_new_total"] = round(totals["new"], 2)
    record("bench_pce_lars", measurements)


if __name__ == "__main__":
    main()
