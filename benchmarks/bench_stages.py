"""Benchmark: the GP sweep's fits, scikit-learn's likelihood gradient against the package's.

For every entry of a finished study that fitted ``gp`` (default study: ``liver``, ``pah``,
``perfusion``), on that study's own training and test tables
(``results/<entry>/split/{train,test}.parquet``) and at every size its sweep fitted (up to
``max_train``), the GP is fitted twice in this one process, the two alternating, with one
thread:

- ``old``: :class:`~metacirc.surrogates.gp.GaussianProcessSurrogate` with scikit-learn's
  ``GaussianProcessRegressor`` (its generic gradient: the ``(n, n, d + 2)`` kernel
  derivatives contracted with an ``(n, n, outputs)`` array), what the study ran before;
- ``new``: the same surrogate with :class:`~metacirc.surrogates.gp.SharedKernelRegressor`
  (the gradient of :func:`~metacirc.surrogates.gp.lml_and_gradient`).

Recorded per entry and size: the CPU seconds of each fit (``time.process_time``), their
ratio, the optimiser's evaluations, the fitted log-marginal likelihoods, the largest
difference of the fitted log-hyperparameters, and on the test set the lowest Q² and the
worst p99 relative error of each (:func:`metacirc.analysis.metrics.metrics_table`) and
the largest relative difference of the two predictions. ``old_matches_study`` says whether
the ``old`` fit predicts the study's saved ``test_predictions.parquet`` bit for bit (the
old path is then the code the study ran).

Second part (``--part sobol``, results in ``bench_stages_sobol.json``): the Sobol' stages'
estimators on the same study's files, the code of ``--against`` (a git revision, default
58121c0, before this change; its ``analysis/sobol.py`` and ``saltelli_estimators.py`` are
loaded from git) against the package's, in one process, alternating:
the 0D indices of every entry (``sobol_from_design`` on its design and simulations, every
scalar output and, for a signal, every sample: the second-order estimates of a
second-order design are no longer computed, as nothing reads them), and the ensemble's
indices of each entry with an ``nn_ensemble`` (``ensemble_sobol``: the Saltelli design
sampled once for all members instead of once per member). Recorded: CPU seconds of each,
their ratio, and whether the two tables are equal bit for bit (``identical``).

Run as ``python benchmarks/bench_stages.py [--study DIR] [--entries liver pah]
[--part gp|sobol] [--against REV]`` (``DIR``: the root of a finished study, default the
repository's).
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import yaml
from sklearn.gaussian_process import GaussianProcessRegressor

sys.path.insert(0, str(Path(__file__).resolve().parent))
from metacirc.analysis.metrics import metrics_table
from metacirc.io import read_table
from metacirc.stages.fit_surrogates import sweep_targets
from metacirc.study.entries import model_settings, model_space
from metacirc.study.schema import validate_config
from metacirc.study.seeds import derive_seed
from metacirc.surrogates.gp import GaussianProcessSurrogate
from metacirc.surrogates.registry import method_settings
from metacirc.surrogates.threads import limit_threads
from record import record

ROOT = Path(__file__).resolve().parent.parent
#: exit status of a benchmark that needs what is not here (a finished study)
SKIPPED = 77


class ScikitLearnGradientGP(GaussianProcessSurrogate):
    """The GP surrogate as the study fitted it before: scikit-learn's own regressor."""

    regressor_class = GaussianProcessRegressor


def _fit(cls: type[GaussianProcessSurrogate], space: Any, columns: list[str], rows: pd.DataFrame,
         overrides: dict[str, Any], seed: int) -> tuple[GaussianProcessSurrogate, float, int]:
    """A fitted surrogate of ``cls``, its CPU seconds and the likelihood evaluations."""
    inputs = list(space.sampled_inputs)
    surrogate = cls(inputs, columns, settings=method_settings("gp", overrides), seed=seed,
                    threads=1)
    names = [p.name for p in inputs]
    calls = 0
    original = cls.regressor_class.log_marginal_likelihood

    def counted(self, *args, **kwargs):
        nonlocal calls
        calls += 1
        return original(self, *args, **kwargs)

    cls.regressor_class.log_marginal_likelihood = counted
    try:
        start = time.process_time()
        surrogate.fit(rows[names], rows[columns])
        seconds = time.process_time() - start
    finally:
        cls.regressor_class.log_marginal_likelihood = original
    return surrogate, seconds, calls


def _accuracy(space: Any, test: pd.DataFrame, predicted: pd.DataFrame) -> dict[str, float]:
    table = metrics_table(test, predicted, test["sample_id"].to_numpy())
    return {"lowest_q2": float(table["q2"].min()),
            "worst_p99_rel_error": float(table["p99_rel_error"].max())}


