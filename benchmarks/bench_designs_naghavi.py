"""Runs against accuracy on ``examples/naghavi``: adaptive waves against scrambled Sobol'.

Issue 20, items 4 and 6, for a user model whose runs cost real time: ModularCirc's Naghavi
model (16 inputs, 4 outputs, about 1 s of CPU per run), run as the example runs it
(``naghavi_run.py`` in its own environment, through the user-model route,
:func:`metacirc.models.user.model.build_user_model`).

The study is ``examples/naghavi/config/adaptive.yaml`` read on top of the example's
``config/config.yaml`` (entry ``naghavi_adaptive``); its design and test-set settings are
the benchmark's. What is simulated, in this order (the most important first), every table
cached under ``--cache`` so that a crash, a rerun or a change of the metric code never
repeats a run:

1. the independent test set: the entry's ``test_design`` (512 scrambled-Sobol' runs of
   its own seed); scored on its ``ok`` rows (the example trains on ``converged``);
2. per replicate ``k`` (``--seeds``, 3): the entry's adaptive design (budget 512 runs,
   wave 0 128 Sobol' runs, then waves of 64 chosen by
   :func:`metacirc.adaptive.propose_wave` from 4,096 candidates); then a scrambled-Sobol'
   design of ``--sobol-runs`` (1,024) whose prefixes are the smaller Sobol' designs.

0D runs go through the example's program, ``--processes`` (2) calls side by side on a
block of 64 rows (an adaptive wave, or 64 rows of a Sobol' design); each block is cached
with its wall and CPU seconds (the program calls' own CPU time, so a busy machine does not
inflate it). Failed runs stay in the tables with their status and count as spent runs.

Replicate ``k`` is the study with the master seed ``s_k``: ``s_0`` is the example's own
``seed`` (20241202), ``s_k = derive_seed(s_0, NAME, "replicate", k)`` beyond. Its designs
use the seeds the workflow derives from ``s_k``: the Sobol' design is what
``design: {scheme: sobol, runs: 1024}`` samples for the entry, the adaptive waves what
rule propose_wave proposes (wave ``w``: ``derive_seed(s_k, "adaptive", ENTRY, "w")``); so
replicate 0's adaptive design and the test set are those of the workflow run of
``config/adaptive.yaml``. The test set is replicate 0's for every replicate.

Scoring: for each scheme, replicate and size ``n`` (adaptive: ``--adaptive-sizes``, its
first ``n`` runs in wave order; sobol: ``--sobol-sizes``, prefixes of the one design), the
study's NN (``nn``, its default registry settings, 1 thread, seeded per replicate) trains
on the ``ok`` rows among the ``n`` runs (every run counts against ``n``, failed ones too)
and is scored on the test set's ``ok`` rows with
:func:`metacirc.analysis.metrics.metrics_table`: the lowest Q² over the outputs, the
worst 99th-percentile relative error over those that keep one sign. Its test-set
predictions are cached too, so a change of the metric code refits nothing. Per (scheme,
n): median and min/max over the replicates that have it.

Target (issue 20, benchmark): the adaptive design reaches the lowest Q² that
``--sobol-runs`` scrambled-Sobol' runs give with at most 512 runs (stretch 256), median of
three seeds. Beside the verdict, the reasons where it falls short: the per-output Q² at
those sizes, and per wave where its runs went (share ``ok``, share near a face of the box,
distance to the earlier runs) and its GP emulator's estimated and measured p99 error.

Run from the repository root, in the workflow's environment:

    python benchmarks/bench_designs_naghavi.py --cache /work/naghavi_runs

It builds the example's environment when missing (``python3 -m venv`` and ``pip install
-r requirements.txt``, as rule ``build_environment`` does), simulates what the cache lacks,
then writes ``benchmarks/results/bench_designs_naghavi.{json,csv,png}``.
``--simulate-only`` stops after the runs; ``--cached-only`` simulates nothing and scores
what the cache holds (a replicate still running counts where its runs are complete).
``--schemes adaptive`` and ``--schemes sobol`` simulate one kind of design each, so that
two calls of ``--processes 1`` can share two cores (the adaptive one's core then also
carries its proposals); the test set comes first in either.
"""

from __future__ import annotations

import argparse
import datetime as dt
import json
import math
import os
import resource
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import yaml

