"""The patient's Bayesian posterior, the identifiability of a study entry's inputs, and
Model 3's clinical inverse problem, on saved metamodels.

* :func:`patient_posterior`: the PAH patient's eight pre-intervention inputs (those the UQ
  estimates) from Table patdata by emcee through the pre-intervention metamodel, started at
  the maximum a posteriori (MAP) estimate found by the batched Adam; the posterior
  predictive of the shunt's outcomes through the post-intervention NN and the 0D model;
  the Fisher information and the profile likelihoods at the MAP estimate.
* :func:`entry_identifiability`: Fisher information at each synthetic inverse case (test
  samples, as the inverse check) and profile likelihoods at the first few.
* :func:`clinical_inverse`: Model 3 with the clinically measured inputs (the truth with a
  uniform relative error) as measurements: by default estimated with a Gaussian prior
  term each (``treatment: prior``), or held at their measured values (``held``), the
  others estimated from the signal; the stenosis error by severity band, the stenosis
  profile per case and from which severity on the profiles identify it.

Measurement standard deviations (the likelihood's and the Fisher information's): the
half-width ``e·|v|`` of each uniform error of the paper (a Gaussian of that standard
deviation), ``e`` from ``uq.measurements`` for the patient's outputs, else
``identifiability.relative_error``; a signal's samples share ``signal_relative_error`` of
the case's peak.
"""

from __future__ import annotations

import itertools
import logging
import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd

from metacirc.analysis.identifiability import (
    Profiles,
    SeverityIdentifiability,
    combination_text,
    fisher_information,
    fisher_summary,
    identifiability_table,
    jacobian,
    profile_likelihood,
    severity_band,
    severity_band_labels,
    severity_identifiability,
)
from metacirc.analysis.inverse import solve_inverse
from metacirc.analysis.posterior import (
    PosteriorResult,
    Predictor,
    diagnostics_table,
    log_posterior_function,
    outcome_samples,
    sample_posterior,
)
from metacirc.models.base import OK, Model
from metacirc.surrogates.base import Surrogate

log = logging.getLogger(__name__)


def measurement_sigma(uq: dict[str, Any]) -> tuple[list[str], np.ndarray, np.ndarray]:
    """Names, values and half-widths ``e·|v|`` of the patient's measurements (``uq``)."""
    names = list(uq["measurements"])
    values = np.array([float(uq["measurements"][k]["value"]) for k in names])
    half = np.array([float(uq["measurements"][k]["relative_error"]) for k in names]) * np.abs(
        values)
    return names, values, half


#: Forward passes of the sampler's predictors: ``numpy`` (the networks' weights in
#: :mod:`metacirc.surrogates.numpy_forward`, float32 arithmetic as trained: no per-call
#: TensorFlow dispatch) or ``tensorflow`` (one compiled call).
PREDICTOR_BACKENDS = ("numpy", "tensorflow")


def _checked_backend(backend: str) -> None:
    if backend not in PREDICTOR_BACKENDS:
        raise ValueError(f"predictor backend {backend!r} is not one of {list(PREDICTOR_BACKENDS)}")