def bench_entry(study: Path, config: dict[str, Any], entry: str) -> dict[str, Any] | None:
    """Old against new GP fits at every size the study's ``gp`` sweep fitted on ``entry``."""
    folder = study / "results" / entry / "surrogates" / "gp"
    if not folder.is_dir():
        return None
    space = model_space(model_settings(config, entry))
    targets = sweep_targets(space, "gp")
    overrides = config["surrogates"]["settings"].get("gp", {})
    train = read_table(study / "results" / entry / "split" / "train.parquet")
    test = read_table(study / "results" / entry / "split" / "test.parquet")
    names = [p.name for p in space.sampled_inputs]
    sizes = sorted(int(p.name) for p in folder.iterdir() if p.name.isdigit())
    rows = []
    for n in sizes:
        seed = derive_seed(config["seed"], "surrogate", entry, "gp", str(n))
        fits = {}
        # alternate the order by size so that neither path always runs first
        order = ("old", "new") if n % 2 == 0 else ("new", "old")
        for path in order:
            cls = ScikitLearnGradientGP if path == "old" else GaussianProcessSurrogate
            fits[path] = _fit(cls, space, targets.columns, train.iloc[:n], overrides, seed)
        (old, old_s, old_calls), (new, new_s, new_calls) = fits["old"], fits["new"]
        predicted = {k: f[0].predict(test[names]) for k, f in fits.items()}
        saved = read_table(folder / str(n) / "test_predictions.parquet")
        relative = np.abs(predicted["new"].to_numpy() - predicted["old"].to_numpy()) / np.maximum(
            np.abs(predicted["old"].to_numpy()), 1e-300)
        row = {
            "n_train": n,
            "old_cpu_s": round(old_s, 3), "new_cpu_s": round(new_s, 3),
            "speedup": round(old_s / new_s, 2),
            "old_evaluations": old_calls, "new_evaluations": new_calls,
            "old_log_marginal_likelihood": old.info["log_marginal_likelihood"],
            "new_log_marginal_likelihood": new.info["log_marginal_likelihood"],
            "max_abs_log_hyperparameter_difference": float(np.max(np.abs(
                old.regressor.kernel_.theta - new.regressor.kernel_.theta))),
            "max_rel_prediction_difference": float(relative.max()),
            "old_matches_study": bool(np.array_equal(
                saved[targets.columns].to_numpy(), predicted["old"][targets.columns].to_numpy())),
            **{f"old_{k}": v for k, v in _accuracy(space, test, predicted["old"]).items()},
            **{f"new_{k}": v for k, v in _accuracy(space, test, predicted["new"]).items()},
        }
        print(entry, row, flush=True)
        rows.append(row)
    old_total = sum(r["old_cpu_s"] for r in rows)
    new_total = sum(r["new_cpu_s"] for r in rows)
    return {"sizes": rows, "old_sweep_cpu_s": round(old_total, 2),
            "new_sweep_cpu_s": round(new_total, 2),
            "sweep_speedup": round(old_total / new_total, 2) if new_total else None}