sys.path.insert(0, str(Path(__file__).resolve().parent))
from metacirc.adaptive import AdaptiveSettings, assemble_waves, propose_wave
from metacirc.analysis.metrics import metrics_table
from metacirc.io import read_table, write_json, write_table
from metacirc.models.base import OK
from metacirc.models.user.build import build_environment, environment_python, user_paths
from metacirc.models.user.model import UserModel, build_user_model
from metacirc.models.user.spec import parse_simulator
from metacirc.sampling import point_set_design
from metacirc.simulation import simulate_design
from metacirc.study.entries import model_settings
from metacirc.study.schema import validate_config
from metacirc.study.seeds import derive_seed
from metacirc.surrogates.registry import build_surrogate
from metacirc.surrogates.threads import limit_threads
from record import RESULTS_DIR, record

REPO = Path(__file__).resolve().parents[1]
EXAMPLE = REPO / "examples" / "naghavi"
NAME = "bench_designs_naghavi"
#: The study entry of config/adaptive.yaml, read on top of config/config.yaml.
ENTRY = "naghavi_adaptive"
CONFIG_FILES = ("config.yaml", "adaptive.yaml")
SCHEMES = ("adaptive", "sobol")
#: Rows of a cached block of a space-filling design (the program runs them in
#: ``--processes`` calls side by side); a crash loses at most one block.
BLOCK = 64
NEAR_FACE = 0.05  # a run is near a face when a unit coordinate is within this of 0 or 1


def merged(base: dict[str, Any], update: dict[str, Any]) -> dict[str, Any]:
    """``base`` updated by ``update`` key by key at every level, as Snakemake merges a
    ``--configfile`` into the workflow's config file (a list or a value replaces)."""
    out = dict(base)
    for key, value in (update or {}).items():
        if isinstance(value, dict) and isinstance(out.get(key), dict):
            out[key] = merged(out[key], value)
        else:
            out[key] = value
    return out


def _now() -> str:
    return dt.datetime.now(dt.UTC).isoformat(timespec="seconds")


def _children_cpu_s() -> float:
    """CPU seconds (user + system) of the finished child processes: the program calls."""
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


class NaghaviStudy:
    """The example's study entry, its model on ``processes`` program calls at once, and
    the seeds of each replicate."""

    def __init__(self, processes: int) -> None:
        raw: dict[str, Any] = {}
        for name in CONFIG_FILES:  # as `--configfile config/adaptive.yaml` reads them
            with open(EXAMPLE / "config" / name, encoding="utf-8") as handle:
                raw = merged(raw, yaml.safe_load(handle))
        self.config = validate_config(raw)
        self.master_seed = int(self.config["seed"])
        self.settings = model_settings(self.config, ENTRY)
        self.adaptive = AdaptiveSettings.from_config(self.settings.adaptive)
        self.test_runs = self.settings.test_runs(0, 0.5)  # the config's test_design.runs
        # each of the `processes` program calls of a block gets an equal share of its rows
        self.settings.simulator["chunk_size"] = math.ceil(BLOCK / processes)
        self.processes = processes
        self.train_on = self.config["filter"]["train_on"]
        self._model: UserModel | None = None
        space_model = build_user_model(self.settings, 1, EXAMPLE)
        self.space = space_model.space.with_ranges(self.settings.filter_ranges)
        self.inputs = [p.name for p in self.space.sampled_inputs]
        self.outputs = [o.name for o in self.space.scalar_outputs]

    def replicate_seed(self, replicate: int) -> int:
        """The master seed of replicate ``replicate`` (0: the example's own)."""
        if replicate == 0:
            return self.master_seed
        return derive_seed(self.master_seed, NAME, "replicate", str(replicate))

    def sobol_seed(self, replicate: int) -> int:
        """The seed the workflow gives the entry's design (``sampling``) at that master seed."""
        return derive_seed(self.replicate_seed(replicate), "sampling", ENTRY)

    def test_seed(self) -> int:
        """The seed the workflow gives the entry's test set at the example's master seed."""
        return derive_seed(self.master_seed, "test_design", ENTRY)

    def wave_seed(self, replicate: int, wave: int) -> int:
        """The seed of one wave's proposal, as rule propose_wave derives it."""
        return derive_seed(self.replicate_seed(replicate), "adaptive", ENTRY, str(wave))

    def nn_seed(self, replicate: int) -> int:
        return derive_seed(self.master_seed, NAME, "nn", str(replicate))

    def ensure_environment(self) -> None:
        """Build the example's environment where it is missing, as rule build_environment
        does (``examples/naghavi/results/naghavi/simulator/env``)."""
        env = user_paths(ENTRY, EXAMPLE)["env"]
        marker = env / ".built"
        if marker.is_file():
            return
        import logging

        logging.basicConfig(level=logging.INFO, format="%(message)s")
        spec = parse_simulator(self.settings.simulator, f"models.{ENTRY}.simulator")
        start = time.perf_counter()
        cwd = Path.cwd()
        os.chdir(EXAMPLE)  # requirements.txt is relative to the example's folder
        try:
            build_environment(spec, env.resolve(), marker.resolve(), logging.getLogger(NAME))
        finally:
            os.chdir(cwd)
        print(f"built {environment_python(env)} in {time.perf_counter() - start:.0f} s",
              flush=True)

    @property
    def model(self) -> UserModel:
        if self._model is None:
            self._model = build_user_model(self.settings, self.processes, EXAMPLE)
        return self._model

    def ok(self, table: pd.DataFrame) -> np.ndarray:
        """Which runs land in the training pool (``filter.train_on`` of the example)."""
        from metacirc.adaptive import pool_flags

        return pool_flags(table, self.space, self.train_on)

    def unit(self, table: pd.DataFrame) -> np.ndarray:
        bounds = np.asarray(self.space.salib_problem()["bounds"], dtype=float)
        return ((table[self.inputs].to_numpy(float) - bounds[:, 0])
                / (bounds[:, 1] - bounds[:, 0]))


