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
from metacirc.adaptive import AdaptiveSettings, assemble_waves, propose_wave
from metacirc.analysis.metrics import metrics_table
from metacirc.filtering import apply_filter
from metacirc.sampling import point_set_design, saltelli_design
from metacirc.simulation import simulate_design
from metacirc.splitting import split_pool
from metacirc.study.entries import build_model, model_settings
from metacirc.study.schema import validate_config
from metacirc.study.seeds import derive_seed
from metacirc.surrogates.registry import build_surrogate
from metacirc.surrogates.threads import limit_threads
from record import RESULTS_DIR, record

REPO = Path(__file__).resolve().parents[1]
NAME = "bench_designs"
ENTRY = "pah"
SCHEMES = ("saltelli", "sobol", "adaptive")
BATCH_SIZE = 2048  # samples simulated together (the results do not depend on it)
NEAR_FACE = 0.05  # a run is near a face when a unit coordinate is within this of 0 or 1


class Study:
    """Model 2 as the default study builds it: model, filtered space, seeds."""

    def __init__(self) -> None:
        with open(REPO / "config" / "config.yaml", encoding="utf-8") as handle:
            self.config = validate_config(yaml.safe_load(handle))
        self.settings = model_settings(self.config, ENTRY)
        self.model = build_model(self.settings)
        self.space = self.model.space.with_ranges(self.settings.filter_ranges)
        self.inputs = [p.name for p in self.space.sampled_inputs]
        self.outputs = [o.name for o in self.space.scalar_outputs]
        self.simulated_runs = 0
        self.simulation_seconds = 0.0

    def seed(self, *labels: object) -> int:
        return derive_seed(self.config["seed"], NAME, *map(str, labels))

    def simulate(self, design: pd.DataFrame) -> pd.DataFrame:
        start = time.perf_counter()
        table = simulate_design(self.model, design, BATCH_SIZE)
        self.simulation_seconds += time.perf_counter() - start
        self.simulated_runs += len(design)
        return table

    def in_pool(self, table: pd.DataFrame) -> np.ndarray:
        flagged, _ = apply_filter(table, self.space)
        return split_pool(flagged, self.settings_train_on)

    @property
    def settings_train_on(self) -> str:
        return self.config["filter"]["train_on"]

    def unit(self, table: pd.DataFrame) -> np.ndarray:
        bounds = np.asarray(self.space.salib_problem()["bounds"], dtype=float)
        return (table[self.inputs].to_numpy(float) - bounds[:, 0]) / (bounds[:, 1] - bounds[:, 0])


def scores(study: Study, runs: pd.DataFrame, test: pd.DataFrame, nn_seed: int) -> dict:
    """The NN trained on the pool rows of ``runs``, scored on ``test`` (pool rows)."""
    train = runs.loc[study.in_pool(runs)]
    surrogate = build_surrogate("nn", study.space.sampled_inputs, study.outputs, None,
                                seed=nn_seed, threads=1)
    surrogate.fit(train[study.inputs], train[study.outputs])
    predicted = surrogate.predict(test[study.inputs])
    table = metrics_table(test[study.outputs], predicted[study.outputs],
                          test["sample_id"].to_numpy()).set_index("output")
    varying = table.loc[~table["constant"].astype(bool)]
    relative = varying.loc[~varying["crosses_zero"].astype(bool)]
    return {
        "runs": len(runs),
        "pool": len(train),
        "lowest_q2": float(varying["q2"].min()),
        "lowest_q2_output": str(varying["q2"].idxmin()),
        "worst_p99": float(relative["p99_rel_error"].max()),
        "worst_p99_output": str(relative["p99_rel_error"].idxmax()),
        "fit_seconds": round(surrogate.fit_seconds, 2),
        "q2": {k: round(float(v), 6) for k, v in varying["q2"].items()},
        "p99": {k: round(float(v), 6) for k, v in relative["p99_rel_error"].items()},
    }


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


