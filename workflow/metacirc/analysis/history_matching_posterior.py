"""The patient's posterior on the last history-matching wave's emulator, and its predictive
of the shunt's outcomes on the 0D model.

* :func:`patient_problem`: the history-matching problem of the PAH patient from the study's
  ``uq`` section and the pre-intervention entry's parameter space: the sampled inputs not
  in ``uq.fixed_inputs`` are estimated within their bounds (the prior box), the
  measurements ``uq.measurements`` matched with ``σ_obs = scale · e · |z|``.
* :func:`emulator_posterior`: emcee on the :class:`~metacirc.analysis.history_matching.
  WaveEmulator` (uniform prior on the box; Gaussian likelihood of sd
  ``sqrt(h_k² + σ_emu,k(x)²)``, ``h_k = e_k·|z_k|`` the half-width of the measurement's
  uniform error, as the full-design posterior), with the pieces of
  :mod:`metacirc.analysis.posterior`: :func:`~metacirc.analysis.posterior.
  log_posterior_function`, :func:`~metacirc.analysis.posterior.sample_posterior` and
  ArviZ's :func:`~metacirc.analysis.posterior.diagnostics_table`. The walkers start at NROY
  points resampled by their posterior weight (an approximate posterior sample, as the
  full-design posterior starts at the two-step Monte Carlo's estimates).
* :func:`entry_problem`: the same for any study entry (a user model's included) from the
  ``history_matching`` section's own ``measurements`` and ``fixed_inputs``.
* :func:`shunt_predictive`: evenly spaced posterior draws with the shunt
  (``uq.intervention``) on the post-intervention 0D model and without it on the
  pre-intervention one; the outcomes by :func:`~metacirc.analysis.posterior.
  outcome_samples` (Qp:Qs, LV and RV output change in %) and their median and 5–95 %
  by :func:`~metacirc.analysis.shunt.outcome_comparison`.
* :func:`output_predictive`: for an entry without an intervention, the posterior
  predictive of the matched outputs themselves on the entry's 0D model, beside the
  measurements.

Units: inputs and outputs in their own units; the outcome changes in %.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd

from metacirc.analysis.history_matching import MatchingProblem, WaveEmulator
from metacirc.analysis.posterior import (
    PosteriorResult,
    diagnostics_table,
    log_posterior_function,
    sample_posterior,
)
from metacirc.analysis.shunt import outcome_comparison, outcome_samples

#: Posterior settings used where the ``posterior`` section leaves them out (the schema's
#: defaults of that section).
POSTERIOR_DEFAULTS: dict[str, Any] = {
    "likelihood": "gaussian", "walkers": 64, "steps": 30000, "burn_in": 1000, "thin": 25,
    "moves": "de", "predictive_draws": 256, "r_hat_max": 1.01, "ess_min": 400,
}  # fmt: skip


def patient_problem(uq: dict[str, Any], space: Any, scale: float = 1.0, field: str = "uq"
                    ) -> tuple[MatchingProblem, dict[str, float]]:
    """The patient's :class:`MatchingProblem` and the inputs held fixed (name -> value).

    ``uq``: the study's validated ``uq`` section (or any mapping with its ``measurements``
    and ``fixed_inputs``); ``space``: the matched entry's
    :class:`~metacirc.parameters.ParameterSpace` (``model.space``); ``scale``: ``σ_obs`` in
    half-widths of the uniform errors (1: the posterior's likelihood sd; ``1/√3``: the
    uniform error's sd); ``field``: the config section the two keys come from. A
    measurement that is no scalar output of the entry, or a fixed input that is no sampled
    input, is a ValueError naming the field.
    """
    outputs = {o.name for o in space.outputs if getattr(o, "size", 1) == 1}
    for name in uq["measurements"]:
        if name not in outputs:
            raise ValueError(f"config field {field}.measurements.{name}: not an output of "
                             f"{space.name}; its outputs are {sorted(outputs)}")
    sampled = list(space.sampled_inputs)
    names = [p.name for p in sampled]
    for name in uq["fixed_inputs"]:
        if name not in names:
            raise ValueError(f"config field {field}.fixed_inputs.{name}: not a sampled input "
                             f"of {space.name}; its sampled inputs are {names}")
    estimated = [p for p in sampled if p.name not in uq["fixed_inputs"]]
    problem = MatchingProblem.from_relative_errors(
        [p.name for p in estimated], [p.low for p in estimated], [p.high for p in estimated],
        uq["measurements"], scale)
    return problem, {k: float(v) for k, v in uq["fixed_inputs"].items()}


def entry_problem(target: dict[str, Any], space: Any, scale: float = 1.0
                  ) -> tuple[MatchingProblem, dict[str, float]]:
    """The :class:`MatchingProblem` of any study entry and its inputs held fixed.

    ``target``: ``measurements`` (output -> ``value`` in the output's unit and
    ``relative_error``, the half-width of its uniform error relative to ``|value|``) and
    ``fixed_inputs`` (sampled input -> value in its unit), as resolved from the
    ``history_matching`` section (:func:`metacirc.stages.history_matching.
    matching_target`); the other sampled inputs of ``space`` are estimated within their
    bounds. Errors name ``history_matching.measurements`` / ``.fixed_inputs``.
    """
    return patient_problem(target, space, scale, field="history_matching")


def half_widths(uq: dict[str, Any], problem: MatchingProblem) -> np.ndarray:
    """``h_k = e_k·|z_k|`` of the measurements, in ``problem.output_names`` order."""
    return np.array([float(uq["measurements"][k]["relative_error"])
                     * abs(float(uq["measurements"][k]["value"])) for k in problem.output_names])


@dataclass
class EmulatorPosterior:
    """What :func:`emulator_posterior` returns: the emcee ``result`` (chains, draws,
    acceptance, seconds), ArviZ's ``diagnostics`` per input (R-hat, bulk/tail ESS, ...,
    ``autocorrelation_steps``), the thinned ``draws`` (one column per estimated input,
    their units), and the emulator's mean sd ÷ measurement sd at the draws per output
    (``emulator_sd_ratio``)."""

    result: PosteriorResult
    diagnostics: pd.DataFrame
    draws: pd.DataFrame
    emulator_sd_ratio: dict[str, float]


def _start_points(log_prob, nroy: np.ndarray, walkers: int, rng: np.random.Generator
                  ) -> tuple[np.ndarray, np.ndarray]:
    """The most probable NROY point and ``walkers`` NROY points drawn without replacement
    with probabilities proportional to their posterior density."""
    values = np.concatenate([log_prob(nroy[k:k + 4096]) for k in range(0, len(nroy), 4096)])
    finite = np.isfinite(values)
    if not finite.any():
        raise ValueError("posterior: the log-probability is -inf at every NROY point")
    best = nroy[int(np.argmax(np.where(finite, values, -np.inf)))]
    weights = np.where(finite, np.exp(values - values[finite].max()), 0.0)
    count = min(walkers, int(np.count_nonzero(weights)))
    rows = rng.choice(len(nroy), size=count, replace=False, p=weights / weights.sum())
    return best, nroy[rows]


def emulator_posterior(
    emulator: WaveEmulator, measurement_sd: np.ndarray, posterior: dict[str, Any], seed: int,
    nroy: np.ndarray | None = None,
) -> EmulatorPosterior:
    """The posterior of the problem's inputs on ``emulator`` (module docstring).

    ``measurement_sd`` ``(m,)``: the likelihood's measurement sd per output (the half-widths,
    :func:`half_widths`); ``posterior``: the study's ``posterior`` section (``likelihood``,
    ``walkers``, ``steps``, ``burn_in``, ``thin``, ``moves``, ``r_hat_max``, ``ess_min``;
    missing keys take :data:`POSTERIOR_DEFAULTS`); ``nroy`` ``(K, d)``: NROY points (their
    units) to start the walkers from (None: a ball around the box's centre).
    """
    settings = {**POSTERIOR_DEFAULTS, **posterior}
    problem = emulator.problem
    names = list(problem.input_names)
    log_prob = log_posterior_function(
        emulator.predict, problem.observed, np.asarray(measurement_sd, float), problem.lower,
        problem.upper, np.ones(problem.d, bool), np.zeros(problem.d), settings["likelihood"])
    rng = np.random.default_rng(seed)
    if nroy is not None and len(nroy):
        start, start_draws = _start_points(log_prob, np.asarray(nroy, float),
                                           int(settings["walkers"]), rng)
    else:
        start, start_draws = 0.5 * (problem.lower + problem.upper), None
    result = sample_posterior(
        log_prob, start, problem.lower, problem.upper, names, walkers=int(settings["walkers"]),
        steps=int(settings["steps"]), burn_in=int(settings["burn_in"]),
        thin=int(settings["thin"]), seed=seed, start_draws=start_draws,
        moves=settings["moves"])
    diagnostics = diagnostics_table(result.chain, names, float(settings["r_hat_max"]),
                                    float(settings["ess_min"]))
    diagnostics["autocorrelation_steps"] = result.autocorrelation
    draws = pd.DataFrame(result.draws, columns=names)
    _, spread = emulator.predict(result.draws)
    ratio = np.mean(spread / np.asarray(measurement_sd, float), axis=0)
    return EmulatorPosterior(result, diagnostics, draws,
                             dict(zip(problem.output_names, map(float, ratio), strict=True)))


@dataclass
class ShuntPredictive:
    """What :func:`shunt_predictive` returns: ``samples`` (per draw: the estimated inputs,
    the outcomes ``qp_qs_ratio``, ``lv_output_change_percent``,
    ``rv_output_change_percent`` and ``ok``, both 0D runs successful), ``summary`` (median,
    5 % and 95 % quantiles, mean and sd of each outcome over the successful draws:
    :func:`~metacirc.analysis.shunt.outcome_comparison`'s columns), ``pre`` and ``post``
    (the 0D runs without and with the shunt, row for row), ``seconds``."""

    samples: pd.DataFrame
    summary: pd.DataFrame
    pre: pd.DataFrame
    post: pd.DataFrame
    seconds: float


def shunt_predictive(
    draws: pd.DataFrame, pre_model: Any, post_model: Any, fixed: dict[str, float],
    intervention: dict[str, float], n: int, label: str = "history matching (0D)",
) -> ShuntPredictive:
    """The shunt's outcomes at ``n`` evenly spaced rows of ``draws`` on the 0D models.

    ``pre_model``/``post_model``: the pre- and post-intervention models
    (:class:`metacirc.models.base.Model`); ``fixed``: inputs held fixed (``uq.fixed_inputs``);
    ``intervention``: the shunt's inputs (``uq.intervention``); ``label``: the ``method`` of
    the summary rows.
    """
    from metacirc.models.base import OK

    if n < 2:
        raise ValueError(f"config field posterior.predictive_draws: {n} must be >= 2")
    n = min(int(n), len(draws))
    chosen = draws.iloc[np.linspace(0, len(draws) - 1, n).round().astype(int)]
    inputs = chosen.reset_index(drop=True).assign(**fixed)
    started = time.perf_counter()
    pre = pre_model.simulate(inputs).reset_index(drop=True)
    post = post_model.simulate(inputs.assign(**intervention)).reset_index(drop=True)
    seconds = time.perf_counter() - started
    ok = ((pre["status"] == OK) & (post["status"] == OK)).to_numpy()
    outcomes = outcome_samples(pre, post)
    samples = pd.concat([chosen.reset_index(drop=True), outcomes], axis=1)
    samples["ok"] = ok
    summary = outcome_comparison({label: outcomes.loc[ok].reset_index(drop=True)})
    return ShuntPredictive(samples, summary, pre, post, seconds)


@dataclass
class OutputPredictive:
    """What :func:`output_predictive` returns: ``samples`` (per draw: the estimated inputs,
    the matched outputs of the 0D run in their units, ``status``, and ``nonimplausible``,
    whether the run's own outputs are within ``threshold`` σ_obs of every measurement),
    ``summary`` (one row per matched output: the measurement ``value``, its
    ``observation_sd`` σ_obs and ``half_width`` h, the successful ``samples``, the
    predictive ``median``, ``q05``, ``q95``, ``mean``, ``sd``, and ``covered``, whether the
    measurement lies in [q05, q95]), ``nonimplausible_share`` (of the draws) and
    ``seconds`` (the 0D runs')."""

    samples: pd.DataFrame
    summary: pd.DataFrame
    nonimplausible_share: float
    seconds: float


def output_predictive(
    draws: pd.DataFrame, model: Any, fixed: dict[str, float], problem: MatchingProblem,
    half_width: np.ndarray, n: int, threshold: float = 3.0, discrepancy: float = 0.0,
    first_id: int = 0,
) -> OutputPredictive:
    """The posterior predictive of the matched outputs on the entry's 0D model: ``n``
    evenly spaced rows of ``draws`` (the estimated inputs) with ``fixed`` held, run by
    ``model.simulate`` (a :class:`metacirc.models.base.Model`, a user model's included).

    The predictive is of the 0D outputs ``f(x)``, without the measurement error: it says
    where the model can be given the measurements, to set beside them (``half_width`` h:
    the likelihood's measurement sd per output, :func:`half_widths`; ``threshold`` and
    ``discrepancy``: the last wave's implausibility cut-off and model discrepancy, for the
    ``nonimplausible`` column; ``first_id``: the sample id of the first run, the others
    following).
    """
    from metacirc.analysis.history_matching import OK, implausibility, nroy_mask

    if n < 2:
        raise ValueError(f"config field history_matching.posterior.predictive_draws: {n} "
                         "must be >= 2")
    n = min(int(n), len(draws))
    chosen = draws.iloc[np.linspace(0, len(draws) - 1, n).round().astype(int)]
    chosen = chosen.reset_index(drop=True)
    outputs = list(problem.output_names)
    started = time.perf_counter()
    ids = pd.RangeIndex(first_id, first_id + n)
    simulated = model.simulate(chosen.set_axis(ids).assign(**fixed)).reset_index(drop=True)
    seconds = time.perf_counter() - started
    ok = (simulated["status"].astype(str) == OK).to_numpy()
    values = simulated[outputs].to_numpy(float)
    scores = implausibility(problem.observed, values, 0.0, problem.observation_sd,
                            discrepancy * np.abs(problem.observed))
    scores[~ok] = np.inf
    inside = nroy_mask(scores, threshold, "max")
    samples = pd.concat([chosen, simulated[outputs]], axis=1)
    samples["status"] = simulated["status"].astype(str).to_numpy()
    samples["nonimplausible"] = inside
    rows = []
    for k, name in enumerate(outputs):
        good = values[ok, k]
        good = good[np.isfinite(good)]
        q05, median, q95 = (np.quantile(good, [0.05, 0.5, 0.95]) if len(good)
                            else (np.nan, np.nan, np.nan))
        rows.append({
            "output": name, "value": float(problem.observed[k]),
            "observation_sd": float(problem.observation_sd[k]),
            "half_width": float(half_width[k]), "samples": len(good),
            "median": float(median), "q05": float(q05), "q95": float(q95),
            "mean": float(np.mean(good)) if len(good) else np.nan,
            "sd": float(np.std(good, ddof=1)) if len(good) > 1 else np.nan,
            "covered": bool(q05 <= problem.observed[k] <= q95) if len(good) else False,
        })
    return OutputPredictive(samples, pd.DataFrame(rows), float(np.mean(inside)), seconds)