# ---------------------------------------------------------------------------- the cache


class Cache:
    """The 0D runs and NN predictions of this benchmark, one folder per design.

    A folder's ``meta.json`` holds what made it (scheme, runs, seeds, settings); opening
    a folder with other settings is an error naming both, never a silent reuse."""

    def __init__(self, root: Path) -> None:
        self.root = root
        root.mkdir(parents=True, exist_ok=True)

    def folder(self, label: str, meta: dict[str, Any]) -> Path:
        folder = self.root / label
        folder.mkdir(parents=True, exist_ok=True)
        path = folder / "meta.json"
        if path.is_file():
            found = json.loads(path.read_text())
            if found != meta:
                raise SystemExit(f"{path}: cached with {found}, asked for {meta}; use another "
                                 f"--cache or remove that folder")
        else:
            write_json(meta, path)
        return folder


def _write_block(table: pd.DataFrame, timing: dict[str, Any], stem: Path) -> None:
    write_table(table, stem.with_suffix(".parquet"))
    write_json(timing, stem.with_suffix(".json"))  # written last: marks the block done


def _block_done(stem: Path) -> bool:
    return stem.with_suffix(".json").is_file() and stem.with_suffix(".parquet").is_file()


def simulate_rows(study: NaghaviStudy, design: pd.DataFrame, label: str) -> tuple[
        pd.DataFrame, dict[str, Any]]:
    """Simulate ``design``'s rows; the table and the block's wall and CPU seconds."""
    cpu, start = _children_cpu_s(), time.perf_counter()
    table = simulate_design(study.model, design, batch_size=max(1, len(design)), label=label)
    timing = {"runs": len(design), "wall_s": round(time.perf_counter() - start, 2),
              "cpu_s": round(_children_cpu_s() - cpu, 2),
              "ok": int((table["status"] == OK).sum()), "finished": _now()}
    return table, timing


def point_set_runs(study: NaghaviStudy, cache: Cache, label: str, runs: int, seed: int,
                   simulate: bool) -> tuple[pd.DataFrame, list[dict[str, Any]]]:
    """A scrambled-Sobol' design of ``runs`` simulated in blocks of :data:`BLOCK`; with
    ``simulate`` False only its cached leading blocks. The runs in design order and each
    block's timing."""
    design = point_set_design(study.space, "sobol", runs, seed)
    folder = cache.folder(label, {"scheme": "sobol", "runs": runs, "seed": seed,
                                  "block": BLOCK})
    tables, timings = [], []
    for first in range(0, runs, BLOCK):
        stem = folder / f"block_{first // BLOCK:04d}"
        rows = design.iloc[first:first + BLOCK].reset_index(drop=True)
        if _block_done(stem):
            table = read_table(stem.with_suffix(".parquet"))
            if not table[rows.columns].equals(rows):
                raise SystemExit(f"{stem}.parquet: its inputs are not rows {first}.. of the "
                                 f"design {label}; remove the folder")
            timing = json.loads(stem.with_suffix(".json").read_text())
        elif simulate:
            table, timing = simulate_rows(study, rows, f"{label} rows {first}..")
            _write_block(table, timing, stem)
            print(f"{label}: rows {first}..{first + len(rows) - 1}: {timing['ok']} ok, "
                  f"{timing['wall_s']} s wall, {timing['cpu_s']} s CPU", flush=True)
        else:
            break
        tables.append(table)
        timings.append(timing)
    if not tables:
        return design.iloc[:0], []
    return pd.concat(tables, ignore_index=True), timings


