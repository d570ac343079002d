"""Model 3's clinical inverse problem on its saved metamodel (rule ``clinical_inverse``).

The clinically measured inputs (the truth with a uniform relative error) as measurements:
by default estimated with a Gaussian prior term each (``treatment: prior``), or held at
their measured values (``held``), the others estimated from the signal; the stenosis error
by severity band, the stenosis profile per case and from which severity on the profiles
identify it. Measurement standard deviations of the signal as the identifiability's
(:func:`metacirc.stages.identifiability.output_sigma`).
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd

from metacirc.analysis.identifiability import (
    Profiles,
    SeverityIdentifiability,
    profile_likelihood,
    severity_band,
    severity_band_labels,
    severity_identifiability,
)
from metacirc.analysis.inverse import solve_inverse
from metacirc.stages.identifiability import output_sigma, row_scaled
from metacirc.surrogates.base import Surrogate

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
    import tensorflow as tf  # here, not at the top: keeps TensorFlow out of import time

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
    fit = solve_inverse(row_scaled(forward, sigma, settings["starts"], 1, 1), targets / sigma,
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
        row_scaled(forward, sigma[picked], p_starts, 1, points),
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