def _old_sobol(revision: str, folder: Path):  # -> module
    """``metacirc.analysis.sobol`` of ``revision`` (with its own estimators), from git."""
    import importlib.util

    for name in ("sobol", "saltelli_estimators"):
        text = subprocess.run(["git", "-C", str(ROOT), "show",
                               f"{revision}:workflow/metacirc/analysis/{name}.py"],
                              check=True, capture_output=True, text=True).stdout
        text = text.replace("from metacirc.analysis.saltelli_estimators import",
                            "from old_saltelli_estimators import")
        (folder / f"old_{name}.py").write_text(text)
    sys.path.insert(0, str(folder))
    spec = importlib.util.spec_from_file_location("old_sobol", folder / "old_sobol.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _timed(function, *args, **kwargs):
    start = time.process_time()
    value = function(*args, **kwargs)
    return value, time.process_time() - start


def _same(a: pd.DataFrame, b: pd.DataFrame) -> bool:
    try:
        pd.testing.assert_frame_equal(a, b, check_exact=True)
    except AssertionError:
        return False
    return True


def bench_sobol(study: Path, config: dict[str, Any], entries: list[str],
                revision: str) -> dict[str, Any]:
    """Old against new 0D and ensemble Sobol' estimators on the study's files."""
    from metacirc.analysis import sobol as new
    from metacirc.surrogates.saved import load_largest

    with tempfile.TemporaryDirectory() as folder:
        old = _old_sobol(revision, Path(folder))
        results: dict[str, Any] = {}
        for entry in entries:
            base = study / "results" / entry
            if not (base / "design.parquet").exists():
                continue
            settings = model_settings(config, entry)
            space = model_space(settings)
            problem = space.salib_problem()
            design = read_table(base / "design.parquet")
            simulations = read_table(base / "simulations.parquet")
            row: dict[str, Any] = {}
            seed = derive_seed(config["seed"], "sensitivity", entry)  # the stage's seed
            groups = {"scalars": [o.name for o in space.scalar_outputs]}
            groups.update({o.name: list(o.columns) for o in space.outputs if o.size > 1})
            for label, columns in groups.items():
                args = (design, simulations, problem, columns, settings.second_order, seed)
                order = (old, new) if len(row) % 2 == 0 else (new, old)
                runs = {module: _timed(module.sobol_from_design, *args) for module in order}
                (old_table, _), old_s = runs[old]
                (new_table, _), new_s = runs[new]
                row[f"zero_d_{label}"] = {"old_cpu_s": round(old_s, 3),
                                          "new_cpu_s": round(new_s, 3),
                                          "speedup": round(old_s / new_s, 2),
                                          "identical": _same(old_table, new_table)}
                saved = base / "sensitivity" / "sobol.csv"
                if label == "scalars" and saved.exists():  # the stage's file, 0D rows
                    lines = [t for t in saved.read_text().splitlines() if t.startswith("0d,")]
                    mine = new_table.assign(source="0d")[["source", *new_table.columns]]
                    text = mine.to_csv(index=False, float_format="%.10g").splitlines()[1:]
                    row[f"zero_d_{label}"]["same_as_study_file"] = text == lines
            ensemble = base / "surrogates" / "nn_ensemble"
            if ensemble.is_dir():
                members = load_largest(ensemble, 1).members
                names = list(problem["names"])

                def member(m, names=names):
                    return lambda v: m.predict(pd.DataFrame(v, columns=names)).to_numpy()

                functions = [member(m) for m in members]
                lower = np.array([low for low, _ in problem["bounds"]], dtype=float)
                for function in functions:  # first calls (Keras' setup) outside the timing
                    function(lower[None, :])
                options = config["sensitivity"]
                args = (functions, problem, options["nn_base_samples"], seed)
                kwargs = {"output_names": groups["scalars"], "conf_level": options["conf_level"],
                          "num_resamples": options["bootstrap_resamples"]}
                order = (old, new) if len(results) % 2 == 0 else (new, old)
                runs = {module: _timed(module.ensemble_sobol, *args, **kwargs)
                        for module in order}
                (old_table, old_s), (new_table, new_s) = runs[old], runs[new]
                row["ensemble_sobol"] = {"members": len(members), "old_cpu_s": round(old_s, 3),
                                         "new_cpu_s": round(new_s, 3),
                                         "speedup": round(old_s / new_s, 2),
                                         "identical": _same(old_table, new_table)}
            print(entry, row, flush=True)
            results[entry] = row
    return results


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--study", type=Path, default=ROOT)
    parser.add_argument("--entries", nargs="*", default=None)
    parser.add_argument("--part", choices=("gp", "sobol"), default="gp")
    parser.add_argument("--against", default="58121c0")
    args = parser.parse_args()
    config_file = args.study / "config" / "config.yaml"
    if not config_file.exists():
        print(f"bench_stages: no study config at {config_file}", file=sys.stderr)
        return SKIPPED
    config = validate_config(yaml.safe_load(config_file.read_text()))
    entries = args.entries or list(config["models"])
    limit_threads(1)
    if args.part == "sobol":
        found = bench_sobol(args.study, config, entries, args.against)
        if not found:
            print(f"bench_stages: no design under {args.study}/results", file=sys.stderr)
            return SKIPPED
        record("bench_stages_sobol", {"threads": 1, "study": str(args.study),
                                      "against": args.against, "entries": found})
        return 0
    results = {e: r for e in entries if (r := bench_entry(args.study, config, e)) is not None}
    if not results:
        print(f"bench_stages: no gp sweep under {args.study}/results (run the study first)",
              file=sys.stderr)
        return SKIPPED
    old = sum(r["old_sweep_cpu_s"] for r in results.values())
    new = sum(r["new_sweep_cpu_s"] for r in results.values())
    record("bench_stages", {
        "threads": 1, "study": str(args.study), "gp": results,
        "gp_old_cpu_s": round(old, 2), "gp_new_cpu_s": round(new, 2),
        "gp_speedup": round(old / new, 2),
    })
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