def adaptive_runs(study: NaghaviStudy, cache: Cache, replicate: int,
                  settings: AdaptiveSettings, test: pd.DataFrame, simulate: bool) -> tuple[
        pd.DataFrame, pd.DataFrame, list[dict[str, Any]]]:
    """Replicate ``replicate``'s adaptive design wave by wave (each wave's design,
    summary and runs cached); with ``simulate`` False only its cached waves. Its runs
    (wave order, ``wave`` column), the waves table and each wave's timing."""
    meta = {"scheme": "adaptive", "initial": settings.initial, "batch": settings.batch,
            "budget": settings.budget, "candidates": settings.candidates,
            "emulator_runs": settings.emulator_runs, "train_on": study.train_on,
            "master_seed": study.replicate_seed(replicate)}
    folder = cache.folder(f"adaptive_{replicate}", meta)
    designs, simulated, summaries, timings = [], [], [], []
    runs = pd.DataFrame({"sample_id": pd.Series(dtype="int64")})
    stopped = False
    for wave in range(settings.waves):
        stem = folder / f"wave_{wave:02d}"
        if _block_done(stem):
            design = read_table(stem.with_suffix(".design.parquet"))
            summary = json.loads(stem.with_suffix(".summary.json").read_text())
            table = read_table(stem.with_suffix(".parquet"))
            timing = json.loads(stem.with_suffix(".json").read_text())
        elif simulate:
            design_path = stem.with_suffix(".design.parquet")
            if design_path.is_file():  # proposed before a crash: the same wave bit for bit
                design = read_table(design_path)
                summary = json.loads(stem.with_suffix(".summary.json").read_text())
                proposal_cpu = summary.get("proposal_cpu_s")
            else:
                cpu = time.process_time()
                design, summary = propose_wave(study.space, settings, wave, runs, stopped,
                                               study.wave_seed(replicate, wave),
                                               study.train_on, test)
                proposal_cpu = round(time.process_time() - cpu, 2)
                summary = {**summary, "proposal_cpu_s": proposal_cpu}
                write_table(design, design_path)
                write_json(summary, stem.with_suffix(".summary.json"))
            if len(design):
                table, timing = simulate_rows(study, design, f"adaptive {replicate} wave {wave}")
            else:
                table = design.iloc[:0].assign(status=pd.Series(dtype=str))
                timing = {"runs": 0, "wall_s": 0.0, "cpu_s": 0.0, "ok": 0, "finished": _now()}
            timing["proposal_s"] = summary["seconds"]
            timing["proposal_cpu_s"] = proposal_cpu
            _write_block(table, timing, stem)
            print(f"adaptive {replicate} wave {wave}: {len(design)} runs after {len(runs)}, "
                  f"{timing['ok']} ok; proposal {summary['seconds']} s, GP p99 estimated "
                  f"{summary['estimated_p99_rel_error']}, on the test set "
                  f"{summary['test_p99_rel_error']}; runs {timing['wall_s']} s wall",
                  flush=True)
        else:
            break
        designs.append(design)
        simulated.append(table)
        summaries.append({k: v for k, v in summary.items() if k != "proposal_cpu_s"})
        timings.append(timing)
        stopped = bool(summary["stopped"])
        _, runs, _ = assemble_waves(designs, simulated, summaries)
    if not designs:
        return runs, pd.DataFrame(), []
    _, runs, waves = assemble_waves(designs, simulated, summaries)
    return runs, waves, timings


# -------------------------------------------------------------------------- the scoring


def predictions(study: NaghaviStudy, cache: Cache, label: str, runs: pd.DataFrame,
                test: pd.DataFrame, seed: int) -> tuple[pd.DataFrame, int, float | None]:
    """The NN trained on the pool rows of ``runs``, its predictions on ``test`` (cached by
    ``label``, the training rows' ids and the seed); the pool size and the fit's seconds
    (None when cached)."""
    train = runs.loc[study.ok(runs)]
    folder = cache.root / "predictions"
    folder.mkdir(exist_ok=True)
    path = folder / f"{label}.parquet"
    key = {"train_sample_ids": [int(i) for i in train["sample_id"]], "seed": seed,
           "test_sample_ids": [int(i) for i in test["sample_id"]]}
    key_path = path.with_suffix(".json")
    if path.is_file() and key_path.is_file() and json.loads(key_path.read_text()) == key:
        return read_table(path), len(train), None
    surrogate = build_surrogate("nn", study.space.sampled_inputs, study.outputs, None,
                                seed=seed, threads=1)
    surrogate.fit(train[study.inputs], train[study.outputs])
    predicted = surrogate.predict(test[study.inputs])[study.outputs].reset_index(drop=True)
    write_table(predicted, path)
    write_json(key, key_path)
    return predicted, len(train), round(surrogate.fit_seconds, 2)


