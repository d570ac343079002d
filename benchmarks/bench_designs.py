"""Runs against accuracy on Model 2 (``pah``, post-shunt): which design buys the NN most per 0D run.

Issue 20, item 4. One independent test set: ``--test-runs`` (2,048) scrambled-Sobol' runs
of a seed of their own, their training-pool rows only (converged and physiological by the
study's filter). For each of ``--seeds`` replicates and each size ``n`` of ``--sizes``
(default 250, 500, 1,000, 2,000), the study's NN (``nn``, its default settings, 1 thread)
is trained on the pool rows of ``n`` 0D runs of three schemes:

- ``saltelli``: ``n`` seeded random runs of the default study's Saltelli design (N = 1,024,
  second order, the study's design seed; 22,528 runs): what the study trains on today,
  random rows of that design. Only the rows some replicate draws are simulated (a run's
  result does not depend on the others of its batch);
- ``sobol``: ``point_set_design(space, "sobol", n, seed)``, one seed per replicate, also at
  twice the largest size (4,000) for the target. A scrambled Sobol' sample's first ``n``
  points are that sample at ``n`` bit for bit (checked), so one design of the largest size
  is simulated per replicate;
- ``adaptive``: one adaptive design per replicate (:mod:`metacirc.adaptive`), run here wave
  by wave with :func:`~metacirc.adaptive.propose_wave` (``--initial`` 250 runs, ``--batch``
  250, budget the largest size, 4,096 candidates, ``train_on: physiological``) and
  :func:`~metacirc.simulation.simulate_design`; the size-``n`` model trains on its first
  ``n`` runs in wave order.

Every scheme spends ``n`` 0D runs (failed and unphysiological ones count); each trains on
the pool rows among them. Metrics on the test set (:func:`metrics_table`): the lowest Q²
over the scalar outputs that vary, and the worst 99th-percentile relative error over the
outputs that neither cross zero nor stay constant; per (scheme, n) the median and min/max
over the replicates. Target (issue 20): the adaptive design at 2,000 runs at least matches
scrambled Sobol' at 4,000, median of three replicates, on both metrics.

The comparison itself is :func:`metacirc.design_efficiency.design_efficiency`, the same code
as the workflow's ``design_efficiency`` stage; this script gives it Model 2, its own test set
and the bench's seeds (``derive_seed(seed, "bench_designs", ...)``).

Beside the curves the adaptive design's waves are recorded, to say why it falls short where
it does: per wave the share of its runs that land in the pool, the share near a face of the
box, the distance to the nearest earlier run, and its GP emulator's own estimated and
measured (test set) 99th-percentile relative error.

Writes ``benchmarks/results/bench_designs.{json,csv,png}``. Run as
``python benchmarks/bench_designs.py [--seeds 3] [--sizes 250 500 1000 2000]``; a small
check: ``--seeds 1 --sizes 250 500``. ``--save-runs DIR`` also writes every simulated table
(parquet) for a later look.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import yaml

sys.path.insert(0, str(Path(__file__).resolve().parent))
from metacirc.adaptive import pool_flags
from metacirc.design_efficiency import EfficiencySettings, design_efficiency, plot_efficiency
from metacirc.sampling import point_set_design, saltelli_design
from metacirc.simulation import simulate_design
from metacirc.study.entries import build_model, model_settings
from metacirc.study.schema import validate_config
from metacirc.study.seeds import derive_seed
from metacirc.surrogates.threads import limit_threads
from record import RESULTS_DIR, record

REPO = Path(__file__).resolve().parents[1]
NAME = "bench_designs"
ENTRY = "pah"
BATCH_SIZE = 2048  # samples simulated together (the results do not depend on it)
NEAR_FACE = 0.05  # a run is near a face when a unit coordinate is within this of 0 or 1


class Study:
    """An entry of the default study (Model 2, ``pah``, unless told) as the study builds
    it: model, filtered space, seeds."""

    def __init__(self, entry: str = ENTRY) -> None:
        with open(REPO / "config" / "config.yaml", encoding="utf-8") as handle:
            self.config = validate_config(yaml.safe_load(handle))
        self.settings = model_settings(self.config, entry)
        self.model = build_model(self.settings)
        self.space = self.model.space.with_ranges(self.settings.filter_ranges)
        self.inputs = [p.name for p in self.space.sampled_inputs]
        self.train_on = self.config["filter"]["train_on"]

    def seed(self, *labels: object) -> int:
        return derive_seed(self.config["seed"], NAME, *map(str, labels))

    def simulate(self, design: pd.DataFrame) -> pd.DataFrame:
        return simulate_design(self.model, design, BATCH_SIZE)

    def in_pool(self, table: pd.DataFrame) -> np.ndarray:
        return pool_flags(table, self.space, self.train_on)

    def unit(self, table: pd.DataFrame) -> np.ndarray:
        bounds = np.asarray(self.space.salib_problem()["bounds"], dtype=float)
        return (table[self.inputs].to_numpy(float) - bounds[:, 0]) / (bounds[:, 1] - bounds[:, 0])


def wave_diagnostics(study: Study, runs: pd.DataFrame, waves: pd.DataFrame,
                     reference: pd.DataFrame) -> list[dict]:
    """Where each wave's runs went: pool share, share near a face, distance to the nearest
    earlier run (unit box), beside the GP's summary row; ``reference`` (a Sobol' design of
    the same size) gives the same numbers for space-filling runs."""
    unit, pool = study.unit(runs), study.in_pool(runs)
    rows = []
    for wave, summary in waves.iterrows():
        mask = (runs["wave"] == wave).to_numpy()
        if not mask.any():
            continue
        earlier = unit[(runs["wave"] < wave).to_numpy()]
        mine = unit[mask]
        near = np.nan
        if len(earlier):
            near = float(np.median(np.sqrt(((mine[:, None] - earlier[None]) ** 2).sum(2)).min(1)))
        rows.append({
            "wave": int(wave),
            "runs": int(mask.sum()),
            "pool_share": round(float(pool[mask].mean()), 4),
            "near_face_share": round(float(((mine < NEAR_FACE) | (mine > 1 - NEAR_FACE))
                                           .any(axis=1).mean()), 4),
            "median_distance_to_earlier_runs": None if np.isnan(near) else round(near, 4),
            **{k: summary[k] for k in ("pool_runs", "emulator_runs", "estimated_p99_rel_error",
                                      "test_p99_rel_error", "worst_output",
                                      "mean_success_probability", "seconds")},
        })
    ref_unit = study.unit(reference)
    rows.append({
        "wave": "sobol reference (same size)",
        "runs": len(reference),
        "pool_share": round(float(study.in_pool(reference).mean()), 4),
        "near_face_share": round(float(((ref_unit < NEAR_FACE) | (ref_unit > 1 - NEAR_FACE))
                                       .any(axis=1).mean()), 4),
    })
    return rows


def input_placement(study: Study, table: pd.DataFrame) -> dict[str, float]:
    """Per input, the mean of 2|u − 0.5| over the runs (uniform: 0.5; at the faces: 1)."""
    unit = study.unit(table)
    return {name: round(float(v), 4) for name, v in
            zip(study.inputs, (2 * np.abs(unit - 0.5)).mean(axis=0), strict=True)}


def plain(value):
    """``value`` with numpy scalars as Python numbers and NaN as None (JSON has no NaN)."""
    if isinstance(value, dict):
        return {str(k): plain(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [plain(v) for v in value]
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and not np.isfinite(value):
        return None
    return value


def verdict(table: pd.DataFrame, adaptive_runs: int, sobol_runs: int) -> dict:
    """Adaptive at ``adaptive_runs`` against Sobol' at ``sobol_runs``, medians."""
    def row(scheme: str, runs: int):
        found = table[(table["scheme"] == scheme) & (table["runs"] == runs)]
        return None if found.empty else found.iloc[0]

    adaptive, sobol = row("adaptive", adaptive_runs), row("sobol", sobol_runs)
    if adaptive is None or sobol is None:
        return {"checked": False, "why": f"no adaptive row at {adaptive_runs} runs or no sobol "
                                         f"row at {sobol_runs}"}
    q2_met = bool(adaptive["lowest_q2_median"] >= sobol["lowest_q2_median"])
    p99_met = bool(adaptive["worst_p99_median"] <= sobol["worst_p99_median"])
    return {
        "checked": True,
        "target": f"adaptive at {adaptive_runs} runs at least matches scrambled Sobol' at "
                  f"{sobol_runs} (median of {int(adaptive['seeds'])} seeds)",
        "adaptive_lowest_q2_median": adaptive["lowest_q2_median"],
        "sobol_lowest_q2_median": sobol["lowest_q2_median"],
        "adaptive_worst_p99_median": adaptive["worst_p99_median"],
        "sobol_worst_p99_median": sobol["worst_p99_median"],
        "lowest_q2_met": q2_met,
        "worst_p99_met": p99_met,
        "met": q2_met and p99_met,
    }


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    parser.add_argument("--seeds", type=int, default=3, help="replicates (default 3)")
    parser.add_argument("--sizes", type=int, nargs="+", default=[250, 500, 1000, 2000],
                        help="0D runs per design (sobol also at twice the largest)")
    parser.add_argument("--test-runs", type=int, default=2048)
    parser.add_argument("--initial", type=int, default=250, help="adaptive wave 0 runs")
    parser.add_argument("--batch", type=int, default=250, help="adaptive runs per wave")
    parser.add_argument("--candidates", type=int, default=4096)
    parser.add_argument("--save-runs", type=Path, default=None,
                        help="also write every simulated table (parquet) to this folder")
    args = parser.parse_args(argv)
    sizes = sorted(set(args.sizes))
    largest = sizes[-1]
    settings = EfficiencySettings(sizes=tuple(sizes), seeds=args.seeds,
                                  sobol_sizes=(2 * largest,), initial=args.initial,
                                  batch=args.batch, candidates=args.candidates)

    os.environ.setdefault("TF_CPP_MIN_LOG_LEVEL", "2")
    limit_threads(1)  # BLAS: two threads on a shared machine make the GP fits ~5x slower
    from metacirc.surrogates.tensorflow_setup import configure_tensorflow

    configure_tensorflow(1)
    started = time.perf_counter()
    study = Study()
    if args.save_runs:
        args.save_runs.mkdir(parents=True, exist_ok=True)

    def save(label: str, table: pd.DataFrame) -> None:
        if args.save_runs:
            table.to_parquet(args.save_runs / f"{label}.parquet")

    # 1. the independent test set
    start = time.perf_counter()
    test_runs = study.simulate(point_set_design(study.space, "sobol", args.test_runs,
                                                study.seed("test")))
    save("test", test_runs)
    test = test_runs.loc[study.in_pool(test_runs)].reset_index(drop=True)
    test_seconds = round(time.perf_counter() - start, 1)
    print(f"test set: {len(test)} pool rows of {len(test_runs)} runs", flush=True)

    # 2. the comparison: Saltelli rows of the study's design, Sobol', adaptive
    saltelli = saltelli_design(study.space, study.settings.base_samples,
                               study.settings.second_order, study.settings.sampling_seed)
    result = design_efficiency(study.space, study.simulate, test, settings,
                               study.config["seed"], labels=(NAME,), saltelli=saltelli,
                               train_on=study.train_on, threads=1,
                               log=lambda line: print(line, flush=True))
    for (scheme, k), table in result.runs.items():
        save("saltelli_drawn" if scheme == "saltelli" else f"{scheme}_{k}", table)

    waves_out, placement = {}, {}
    for k, waves in result.waves.items():
        runs, sobol = result.runs[("adaptive", k)], result.runs[("sobol", k)]
        waves_out[str(k)] = wave_diagnostics(study, runs, waves, sobol.iloc[:len(runs)])
        placement[str(k)] = {"adaptive": input_placement(study, runs),
                             "sobol": input_placement(study, sobol.iloc[:len(runs)])}
    seconds = {"test_set_simulation": test_seconds, **result.seconds,
               "total": round(time.perf_counter() - started, 1)}

    table = result.table
    table.to_csv(RESULTS_DIR / f"{NAME}.csv", index=False)
    plot_efficiency(table, RESULTS_DIR / f"{NAME}.png",
                    "Model 2 (pah, post): the study's NN against the 0D runs of its design")
    print(table.to_string(), flush=True)
    record(NAME, plain({
        "model": ENTRY,
        "variant": study.settings.variant,
        "method": settings.method,
        "threads": 1,
        "seeds": args.seeds,
        "sizes": sizes,
        "sobol_sizes": list(settings.all_sobol_sizes),
        "test_set": {"scheme": "sobol", "runs": len(test_runs), "pool_rows": len(test)},
        "saltelli_design": {"base_samples": study.settings.base_samples,
                            "second_order": study.settings.second_order,
                            "runs": len(saltelli),
                            "rows_simulated": len(result.runs[("saltelli", -1)])},
        "adaptive_settings": {"initial": args.initial, "batch": args.batch,
                              "budget": largest, "candidates": args.candidates,
                              "train_on": study.train_on},
        "verdict": verdict(table, largest, 2 * largest),
        "table": json.loads(table.to_json(orient="records")),
        "per_seed": result.per_seed.to_dict(orient="records"),
        "adaptive_waves": waves_out,
        "input_placement_2|u-0.5|": placement,
        "zero_d_runs_simulated": result.simulated_runs + len(test_runs),
        "seconds": seconds,
    }))


if __name__ == "__main__":
    main()
