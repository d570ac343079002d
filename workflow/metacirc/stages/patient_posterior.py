"""The PAH patient's Bayesian posterior on saved metamodels (rule ``patient_posterior``).

The patient's eight pre-intervention inputs (those the UQ estimates) from Table patdata by
emcee through the pre-intervention metamodel, started at the maximum a posteriori (MAP)
estimate found by the batched Adam; the posterior predictive of the shunt's outcomes
(:mod:`metacirc.analysis.shunt`) through the post-intervention NN and the 0D model; the
Fisher information and the profile likelihoods at the MAP estimate.

Measurement standard deviations (the likelihood's and the Fisher information's): the
half-width ``e·|v|`` of each uniform error of the paper (a Gaussian of that standard
deviation), ``e`` from ``uq.measurements``.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd

from metacirc.analysis.identifiability import (
    Profiles,
    combination_text,
    fisher_information,
    fisher_summary,
    identifiability_table,
    jacobian,
    profile_likelihood,
)
from metacirc.analysis.inverse import solve_inverse
from metacirc.analysis.posterior import (
    PosteriorResult,
    diagnostics_table,
    log_posterior_function,
    sample_posterior,
)
from metacirc.analysis.shunt import outcome_samples
from metacirc.models.base import OK, Model
from metacirc.surrogates.base import Surrogate
from metacirc.surrogates.predictors import ensemble_predictor, network_predictor

log = logging.getLogger(__name__)


def measurement_sigma(uq: dict[str, Any]) -> tuple[list[str], np.ndarray, np.ndarray]:
    """Names, values and half-widths ``e·|v|`` of the patient's measurements (``uq``)."""
    names = list(uq["measurements"])
    values = np.array([float(uq["measurements"][k]["value"]) for k in names])
    half = np.array([float(uq["measurements"][k]["relative_error"]) for k in names]) * np.abs(
        values)
    return names, values, half


@dataclass
class PatientPosterior:
    """What :func:`patient_posterior` computes (physical units throughout)."""

    result: PosteriorResult
    diagnostics: pd.DataFrame
    draws: pd.DataFrame
    predictive: pd.DataFrame
    fisher: pd.DataFrame
    identifiability: pd.DataFrame
    profiles: Profiles
    emulator: str
    seconds: dict[str, float]