def adaptive_design(study: Study, replicate: int, budget: int, initial: int, batch: int,
                    candidates: int, test: pd.DataFrame) -> tuple[pd.DataFrame, pd.DataFrame,
                                                                  dict]:
    """One adaptive design run wave by wave in this process: its runs (wave order) and
    waves table, and the seconds its proposals and simulations took."""
    settings = AdaptiveSettings(initial=initial, batch=batch, budget=budget,
                                candidates=candidates)
    designs, simulated, summaries = [], [], []
    runs = pd.DataFrame({"sample_id": []})
    proposal_seconds = simulation_seconds = 0.0
    stopped = False
    for wave in range(settings.waves):
        start = time.perf_counter()
        design, summary = propose_wave(study.space, settings, wave, runs, stopped,
                                       study.seed("adaptive", replicate, wave),
                                       study.settings_train_on, test)
        proposal_seconds += time.perf_counter() - start
        stopped = bool(summary["stopped"])
        start = time.perf_counter()
        table = study.simulate(design) if len(design) else design.iloc[:0]
        simulation_seconds += time.perf_counter() - start
        designs.append(design)
        simulated.append(table)
        summaries.append(summary)
        _, runs, _ = assemble_waves(designs, simulated, summaries)
        print(f"adaptive replicate {replicate} wave {wave}: {len(runs)} runs, "
              f"GP test p99 {summary['test_p99_rel_error']}, {summary['seconds']} s",
              flush=True)
    _, runs, waves = assemble_waves(designs, simulated, summaries)
    return runs, waves, {"proposal": round(proposal_seconds, 1),
                         "simulation": round(simulation_seconds, 1)}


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


def summarise(rows: list[dict]) -> pd.DataFrame:
    frame = pd.DataFrame(rows)
    out = []
    for (scheme, n), group in frame.groupby(["scheme", "n"], sort=False):
        entry = {"scheme": scheme, "runs": int(n), "seeds": len(group)}
        for metric in ("lowest_q2", "worst_p99", "pool"):
            values = group[metric].to_numpy(float)
            entry.update({f"{metric}_median": float(np.median(values)),
                          f"{metric}_min": float(values.min()),
                          f"{metric}_max": float(values.max())})
        entry["lowest_q2_outputs"] = ",".join(sorted(set(group["lowest_q2_output"])))
        entry["worst_p99_outputs"] = ",".join(sorted(set(group["worst_p99_output"])))
        out.append(entry)
    order = {s: k for k, s in enumerate(SCHEMES)}
    return (pd.DataFrame(out).sort_values(["scheme", "runs"], key=lambda c: c.map(order)
                                          if c.name == "scheme" else c)
            .reset_index(drop=True))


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