def score(test: pd.DataFrame, predicted: pd.DataFrame, outputs: list[str]) -> dict[str, Any]:
    """Lowest Q² and worst p99 relative error of ``predicted`` on ``test``, and per output."""
    table = metrics_table(test[outputs].reset_index(drop=True), predicted[outputs],
                          test["sample_id"].to_numpy()).set_index("output")
    varying = table.loc[~table["constant"].astype(bool)]
    relative = varying.loc[~varying["crosses_zero"].astype(bool)]
    return {
        "lowest_q2": float(varying["q2"].min()),
        "lowest_q2_output": str(varying["q2"].idxmin()),
        "worst_p99": float(relative["p99_rel_error"].max()),
        "worst_p99_output": str(relative["p99_rel_error"].idxmax()),
        "q2": {k: float(v) for k, v in varying["q2"].items()},
        "p99": {k: float(v) for k, v in relative["p99_rel_error"].items()},
    }


def summarise(rows: list[dict[str, Any]]) -> pd.DataFrame:
    """Per (scheme, runs): replicates, and the median, min and max of each metric."""
    frame = pd.DataFrame(rows)
    out = []
    for (scheme, n), group in frame.groupby(["scheme", "n"], sort=False):
        entry: dict[str, Any] = {"scheme": scheme, "runs": int(n), "seeds": len(group),
                                 "replicates": ",".join(str(s) for s in sorted(group["seed"]))}
        for metric in ("lowest_q2", "worst_p99", "pool"):
            values = group[metric].to_numpy(float)
            entry.update({f"{metric}_median": float(np.median(values)),
                          f"{metric}_min": float(values.min()),
                          f"{metric}_max": float(values.max())})
        entry["lowest_q2_outputs"] = ",".join(sorted(set(group["lowest_q2_output"])))
        entry["worst_p99_outputs"] = ",".join(sorted(set(group["worst_p99_output"])))
        out.append(entry)
    table = pd.DataFrame(out)
    table["order"] = table["scheme"].map({s: k for k, s in enumerate(SCHEMES)})
    return table.sort_values(["order", "runs"]).drop(columns="order").reset_index(drop=True)


def sobol_equivalent(table: pd.DataFrame, q2: float) -> float | None:
    """The Sobol' runs whose median lowest Q² equals ``q2``: log-log interpolation of
    1 − Q² between the two sizes around it (None outside the measured sizes)."""
    sobol = table[table["scheme"] == "sobol"].sort_values("runs")
    x = np.log(sobol["runs"].to_numpy(float))
    y = np.log(np.maximum(1.0 - sobol["lowest_q2_median"].to_numpy(float), 1e-12))
    target = math.log(max(1.0 - q2, 1e-12))
    for k in range(len(x) - 1):
        low, high = sorted((y[k], y[k + 1]))
        if low <= target <= high and y[k] != y[k + 1]:
            return float(math.exp(x[k] + (target - y[k]) * (x[k + 1] - x[k]) / (y[k + 1] - y[k])))
    return None


def verdict(table: pd.DataFrame, sobol_runs: int, target_runs: int,
            stretch_runs: int) -> dict[str, Any]:
    """The target: the smallest adaptive size whose median lowest Q² reaches Sobol' at
    ``sobol_runs``; met at ``target_runs``, stretch at ``stretch_runs``."""
    sobol = table[(table["scheme"] == "sobol") & (table["runs"] == sobol_runs)]
    adaptive = table[table["scheme"] == "adaptive"].sort_values("runs")
    if sobol.empty or adaptive.empty:
        return {"checked": False, "why": f"no sobol row at {sobol_runs} runs or no adaptive row"}
    goal = float(sobol.iloc[0]["lowest_q2_median"])
    goal_p99 = float(sobol.iloc[0]["worst_p99_median"])
    reached = adaptive[adaptive["lowest_q2_median"] >= goal]
    first = int(reached.iloc[0]["runs"]) if len(reached) else None
    at = adaptive[adaptive["runs"] <= target_runs]
    best = at.iloc[-1] if len(at) else adaptive.iloc[0]
    return {
        "checked": True,
        "target": f"adaptive reaches the median lowest Q² of scrambled Sobol' at {sobol_runs} "
                  f"runs with at most {target_runs} runs (stretch {stretch_runs})",
        "sobol_lowest_q2_median": goal,
        "sobol_worst_p99_median": goal_p99,
        "sobol_seeds": int(sobol.iloc[0]["seeds"]),
        "adaptive_runs_compared": int(best["runs"]),
        "adaptive_seeds": int(best["seeds"]),
        "adaptive_lowest_q2_median": float(best["lowest_q2_median"]),
        "adaptive_worst_p99_median": float(best["worst_p99_median"]),
        "first_adaptive_runs_reaching_it": first,
        "sobol_runs_matching_adaptive": sobol_equivalent(table, float(best["lowest_q2_median"])),
        "met": first is not None and first <= target_runs,
        "stretch_met": first is not None and first <= stretch_runs,
        "worst_p99_met_at_target": bool(best["worst_p99_median"] <= goal_p99),
    }