def patient_posterior(
    pre_nn: Surrogate,
    emulator: Surrogate,
    post_nn: Surrogate,
    pre_model: Model,
    post_model: Model,
    uq: dict[str, Any],
    posterior: dict[str, Any],
    identifiability: dict[str, Any],
    solver: dict[str, Any],
    seed: int,
    two_step_estimates: pd.DataFrame | None = None,
) -> PatientPosterior:
    """Posterior, posterior predictive and identifiability of the patient (module docstring).

    ``pre_nn``: the differentiable pre-intervention NN (MAP, Fisher, profiles); ``emulator``:
    the metamodel of the likelihood (the same NN, or an ensemble with its own spread when
    ``posterior.emulator_variance``); ``posterior``/``identifiability``: the study's
    sections; ``solver``: ``solve_inverse``'s keyword arguments; ``two_step_estimates``: the
    two-step Monte Carlo's estimates, the walkers' start with ``posterior.start: two_step``.
    """
    names = pre_nn.input_names
    measured, values, half = measurement_sigma(uq)
    estimate = np.array([n not in uq["fixed_inputs"] for n in names])
    fixed = np.array([uq["fixed_inputs"].get(n, low) for n, low in
                      zip(names, pre_nn.lower, strict=True)])
    estimated = [n for n, e in zip(names, estimate, strict=True) if e]
    columns = [pre_nn.output_names.index(k) for k in measured]
    import tensorflow as tf  # here, not at the top: keeps TensorFlow out of import time

    full = pre_nn.tensorflow_forward()

    def forward(x):
        return tf.gather(full(x), columns, axis=1)

    seconds: dict[str, float] = {}
    map_fit = solve_inverse(forward, values[None, :], pre_nn.lower, pre_nn.upper, half,
                            estimate=estimate, fixed_values=fixed, seed=seed, **solver)
    x_map = map_fit.estimates[0]
    seconds["map"] = map_fit.seconds
    use_std = bool(posterior["emulator_variance"]) and emulator.has_std
    predict = (ensemble_predictor(emulator, measured) if use_std
               else network_predictor(pre_nn, measured))
    log_prob = log_posterior_function(predict, values, half, pre_nn.lower, pre_nn.upper,
                                      estimate, fixed, posterior["likelihood"])
    result = sample_posterior(
        log_prob, x_map[estimate], pre_nn.lower[estimate], pre_nn.upper[estimate], estimated,
        walkers=posterior["walkers"], steps=posterior["steps"], burn_in=posterior["burn_in"],
        thin=posterior["thin"], seed=seed, moves=posterior["moves"],
        start_draws=(two_step_estimates[estimated].to_numpy(float)
                     if posterior["start"] == "two_step" and two_step_estimates is not None
                     else None),
    )  # fmt: skip
    seconds["sampler"] = result.seconds
    log.info("emcee: %d walkers x %d steps in %.1f s, acceptance %.2f", posterior["walkers"],
             posterior["steps"], result.seconds, float(result.acceptance.mean()))
    diagnostics = diagnostics_table(result.chain, estimated, posterior["r_hat_max"],
                                    posterior["ess_min"])
    diagnostics["autocorrelation_steps"] = result.autocorrelation
    diagnostics["map_estimate"] = x_map[estimate]
    draws = pd.DataFrame(result.draws, columns=estimated)

    # posterior predictive at evenly spaced draws, with the shunt
    n = min(int(posterior["predictive_draws"]), len(draws))
    chosen = draws.iloc[np.linspace(0, len(draws) - 1, n).round().astype(int)]
    inputs = pd.DataFrame(np.tile(fixed, (n, 1)), columns=names)
    inputs[estimated] = chosen.to_numpy()
    post_inputs = inputs.assign(**uq["intervention"])
    start = time.perf_counter()
    post_pred_nn = post_nn.predict(post_inputs[post_nn.input_names])
    post_0d = post_model.simulate(post_inputs)
    pre_0d = pre_model.simulate(inputs)
    seconds["predictive_0d_and_nn"] = time.perf_counter() - start
    ok = ((post_0d["status"] == OK) & (pre_0d["status"] == OK)).to_numpy()
    log.info("posterior predictive: %d of %d 0D runs ok", int(ok.sum()), n)
    nn_outcomes = outcome_samples(pre_0d, post_pred_nn)
    zero_d = outcome_samples(pre_0d, post_0d)
    predictive = pd.concat([inputs[estimated].reset_index(drop=True),
                            nn_outcomes.add_prefix("nn_"), zero_d.add_prefix("0d_")], axis=1)
    predictive["ok"] = ok

    # identifiability at the MAP estimate: Fisher information and profiles
    sigma = half
    jac = jacobian(forward, x_map[None, :], pre_nn.lower, pre_nn.upper, sigma)[:, :, estimate]
    summary = fisher_summary(fisher_information(jac))
    fisher = fisher_table(summary, estimated)
    profiles = profile_likelihood(
        forward, values[None, :], sigma, pre_nn.lower, pre_nn.upper,
        points=identifiability["profile_points"], estimate=estimate, fixed_values=fixed,
        solver={**solver, "starts": identifiability["profile_starts"],
                "iterations": identifiability["profile_iterations"]}, seed=seed,
    )  # fmt: skip
    seconds["profiles"] = profiles.seconds
    widths = profiles.interval_width_percent()
    table = identifiability_table(names, widths, None, identifiability["identifiable_width"],
                                  profiled=estimate)
    table = table[table["profiled"]].reset_index(drop=True)
    table["crlb_sd_percent"] = 100.0 * summary.crlb[0]
    table["posterior_sd_percent"] = 100.0 * draws.std(ddof=1).to_numpy() / (
        pre_nn.upper[estimate] - pre_nn.lower[estimate])
    return PatientPosterior(result, diagnostics, draws, predictive, fisher, table, profiles,
                            emulator.method_name if use_std else pre_nn.method_name, seconds)


def fisher_table(summary, names: Sequence[str], case: Sequence[Any] | None = None
                 ) -> pd.DataFrame:
    """One row per case and eigenvalue (ascending): the eigenvalue and its input combination
    (range-scaled inputs)."""
    rows = []
    B, d = summary.eigenvalues.shape
    for b in range(B):
        for j in range(d):
            rows.append({"case": b if case is None else case[b], "rank": j,
                         "eigenvalue": float(summary.eigenvalues[b, j]),
                         "combination": combination_text(summary.eigenvectors[b, :, j], names),
                         **{f"v_{n}": float(summary.eigenvectors[b, k, j])
                            for k, n in enumerate(names)}})
    return pd.DataFrame(rows)


