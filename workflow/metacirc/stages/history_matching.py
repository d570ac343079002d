"""History matching of a study entry to its measurements (rule ``history_matching``): the
PAH patient by default, then the patient's posterior on the last wave's emulator and its
predictive of the shunt on the 0D model; or any other entry, a user model's included.

The section names its target (:func:`~metacirc.study.entries.matching_target`):
``history_matching.entry`` with its own ``measurements`` and optional ``fixed_inputs``;
without ``entry`` it is the PAH patient of the ``uq`` section (``uq.pre_model``,
``uq.measurements``, ``uq.fixed_inputs``, results under
``results/<uq.post_model>/history_matching/``). Waves of 0D runs of the
target entry shrink the prior box to the space not ruled out yet (NROY) by the
measurements (:mod:`metacirc.analysis.history_matching`); the posterior of the estimated
inputs on the last wave's emulator comes from
:mod:`metacirc.analysis.history_matching_posterior`. For the patient its predictive is the
shunt's (``uq.intervention``) on the 0D models (:func:`match_patient`); an entry without an
intervention gets the posterior predictive of its matched outputs on its own 0D model
(:func:`match_entry`, results under ``results/<entry>/history_matching/``). The 0D runs are
spent where the measurements can be: a few hundred in all, against the full design's
thousands. The waves run in this one job, on the job's threads, since each wave needs the
one before it (a user model's samples run side by side on the job's threads).
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd

from metacirc.analysis.history_matching import HistoryMatchingSettings, history_match
from metacirc.analysis.history_matching_posterior import (
    emulator_posterior,
    entry_problem,
    half_widths,
    output_predictive,
    patient_problem,
    shunt_predictive,
)

#: The method label of the history-matched posterior's predictive rows.
LABEL = "history matching posterior (0D)"
def _wave_progress(log: Any) -> Any:
    """The waves' progress callback: one log line per wave (none without ``log``)."""

    def progress(row: dict[str, Any]) -> None:
        if log is not None:
            log.info("wave %s: %s runs, NROY %.4g of the box, emulator sd / obs sd %s, "
                     "0D runs non-implausible on every output %s", row["wave"], row["runs"],
                     row["nroy_share"], row.get("sd_ratio"), row.get("nonimplausible_all_0d"))

    return progress


@dataclass
class PatientMatching:
    """What the stage writes: every run, the waves, the posterior draws and diagnostics,
    the predictive samples and their summary (the shunt's outcomes for the patient, the
    matched outputs for another entry), the NROY points of the last wave and the seconds of
    each part (``predictive_nonimplausible``: for another entry, the share of the
    predictive's 0D runs non-implausible on every output; NaN for the patient)."""

    runs: pd.DataFrame
    waves: pd.DataFrame
    stop_reason: str
    draws: pd.DataFrame
    diagnostics: pd.DataFrame
    predictive: pd.DataFrame
    summary: pd.DataFrame
    nroy: pd.DataFrame
    measurements: pd.DataFrame
    seconds: dict[str, float]
    predictive_nonimplausible: float = float("nan")


def match_patient(pre_model: Any, post_model: Any, uq: dict[str, Any],
                  section: dict[str, Any], posterior: dict[str, Any], seed: int,
                  log: Any = None) -> PatientMatching:
    """History-match the patient on ``pre_model`` (waves by ``section``, the validated
    ``history_matching`` section less its own ``posterior`` and ``enabled`` keys), sample
    the posterior on the last wave's emulator (``posterior``: the study's ``posterior``
    section with the matching's overrides) and simulate its predictive with the shunt on
    ``post_model``."""
    settings = HistoryMatchingSettings.from_dict({**section, "seed": seed})
    problem, fixed = patient_problem(uq, pre_model.space, settings.observation_sd_scale)
    outputs = list(problem.output_names)

    def simulate(design: pd.DataFrame) -> pd.DataFrame:
        return pre_model.simulate(design.assign(**fixed))[[*outputs, "status", "reason"]]

    started = time.perf_counter()
    matched = history_match(simulate, problem, settings, progress=_wave_progress(log))
    matched_at = time.perf_counter()
    nroy = matched.final.nroy
    found = emulator_posterior(matched.final.emulator, half_widths(uq, problem), posterior,
                               seed=seed, nroy=nroy[list(problem.input_names)].to_numpy(float))
    sampled_at = time.perf_counter()
    predictive = shunt_predictive(found.draws, pre_model, post_model, fixed,
                                  uq["intervention"], posterior["predictive_draws"], LABEL)
    measurements = pd.DataFrame({"output": outputs, "value": problem.observed,
                                 "observation_sd": problem.observation_sd})
    return PatientMatching(
        runs=matched.runs, waves=matched.waves, stop_reason=matched.stop_reason,
        draws=found.draws, diagnostics=found.diagnostics, predictive=predictive.samples,
        summary=predictive.summary, nroy=nroy, measurements=measurements,
        seconds={"history_matching": matched_at - started, "posterior": sampled_at - matched_at,
                 "predictive": predictive.seconds,
                 "total": time.perf_counter() - started},
    )


