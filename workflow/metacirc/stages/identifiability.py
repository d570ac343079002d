"""The identifiability of a study entry's inputs on its saved metamodel (rule
``identifiability``): Fisher information at each synthetic inverse case (test samples, as
the inverse check) and profile likelihoods at the first few.

Measurement standard deviations (:func:`output_sigma`): the half-width ``e·|v|`` of each
uniform error of the paper (a Gaussian of that standard deviation), ``e`` from
``uq.measurements`` for the patient's outputs, else ``identifiability.relative_error``; a
signal's samples share ``signal_relative_error`` of the case's peak.
"""

from __future__ import annotations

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
from metacirc.surrogates.base import Surrogate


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
    jac = chunked_jacobian(forward, cases[names].to_numpy(float), surrogate.lower,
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
        row_scaled(forward, sigma[:n_profile], identifiability["profile_starts"],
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


def row_scaled(forward, sigma: np.ndarray, starts: int, n_profiled: int, points: int):
    """``forward`` divided by each problem's own σ, for :func:`profile_likelihood`'s row
    layout (problem, profiled input, grid point, start): targets are then divided by σ too
    and the solver's output scale is 1."""
    import tensorflow as tf  # here, not at the top: keeps TensorFlow out of import time

    per_row = np.repeat(np.atleast_2d(sigma), n_profiled * points * starts, axis=0)
    inv = tf.constant(1.0 / per_row, tf.float32)

    def scaled(x):
        return tf.cast(forward(x), tf.float32) * inv

    return scaled


def chunked_jacobian(forward, x: np.ndarray, lower: np.ndarray, upper: np.ndarray,
                      sigma: np.ndarray, chunk: int = 200) -> np.ndarray:
    """:func:`jacobian` in chunks of rows (bounded memory for a signal's Jacobian)."""
    parts = [jacobian(forward, x[k:k + chunk], lower, upper, sigma[k:k + chunk])
             for k in range(0, len(x), chunk)]
    return np.concatenate(parts, axis=0)