def wave_diagnostics(study: NaghaviStudy, runs: pd.DataFrame, waves: pd.DataFrame,
                     reference: pd.DataFrame) -> list[dict[str, Any]]:
    """Per wave: share ``ok``, share near a face of the box, median distance (unit box) to
    the nearest earlier run, and its GP's summary; then the same shares for ``reference``
    (the Sobol' design's first as many runs)."""
    unit, ok = study.unit(runs), study.ok(runs)
    rows = []
    for wave, summary in waves.iterrows():
        mask = (runs["wave"] == wave).to_numpy()
        if not mask.any():
            continue
        earlier, mine = unit[(runs["wave"] < wave).to_numpy()], unit[mask]
        near = (float(np.median(np.sqrt(((mine[:, None] - earlier[None]) ** 2).sum(2)).min(1)))
                if len(earlier) else None)
        rows.append({
            "wave": int(wave), "runs": int(mask.sum()),
            "ok_share": round(float(ok[mask].mean()), 4),
            "near_face_share": round(float(((mine < NEAR_FACE) | (mine > 1 - NEAR_FACE))
                                           .any(axis=1).mean()), 4),
            "median_distance_to_earlier_runs": None if near is None else round(near, 4),
            **{k: summary[k] for k in ("emulator_runs", "estimated_p99_rel_error",
                                      "test_p99_rel_error", "worst_output",
                                      "mean_success_probability", "seconds")},
        })
    ref = study.unit(reference)
    rows.append({"wave": "sobol (same runs)", "runs": len(reference),
                 "ok_share": round(float(study.ok(reference).mean()), 4),
                 "near_face_share": round(float(((ref < NEAR_FACE) | (ref > 1 - NEAR_FACE))
                                                .any(axis=1).mean()), 4)})
    return rows


def input_placement(study: NaghaviStudy, table: pd.DataFrame) -> dict[str, float]:
    """Per input, the mean of 2|u − 0.5| over the runs (uniform: 0.5; at the faces: 1)."""
    values = (2 * np.abs(study.unit(table) - 0.5)).mean(axis=0)
    return {name: round(float(v), 4) for name, v in zip(study.inputs, values, strict=True)}


def plain(value: Any) -> Any:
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


def figure(table: pd.DataFrame, sobol_runs: int, path: Path) -> None:
    """1 − lowest Q² and worst p99 against the 0D runs, median and min–max of the seeds."""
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
            seeds = f"{part['seeds'].min()}–{part['seeds'].max()}" if part["seeds"].nunique() > 1 \
                else str(part["seeds"].iloc[0])
            line, = axis.plot(x, transform(part[f"{metric}_median"].to_numpy()), "o-",
                              label=f"{scheme} ({seeds} seed{'' if seeds == '1' else 's'})")
            axis.fill_between(x, np.minimum(low, high), np.maximum(low, high),
                              color=line.get_color(), alpha=0.2)
        goal = table[(table["scheme"] == "sobol") & (table["runs"] == sobol_runs)]
        if len(goal):
            axis.axhline(transform(float(goal.iloc[0][f"{metric}_median"])), color="grey",
                         ls="--", lw=1, label=f"sobol at {sobol_runs:,} (median)")
        axis.set_xscale("log")
        axis.set_yscale("log")
        ticks = sorted(set(table["runs"]))
        axis.set_xticks(ticks, [f"{t:,}" for t in ticks])
        axis.xaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
        axis.set_xlabel("0D runs (failed ones included)")
        axis.set_ylabel(label)
        axis.grid(True, which="both", alpha=0.3)
    axes[0].legend(title="design: median, min–max", fontsize=8)
    fig.suptitle("examples/naghavi (ModularCirc): the study's NN against the 0D runs of its "
                 "design")
    temporary = path.with_name(path.stem + ".tmp.png")
    fig.savefig(temporary, dpi=150)
    plt.close(fig)
    os.replace(temporary, path)