def network_predictor(surrogate: Surrogate, columns: Sequence[str],
                      backend: str = "numpy") -> Predictor:
    """Batched prediction of ``columns`` with zero emulator standard deviation: a NumPy
    forward pass where the surrogate is a plain dense network (``backend="numpy"``), else
    its compiled TensorFlow forward map."""
    from metacirc.surrogates.numpy_forward import network_forward, supports_numpy_forward

    _checked_backend(backend)
    index = [surrogate.output_names.index(c) for c in columns]
    if backend == "numpy" and supports_numpy_forward(surrogate):
        forward_np = network_forward(surrogate, np.float32)

        def predict_numpy(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
            mean = forward_np(x)[:, index]
            return mean, np.zeros_like(mean)

        return predict_numpy
    import tensorflow as tf

    forward = surrogate.tensorflow_forward()
    compiled = tf.function(lambda x: tf.gather(forward(x), index, axis=1),
                           reduce_retracing=True)

    def predict(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        mean = compiled(tf.constant(x, tf.float32)).numpy().astype(float)
        return mean, np.zeros_like(mean)

    return predict


def ensemble_predictor(surrogate: Surrogate, columns: Sequence[str],
                       backend: str = "numpy") -> Predictor:
    """Mean and calibrated predictive standard deviation of ``columns`` of a metamodel with
    its own spread (``has_std``, e.g. ``nn_ensemble``): its NumPy forward pass where it has
    one (:meth:`~metacirc.surrogates.base.Surrogate.numpy_predictor`, ``backend="numpy"``;
    an ensemble of dense networks: all members at once), else its compiled call
    (:meth:`~metacirc.surrogates.base.Surrogate.batched_predictor`), else through the
    surrogate's tables."""
    _checked_backend(backend)
    names = surrogate.input_names
    index = [surrogate.output_names.index(c) for c in columns]
    compiled = surrogate.numpy_predictor(np.float32) if backend == "numpy" else None
    if compiled is None:  # e.g. one TensorFlow call for all members
        compiled = surrogate.batched_predictor()
    if compiled is not None:

        def predict_compiled(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
            mean, std = compiled(x)
            return mean[:, index], std[:, index]

        return predict_compiled

    def predict(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        table = pd.DataFrame(x, columns=names)
        return (surrogate.predict(table)[list(columns)].to_numpy(float),
                surrogate.predict_std(table)[list(columns)].to_numpy(float))

    return predict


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
    import tensorflow as tf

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


def two_step_outcomes(predictions: pd.DataFrame) -> dict[str, pd.DataFrame]:
    """The two-step Monte Carlo's per-sample outcomes from ``patient_uq``'s predictions table
    (columns ``nn_*``, ``0d_*``, ``pre_0d_*``), rows whose 0D runs succeeded."""
    ok = ((predictions["0d_status"] == OK) & (predictions["pre_0d_status"] == OK)).to_numpy()
    pre = predictions.loc[ok].filter(like="pre_0d_").rename(columns=lambda c: c[7:])
    nn = predictions.loc[ok].filter(regex="^nn_").rename(columns=lambda c: c[3:])
    zero_d = predictions.loc[ok].filter(regex="^0d_").rename(columns=lambda c: c[3:])
    return {"two-step MC (NN)": outcome_samples(pre, nn),
            "two-step MC (0D)": outcome_samples(pre, zero_d)}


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


def output_sigma(targets: np.ndarray, outputs: Sequence[str], train: np.ndarray,
                 uq: dict[str, Any], identifiability: dict[str, Any], signal: bool) -> np.ndarray:
    """Measurement standard deviations ``(P, m)`` of each case's outputs (module docstring);
    a scalar output's value is floored at a tenth of its mean training magnitude."""
    targets = np.atleast_2d(np.asarray(targets, float))
    if signal:
        peak = np.max(np.abs(targets), axis=1, keepdims=True)
        return np.broadcast_to(identifiability["signal_relative_error"] * peak,
                               targets.shape).copy()
    errors = np.array([float(uq["measurements"][k]["relative_error"])
                       if k in uq["measurements"] else identifiability["relative_error"]
                       for k in outputs])
    floor = 0.1 * np.mean(np.abs(train), axis=0)
    return errors[None, :] * np.maximum(np.abs(targets), np.maximum(floor, 1e-12)[None, :])


@dataclass
class EntryIdentifiability:
    table: pd.DataFrame
    fisher: pd.DataFrame
    profiles: Profiles
    profile_cases: pd.DataFrame
    seconds: dict[str, float]


def entry_identifiability(
    surrogate: Surrogate,
    train: pd.DataFrame,
    test: pd.DataFrame,
    uq: dict[str, Any],
    identifiability: dict[str, Any],
    solver: dict[str, Any],
    seed: int,
) -> EntryIdentifiability:
    """Fisher information at the first ``identifiability.cases`` test samples (their true
    inputs) and profile likelihoods at the first ``profile_cases`` of them (targets: their
    simulated outputs); every input estimated."""
    names = surrogate.input_names
    outputs = surrogate.output_names
    signal = surrogate.signal
    cases = test.iloc[: min(identifiability["cases"], len(test))].reset_index(drop=True)
    targets = cases[outputs].to_numpy(float)
    sigma = output_sigma(targets, outputs, train[outputs].to_numpy(float), uq, identifiability,
                         signal)
    forward = surrogate.tensorflow_forward()
    start = time.perf_counter()
    jac = _chunked_jacobian(forward, cases[names].to_numpy(float), surrogate.lower,
                            surrogate.upper, sigma)
    summary = fisher_summary(fisher_information(jac))
    seconds = {"fisher": time.perf_counter() - start}
    smallest = pd.DataFrame({
        "sample_id": cases["sample_id"] if "sample_id" in cases else np.arange(len(cases)),
        "smallest_eigenvalue": summary.eigenvalues[:, 0],
        "second_eigenvalue": summary.eigenvalues[:, 1] if len(names) > 1 else np.nan,
        "largest_eigenvalue": summary.eigenvalues[:, -1],
        "smallest_combination": [combination_text(summary.eigenvectors[b, :, 0], names)
                                 for b in range(len(cases))],
        "second_combination": [combination_text(summary.eigenvectors[b, :, 1], names)
                               if len(names) > 1 else "" for b in range(len(cases))],
        **{f"crlb_sd_percent_{n}": 100.0 * summary.crlb[:, k] for k, n in enumerate(names)},
    })  # fmt: skip
    n_profile = min(int(identifiability["profile_cases"]), len(cases))
    profiles = profile_likelihood(
        _row_scaled(forward, sigma[:n_profile], identifiability["profile_starts"],
                    len(names), identifiability["profile_points"]),
        targets[:n_profile] / sigma[:n_profile], np.ones(len(outputs)), surrogate.lower,
        surrogate.upper, points=identifiability["profile_points"],
        solver={**solver, "starts": identifiability["profile_starts"],
                "iterations": identifiability["profile_iterations"]}, seed=seed,
    )  # fmt: skip
    seconds["profiles"] = profiles.seconds
    widths = profiles.interval_width_percent()
    table = identifiability_table(names, widths, summary.crlb,
                                  identifiability["identifiable_width"])
    profile_cases = cases.iloc[:n_profile][["sample_id", *names]] if "sample_id" in cases \
        else cases.iloc[:n_profile][names]
    return EntryIdentifiability(table, smallest, profiles, profile_cases, seconds)


def _row_scaled(forward, sigma: np.ndarray, starts: int, n_profiled: int, points: int):
    """``forward`` divided by each problem's own σ, for :func:`profile_likelihood`'s row
    layout (problem, profiled input, grid point, start): targets are then divided by σ too
    and the solver's output scale is 1."""
    import tensorflow as tf

    per_row = np.repeat(np.atleast_2d(sigma), n_profiled * points * starts, axis=0)
    inv = tf.constant(1.0 / per_row, tf.float32)

    def scaled(x):
        return tf.cast(forward(x), tf.float32) * inv

    return scaled


def _chunked_jacobian(forward, x: np.ndarray, lower: np.ndarray, upper: np.ndarray,
                      sigma: np.ndarray, chunk: int = 200) -> np.ndarray:
    """:func:`jacobian` in chunks of rows (bounded memory for a signal's Jacobian)."""
    parts = [jacobian(forward, x[k:k + chunk], lower, upper, sigma[k:k + chunk])
             for k in range(0, len(x), chunk)]
    return np.concatenate(parts, axis=0)


#: How the clinically measured inputs enter Model 3's clinical inverse problem
#: (``identifiability.clinical.treatment``): ``prior`` estimates them with a Gaussian prior
#: term around the measured value, ``held`` holds them at the measured value.
CLINICAL_TREATMENTS = ("prior", "held")


@dataclass
class ClinicalInverse:
    estimates: pd.DataFrame
    bands: pd.DataFrame
    profiles: Profiles
    profile_table: pd.DataFrame
    severity: SeverityIdentifiability
    seconds: dict[str, float]


def measured_inputs(truth: np.ndarray, names: Sequence[str], errors: dict[str, float],
                    rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Columns ``(h,)`` of the clinically measured inputs (the keys of ``errors``, in their
    order) and their measured values ``(P, h)``: the truth times ``1 + e·U``, ``U``
    uniform on [-1, 1], one draw per case and input from ``rng`` (not clipped to bounds)."""
    truth = np.atleast_2d(np.asarray(truth, float))
    columns = np.array([list(names).index(n) for n in errors], dtype=int)
    measured = np.empty((truth.shape[0], columns.size))
    for j, (k, error) in enumerate(zip(columns, errors.values(), strict=True)):
        measured[:, j] = truth[:, k] * (1.0 + float(error) * rng.uniform(-1.0, 1.0, len(truth)))
    return columns, measured


def measurement_prior_sigma(measured: np.ndarray, errors: Sequence[float]) -> np.ndarray:
    """Standard deviation ``(P, h)`` of each measured input's Gaussian prior term, in the
    input's unit: ``σ = e·|x_measured|/√3``, the standard deviation of the uniform relative
    error ``e·U`` (``U`` on [-1, 1]) of the measurement, taken about the measured value (the
    truth is unknown). The Gaussian of the error's own variance, not of its half-width:
    the half-width would weigh a measurement √3 times less than its actual spread."""
    errors = np.asarray(errors, float).reshape(1, -1)
    measured = np.atleast_2d(np.asarray(measured, float))
    sigma = errors * np.abs(measured) / np.sqrt(3.0)
    if not (np.isfinite(sigma).all() and (sigma > 0).all()):
        raise ValueError("config field identifiability.clinical.held: a measured input's prior "
                         "needs a positive relative error and a non-zero measured value")
    return sigma


def with_measured_inputs(forward, columns: Sequence[int]):
    """``forward`` with the measured inputs appended as outputs: ``x -> [ŷ(x), x[:, columns]]``.

    With those outputs' targets the measured values and their σ the prior's
    (:func:`measurement_prior_sigma`), the misfit of :func:`solve_inverse` gains the prior
    term ``Σ_i ((x_i − x_i,measured)/σ_i)²``: the measured inputs are estimated, not held.
    """
    import tensorflow as tf

    index = tf.constant(np.asarray(columns, dtype=np.int32))

    def extended(x):
        x = tf.cast(x, tf.float32)
        return tf.concat([tf.cast(forward(x), tf.float32), tf.gather(x, index, axis=1)], axis=1)

    return extended


def clinical_inverse(
    surrogate: Surrogate,
    train: pd.DataFrame,
    test: pd.DataFrame,
    uq: dict[str, Any],
    identifiability: dict[str, Any],
    clinical: dict[str, Any],
    solver: dict[str, Any],
    seed: int,
    free_errors: pd.DataFrame | None = None,
) -> ClinicalInverse:
    """Model 3's clinical inverse problem (module docstring).

    ``clinical``: ``held`` (measured input -> relative error ``e`` of its measurement: the
    measured value is the truth times ``1 + e·U``, :func:`measured_inputs`), ``treatment``
    (``prior``: every input estimated, each measured one with the Gaussian prior term of
    :func:`with_measured_inputs` and :func:`measurement_prior_sigma` in the misfit;
    ``held``: the measured inputs held at their measured values clipped to the bounds),
    ``target`` (the input of the band table, the stenosis), ``bands`` (edges of the
    severity bands of the error table), ``severity_bands`` (finer edges of the profiles'
    severity table, :func:`severity_identifiability`), ``profile_cases_per_band`` (the
    first cases of every severity band whose target is profiled), ``starts``.
    ``free_errors``: the inverse check's estimates (``<target>_reference``,
    ``<target>_error_percent``), all inputs free, shown beside by band.
    """
    names = surrogate.input_names
    outputs = surrogate.output_names
    target = clinical["target"]
    treatment = clinical.get("treatment", "prior")
    if treatment not in CLINICAL_TREATMENTS:
        raise ValueError(f"config field identifiability.clinical.treatment: {treatment!r} is "
                         f"not one of {list(CLINICAL_TREATMENTS)}")
    for field in ("bands", "severity_bands"):
        edges = [float(e) for e in clinical[field]]
        if len(edges) < 2 or any(b <= a for a, b in itertools.pairwise(edges)):
            raise ValueError(f"config field identifiability.clinical.{field}: {edges} must be "
                             "at least 2 ascending edges")
    unknown = [n for n in [*clinical["held"], target] if n not in names]
    if unknown:
        raise ValueError(f"config field identifiability.clinical: inputs {unknown} are not "
                         f"inputs of the {surrogate.method_name} metamodel; its inputs are "
                         f"{names}")
    cases = test.iloc[: min(identifiability["cases"], len(test))].reset_index(drop=True)
    truth = cases[names].to_numpy(float)
    targets = cases[outputs].to_numpy(float)
    sigma = output_sigma(targets, outputs, train[outputs].to_numpy(float), uq, identifiability,
                         surrogate.signal)
    columns, measured = measured_inputs(truth, names, clinical["held"],
                                        np.random.default_rng(seed))
    forward = surrogate.tensorflow_forward()
    estimate = np.ones(len(names), bool)
    held = None
    if treatment == "held":
        estimate[columns] = False
        held = truth.copy()
        held[:, columns] = np.clip(measured, surrogate.lower[columns], surrogate.upper[columns])
    else:  # the measured inputs' prior terms as extra outputs of the scaled forward map
        forward = with_measured_inputs(forward, columns)
        sigma = np.hstack([sigma, measurement_prior_sigma(measured,
                                                          list(clinical["held"].values()))])
        targets = np.hstack([targets, measured])
    terms = sigma.shape[1]
    mask = None if estimate.all() else estimate
    settings = {**solver, "starts": int(clinical["starts"])}
    fit = solve_inverse(_row_scaled(forward, sigma, settings["starts"], 1, 1), targets / sigma,
                        surrogate.lower, surrogate.upper, np.ones(terms), estimate=mask,
                        fixed_values=held, seed=seed, **settings)
    k = names.index(target)
    width = surrogate.upper - surrogate.lower
    error = 100.0 * (fit.estimates - truth) / width
    estimates = pd.DataFrame({"sample_id": cases.get("sample_id", pd.Series(range(len(cases)))),
                              "treatment": treatment,
                              "chi2": fit.misfit.min(axis=1) * terms})
    for j, name in enumerate(names):
        estimates[name] = fit.estimates[:, j]
        estimates[f"{name}_reference"] = truth[:, j]
        estimates[f"{name}_error_percent"] = error[:, j]
        estimates[f"{name}_measured"] = measured[:, list(columns).index(j)] if j in columns \
            else np.nan
        estimates[f"{name}_held"] = not estimate[j]
    edges = list(clinical["bands"])
    estimates["band"] = severity_band(truth[:, k], edges)
    rows = []
    for label in severity_band_labels(edges):
        here = (estimates["band"] == label).to_numpy()
        row = {"band": label, "treatment": treatment, "cases": int(here.sum()),
               "clinical_mean_abs_error_percent": float(np.abs(error[here, k]).mean())
               if here.any() else np.nan,
               "clinical_max_abs_error_percent": float(np.abs(error[here, k]).max())
               if here.any() else np.nan}
        if free_errors is not None:
            free_band = severity_band(free_errors[f"{target}_reference"].to_numpy(float), edges)
            chosen = free_errors.loc[free_band == label, f"{target}_error_percent"].abs()
            row["all_free_mean_abs_error_percent"] = float(chosen.mean()) if len(chosen) \
                else np.nan
            row["all_free_cases"] = len(chosen)
        rows.append(row)
    bands = pd.DataFrame(rows)

    # the target's profile at the first cases of every finer severity band
    fine = list(clinical["severity_bands"])
    fine_band = severity_band(truth[:, k], fine)
    per_band = int(clinical["profile_cases_per_band"])
    picked = np.concatenate([np.flatnonzero(fine_band == label)[:per_band]
                             for label in severity_band_labels(fine)]).astype(int)
    if picked.size == 0:
        raise ValueError("config field identifiability.cases: no test case falls in any band "
                         f"of identifiability.clinical.severity_bands {fine}")
    profiled = np.zeros(len(names), bool)
    profiled[k] = True
    points = int(identifiability["profile_points"])
    p_starts = int(identifiability["profile_starts"])
    profiles = profile_likelihood(
        _row_scaled(forward, sigma[picked], p_starts, 1, points),
        targets[picked] / sigma[picked], np.ones(terms), surrogate.lower, surrogate.upper,
        points=points, profiled=profiled, estimate=mask,
        fixed_values=None if held is None else held[picked],
        solver={**solver, "starts": p_starts,
                "iterations": identifiability["profile_iterations"]}, seed=seed,
    )  # fmt: skip
    widths = profiles.interval_width_percent()[:, k]
    threshold_width = float(identifiability["identifiable_width"])
    profile_table = pd.DataFrame({
        "sample_id": estimates["sample_id"].to_numpy()[picked],
        "band": estimates["band"].to_numpy()[picked],
        "severity_band": fine_band[picked],
        f"{target}_reference": truth[picked, k],
        "profile_width_95_percent": widths,
        "identifiable": widths <= threshold_width,
    })  # fmt: skip
    severity = severity_identifiability(truth[picked, k], widths, fine, threshold_width)
    severity.table.insert(1, "treatment", treatment)
    return ClinicalInverse(estimates, bands, profiles, profile_table, severity,
                           {"inverse": fit.seconds, "profiles": profiles.seconds})