def figure(table: pd.DataFrame, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import matplotlib.ticker

    fig, axes = plt.subplots(1, 2, figsize=(10, 4), constrained_layout=True)
    panels = [("lowest_q2", "1 − lowest Q² (test set)", lambda v: 1.0 - v),
              ("worst_p99", "worst p99 relative error (test set)", lambda v: v)]
    for axis, (metric, label, transform) in zip(axes, panels, strict=True):
        for scheme in SCHEMES:
            part = table[table["scheme"] == scheme]
            if part.empty:
                continue
            x = part["runs"].to_numpy()
            low, high = (transform(part[f"{metric}_{end}"].to_numpy()) for end in ("min", "max"))
            line, = axis.plot(x, transform(part[f"{metric}_median"].to_numpy()), "o-",
                              label=scheme)
            axis.fill_between(x, np.minimum(low, high), np.maximum(low, high),
                              color=line.get_color(), alpha=0.2)
        axis.set_xscale("log")
        axis.set_yscale("log")
        ticks = sorted(set(table["runs"]))
        axis.set_xticks(ticks, [f"{t:,}" for t in ticks])
        axis.xaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
        axis.set_xlabel("0D runs")
        axis.set_ylabel(label)
        axis.grid(True, which="both", alpha=0.3)
    axes[0].legend(title="design (median, min–max of seeds)")
    fig.suptitle("Model 2 (pah, post): the study's NN against the 0D runs of its design")
    fig.savefig(path, dpi=150)
    plt.close(fig)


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
    sobol_sizes = [*sizes, 2 * largest]

    os.environ.setdefault("TF_CPP_MIN_LOG_LEVEL", "2")
    limit_threads(1)  # BLAS: two threads on a shared machine make the GP fits ~5x slower
    from metacirc.surrogates.tensorflow_setup import configure_tensorflow

    configure_tensorflow(1)
    started = time.perf_counter()
    seconds: dict[str, float] = {}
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
    seconds["test_set_simulation"] = round(time.perf_counter() - start, 1)
    print(f"test set: {len(test)} pool rows of {len(test_runs)} runs", flush=True)

    replicates = list(range(args.seeds))
    rows: list[dict] = []
    fit_seconds = {scheme: 0.0 for scheme in SCHEMES}

    def fit(scheme: str, replicate: int, runs: pd.DataFrame) -> None:
        start = time.perf_counter()
        result = scores(study, runs, test, study.seed("nn", replicate))
        fit_seconds[scheme] += time.perf_counter() - start
        rows.append({"scheme": scheme, "seed": replicate, "n": len(runs), **result})
        print(f"{scheme} seed {replicate} n {len(runs)}: pool {result['pool']}, lowest Q² "
              f"{result['lowest_q2']:.6f} ({result['lowest_q2_output']}), worst p99 "
              f"{result['worst_p99']:.4%} ({result['worst_p99_output']}), "
              f"{result['fit_seconds']} s", flush=True)

    # 2a. random rows of the study's Saltelli design (only the drawn rows are simulated)
    start = time.perf_counter()
    saltelli = saltelli_design(study.space, study.settings.base_samples,
                               study.settings.second_order, study.settings.sampling_seed)
    orders = {k: np.random.default_rng(study.seed("saltelli", k)).permutation(len(saltelli))
              for k in replicates}
    drawn = np.unique(np.concatenate([orders[k][:largest] for k in replicates]))
    saltelli_runs = study.simulate(saltelli.iloc[drawn].reset_index(drop=True))
    saltelli_runs = saltelli_runs.set_index("sample_id", drop=False)
    save("saltelli_drawn", saltelli_runs)
    seconds["saltelli_simulation"] = round(time.perf_counter() - start, 1)
    print(f"saltelli: {len(drawn)} of {len(saltelli)} design rows drawn and simulated",
          flush=True)
    for k in replicates:
        for n in sizes:
            fit("saltelli", k, saltelli_runs.loc[saltelli["sample_id"].to_numpy()[orders[k][:n]]]
                .reset_index(drop=True))

    # 2b. scrambled Sobol', one sample per replicate, its prefixes
    start = time.perf_counter()
    sobol_runs = {}
    for k in replicates:
        seed = study.seed("sobol", k)
        design = point_set_design(study.space, "sobol", sobol_sizes[-1], seed)
        for n in sobol_sizes[:-1]:  # a prefix is the design of that size bit for bit
            prefix = point_set_design(study.space, "sobol", n, seed)
            if not prefix.equals(design.iloc[:n]):
                raise RuntimeError(f"the Sobol' design at {n} is no prefix of the larger one")
        sobol_runs[k] = study.simulate(design)
        save(f"sobol_{k}", sobol_runs[k])
    seconds["sobol_simulation"] = round(time.perf_counter() - start, 1)
    for k in replicates:
        for n in sobol_sizes:
            fit("sobol", k, sobol_runs[k].iloc[:n].reset_index(drop=True))

    # 2c. adaptive, wave by wave
    waves_out, placement, adaptive_seconds = {}, {}, {"proposal": 0.0, "simulation": 0.0}
    for k in replicates:
        runs, waves, spent = adaptive_design(study, k, largest, args.initial, args.batch,
                                             args.candidates, test)
        save(f"adaptive_{k}", runs)
        for part in adaptive_seconds:
            adaptive_seconds[part] = round(adaptive_seconds[part] + spent[part], 1)
        waves_out[str(k)] = wave_diagnostics(study, runs, waves,
                                             sobol_runs[k].iloc[:len(runs)])
        placement[str(k)] = {"adaptive": input_placement(study, runs),
                             "sobol": input_placement(study, sobol_runs[k].iloc[:len(runs)])}
        for n in sizes:
            if n <= len(runs):
                fit("adaptive", k, runs.iloc[:n].reset_index(drop=True))
    seconds["adaptive_proposals"] = adaptive_seconds["proposal"]
    seconds["adaptive_simulation"] = adaptive_seconds["simulation"]
    seconds.update({f"nn_fits_{scheme}": round(v, 1) for scheme, v in fit_seconds.items()})
    seconds["all_0d_simulation"] = round(study.simulation_seconds, 1)
    seconds["total"] = round(time.perf_counter() - started, 1)

    table = summarise(rows)
    table.to_csv(RESULTS_DIR / f"{NAME}.csv", index=False)
    figure(table, RESULTS_DIR / f"{NAME}.png")
    print(table.to_string(), flush=True)
    record(NAME, plain({
        "model": ENTRY,
        "variant": study.settings.variant,
        "method": "nn",
        "threads": 1,
        "seeds": args.seeds,
        "sizes": sizes,
        "sobol_sizes": sobol_sizes,
        "test_set": {"scheme": "sobol", "runs": len(test_runs), "pool_rows": len(test)},
        "saltelli_design": {"base_samples": study.settings.base_samples,
                            "second_order": study.settings.second_order,
                            "runs": len(saltelli), "rows_simulated": len(drawn)},
        "adaptive_settings": {"initial": args.initial, "batch": args.batch,
                              "budget": largest, "candidates": args.candidates,
                              "train_on": study.settings_train_on},
        "verdict": verdict(table, largest, 2 * largest),
        "table": json.loads(table.to_json(orient="records")),
        "per_seed": rows,
        "adaptive_waves": waves_out,
        "input_placement_2|u-0.5|": placement,
        "zero_d_runs_simulated": study.simulated_runs,
        "seconds": seconds,
    }))


if __name__ == "__main__":
    main()