def _sum(timings: list[dict[str, Any]], key: str) -> float:
    return round(sum(float(t.get(key) or 0.0) for t in timings), 1)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    parser.add_argument("--cache", type=Path,
                        default=EXAMPLE / "results" / ENTRY / NAME,
                        help="folder of the cached runs and predictions (default "
                             "examples/naghavi/results/naghavi/bench_designs_naghavi)")
    parser.add_argument("--seeds", type=int, default=3, help="replicates (default 3)")
    parser.add_argument("--sobol-runs", type=int, default=1024)
    parser.add_argument("--adaptive-sizes", type=int, nargs="+", default=[128, 256, 384, 512])
    parser.add_argument("--sobol-sizes", type=int, nargs="+",
                        default=[128, 256, 384, 512, 768, 1024])
    parser.add_argument("--target-runs", type=int, default=512)
    parser.add_argument("--stretch-runs", type=int, default=256)
    parser.add_argument("--processes", type=int, default=2,
                        help="program calls at once (0D runs side by side; default 2)")
    parser.add_argument("--schemes", nargs="*", choices=SCHEMES, default=list(SCHEMES),
                        help="designs to simulate after the test set (default both; none: "
                             "the test set only); the scoring reads every cached one")
    mode = parser.add_mutually_exclusive_group()
    mode.add_argument("--simulate-only", action="store_true", help="stop after the 0D runs")
    mode.add_argument("--cached-only", action="store_true",
                      help="run nothing new; score what the cache holds")
    args = parser.parse_args(argv)
    problems = []
    if args.seeds < 1:
        problems.append(f"--seeds {args.seeds}: give at least 1")
    if args.processes < 1:
        problems.append(f"--processes {args.processes}: give at least 1")
    if max(args.sobol_sizes) > args.sobol_runs:
        problems.append(f"--sobol-sizes up to {max(args.sobol_sizes)}: above --sobol-runs "
                        f"{args.sobol_runs}")
    if problems:
        parser.error("; ".join(problems))
    study = NaghaviStudy(max(1, args.processes))
    settings = study.adaptive
    if max(args.adaptive_sizes) > settings.budget:
        parser.error(f"--adaptive-sizes up to {max(args.adaptive_sizes)}: above the design's "
                     f"budget {settings.budget} (config/adaptive.yaml, "
                     f"models.{ENTRY}.design.budget)")

    os.environ.setdefault("TF_CPP_MIN_LOG_LEVEL", "2")
    limit_threads(1)  # BLAS of the GP fits and of the NN; the program calls inherit it
    started = time.perf_counter()
    simulate = not args.cached_only
    cache = Cache(args.cache)
    if simulate:
        study.ensure_environment()

    # 1. the independent test set
    # (a call that simulates only Sobol' designs leaves it to the adaptive one beside it)
    simulate_test = simulate and (not args.schemes or "adaptive" in args.schemes)
    test_runs, test_timing = point_set_runs(study, cache, "test", study.test_runs,
                                            study.test_seed(), simulate_test)
    test = test_runs.loc[study.ok(test_runs)].reset_index(drop=True)
    if len(test_runs) < study.test_runs and not (args.simulate_only and not simulate_test):
        raise SystemExit(f"the test set has {len(test_runs)} of {study.test_runs} runs in "
                         f"{args.cache}; run without --cached-only first")
    print(f"test set: {len(test)} ok of {len(test_runs)} runs", flush=True)

    # 2. per replicate: the adaptive design, then the Sobol' design
    adaptive, sobol = {}, {}
    for k in range(args.seeds):
        adaptive[k] = adaptive_runs(study, cache, k, settings, test,
                                    simulate and "adaptive" in args.schemes)
        sobol[k] = point_set_runs(study, cache, f"sobol_{k}", args.sobol_runs,
                                  study.sobol_seed(k), simulate and "sobol" in args.schemes)
    if args.simulate_only:
        print(f"simulated; {time.perf_counter() - started:.0f} s", flush=True)
        return

    # 3. the NN at every size each design has
    from metacirc.surrogates.tensorflow_setup import configure_tensorflow

    configure_tensorflow(1)
    rows: list[dict[str, Any]] = []
    fit_seconds = 0.0
    for k in range(args.seeds):
        for scheme, runs, sizes in (("adaptive", adaptive[k][0], args.adaptive_sizes),
                                    ("sobol", sobol[k][0], args.sobol_sizes)):
            for n in sorted(set(sizes)):
                if n > len(runs):
                    continue
                predicted, pool, seconds = predictions(study, cache, f"{scheme}_{k}_{n}",
                                                       runs.iloc[:n], test, study.nn_seed(k))
                fit_seconds += seconds or 0.0
                result = score(test, predicted, study.outputs)
                rows.append({"scheme": scheme, "seed": k, "n": n, "pool": pool,
                             "fit_seconds": seconds, **result})
                print(f"{scheme} {k} n {n}: {pool} ok, lowest Q² {result['lowest_q2']:.5f} "
                      f"({result['lowest_q2_output']}), worst p99 {result['worst_p99']:.3%} "
                      f"({result['worst_p99_output']})", flush=True)
    if not rows:
        raise SystemExit("no design has runs yet; nothing to score")
    table = summarise(rows)
    RESULTS_DIR.mkdir(parents=True, exist_ok=True)
    csv = RESULTS_DIR / f"{NAME}.csv"
    table.to_csv(csv.with_suffix(".csv.tmp"), index=False)
    os.replace(csv.with_suffix(".csv.tmp"), csv)
    figure(table, args.sobol_runs, RESULTS_DIR / f"{NAME}.png")
    print(table.to_string(), flush=True)

    waves, placement, costs = {}, {}, {}
    for k in range(args.seeds):
        runs, wave_table, timings = adaptive[k]
        sobol_table, sobol_timings = sobol[k]
        if len(runs):
            reference = sobol_table.iloc[:len(runs)]
            waves[str(k)] = wave_diagnostics(study, runs, wave_table, reference)
            placement[str(k)] = {"adaptive": input_placement(study, runs),
                                 "sobol": input_placement(study, reference)}
        costs[str(k)] = {
            "adaptive_runs": len(runs), "adaptive_ok": int(study.ok(runs).sum()) if len(runs)
            else 0,
            "adaptive_run_wall_s": _sum(timings, "wall_s"),
            "adaptive_run_cpu_s": _sum(timings, "cpu_s"),
            "adaptive_proposal_wall_s": _sum(timings, "proposal_s"),
            "adaptive_proposal_cpu_s": _sum(timings, "proposal_cpu_s"),
            "sobol_runs": len(sobol_table),
            "sobol_ok": int(study.ok(sobol_table).sum()) if len(sobol_table) else 0,
            "sobol_run_wall_s": _sum(sobol_timings, "wall_s"),
            "sobol_run_cpu_s": _sum(sobol_timings, "cpu_s"),
        }
    all_timings = test_timing + [t for k in adaptive for t in adaptive[k][2]] \
        + [t for k in sobol for t in sobol[k][1]]
    spent_runs = sum(int(t["runs"]) for t in all_timings)
    record(NAME, plain({
        "model": ENTRY,
        "route": "user model, command in its own environment (examples/naghavi/naghavi_run.py)",
        "method": "nn (default registry settings, 1 thread)",
        "train_on": study.train_on,
        "seeds_asked": args.seeds,
        "adaptive_sizes": sorted(set(args.adaptive_sizes)),
        "sobol_sizes": sorted(set(args.sobol_sizes)),
        "test_set": {"scheme": "sobol", "runs": len(test_runs), "ok_rows": len(test),
                     "seed": study.test_seed()},
        "adaptive_settings": {"initial": settings.initial, "batch": settings.batch,
                              "budget": settings.budget, "candidates": settings.candidates,
                              "emulator_runs": settings.emulator_runs,
                              "waves": settings.waves},
        "replicate_master_seeds": {str(k): study.replicate_seed(k) for k in range(args.seeds)},
        "verdict": verdict(table, args.sobol_runs, args.target_runs, args.stretch_runs),
        "table": json.loads(table.to_json(orient="records")),
        "per_seed": rows,
        "adaptive_waves": waves,
        "input_placement_2|u-0.5|": placement,
        "cost_per_replicate": costs,
        # wall seconds summed over the blocks: blocks of two calls side by side overlap
        "zero_d": {"runs": spent_runs, "block_wall_s_sum": _sum(all_timings, "wall_s"),
                   "cpu_s": _sum(all_timings, "cpu_s"),
                   "cpu_s_per_run": round(_sum(all_timings, "cpu_s") / max(spent_runs, 1), 3),
                   "test_set_block_wall_s_sum": _sum(test_timing, "wall_s")},
        "nn_fit_seconds_this_call": round(fit_seconds, 1),
        "seconds_this_call": round(time.perf_counter() - started, 1),
    }))


if __name__ == "__main__":
    main()