def match_entry(model: Any, target: dict[str, Any], section: dict[str, Any],
                posterior: dict[str, Any], seed: int, log: Any = None) -> PatientMatching:
    """History-match study entry ``model`` (a :class:`metacirc.models.base.Model`, a user
    model's included) to ``target`` (:meth:`~metacirc.study.entries.MatchingTarget.as_dict`:
    its ``measurements`` and ``fixed_inputs``), in waves by ``section`` (the validated
    ``history_matching`` section less :data:`~metacirc.study.entries.NOT_WAVE_KEYS`); sample
    the posterior on the last wave's emulator (``posterior``: the ``posterior`` section with
    the matching's overrides) and run its predictive of the matched outputs on ``model``.

    Each wave's rows reach the simulator with sample ids that go on from the last wave's
    (0 .. runs - 1 over all waves, then the predictive's), so a user model's scratch
    files never share an id.
    """
    settings = HistoryMatchingSettings.from_dict({**section, "seed": seed})
    problem, fixed = entry_problem(target, model.space, settings.observation_sd_scale)
    outputs = list(problem.output_names)
    simulated_so_far = [0]

    def simulate(design: pd.DataFrame) -> pd.DataFrame:
        first = simulated_so_far[0]
        simulated_so_far[0] += len(design)
        ids = pd.RangeIndex(first, first + len(design))
        table = model.simulate(design.set_axis(ids).assign(**fixed))
        return table[[*outputs, "status", "reason"]].reset_index(drop=True)

    started = time.perf_counter()
    matched = history_match(simulate, problem, settings, progress=_wave_progress(log))
    matched_at = time.perf_counter()
    nroy = matched.final.nroy
    widths = half_widths(target, problem)
    found = emulator_posterior(matched.final.emulator, widths, posterior, seed=seed,
                               nroy=nroy[list(problem.input_names)].to_numpy(float))
    sampled_at = time.perf_counter()
    last = int(matched.waves["wave"].iloc[-1])
    predictive = output_predictive(found.draws, model, fixed, problem, widths,
                                   posterior["predictive_draws"],
                                   settings.threshold_of(last), settings.discrepancy,
                                   first_id=simulated_so_far[0])
    measurements = pd.DataFrame({"output": outputs, "value": problem.observed,
                                 "observation_sd": problem.observation_sd})
    return PatientMatching(
        runs=matched.runs, waves=matched.waves, stop_reason=matched.stop_reason,
        draws=found.draws, diagnostics=found.diagnostics, predictive=predictive.samples,
        summary=predictive.summary, nroy=nroy, measurements=measurements,
        seconds={"history_matching": matched_at - started, "posterior": sampled_at - matched_at,
                 "predictive": predictive.seconds,
                 "total": time.perf_counter() - started},
        predictive_nonimplausible=predictive.nonimplausible_share,
    )


def beside_full_design(summary: pd.DataFrame, full_design: pd.DataFrame | None,
                       runs: int, design_runs: int | None) -> pd.DataFrame:
    """The history-matched predictive beside the full-design posterior's comparison table
    (``pah/uq/posterior_comparison.csv``, where the study ran it), one row per (quantity,
    method), with the 0D runs each spent (the full design's: its Saltelli runs)."""
    parts = [summary.assign(zero_d_runs=runs)]
    if full_design is not None:
        parts.append(full_design.assign(zero_d_runs=design_runs))
    table = pd.concat(parts, ignore_index=True)
    keep = ["quantity", "method", "zero_d_runs", "samples", "median", "q05", "q95", "mean", "sd"]
    table = table[[c for c in keep if c in table.columns]]
    return table.sort_values(["quantity", "method"], kind="stable", ignore_index=True)


def last_wave_share(waves: pd.DataFrame) -> float:
    """The share of the last wave that ran whose own 0D runs are non-implausible on every
    output (NaN before any wave after the first)."""
    ran = waves[(waves["runs"] > 0) & (waves["wave"] > 0)]
    return float(ran["nonimplausible_all_0d"].iloc[-1]) if len(ran) else float(np.nan)
