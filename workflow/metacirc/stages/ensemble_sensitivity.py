"""Sobol' indices with emulator uncertainty: every member of the NN ensemble on one
Saltelli design, an interval per (output, input), checked against the 0D model's indices.

Each member's first-order and total indices come from the same design as the single NN's
(``sensitivity.nn_base_samples`` base samples, the sensitivity seed), with SALib's
bootstrap half-width; :func:`metacirc.analysis.sobol.ensemble_sobol` turns them into an
interval per (output, input) (the 2.5-97.5 % quantiles over members of index ∓ its
half-width). The check: the share of (output, input) pairs whose 0D-direct ``ST`` lies
inside the ensemble interval, *strict*, and *widened* by the 0D estimate's own bootstrap
half-width on either side (the 0D reference is itself an estimate: from the study's
design, N = ``base_samples``, minus the blocks that hold a failed run).

Limits of the 0D reference: its design is small (Model 1 keeps 772 of its 1,024 blocks),
so its ``ST`` carries a bootstrap half-width of a few hundredths; and it covers the whole
input box while the metamodels were trained on the physiological part of it (where
``filter.train_on`` is physiological), so part of a disagreement is extrapolation.
Pairs whose index is undefined (an output constant on the design) are left out.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd

from metacirc.analysis.sobol import coverage, ensemble_sobol
from metacirc.surrogates.base import Surrogate

log = logging.getLogger(__name__)


@dataclass
class EnsembleSensitivity:
    """The ensemble's interval table beside the 0D indices, and the coverage summary."""

    table: pd.DataFrame
    summary: dict[str, Any]


def _member_function(member: Surrogate, names: list[str]):
    def predict(values: np.ndarray) -> np.ndarray:
        return member.predict(pd.DataFrame(values, columns=names)).to_numpy()

    return predict


def ensemble_sensitivity(
    problem: Mapping[str, Any],
    output_names: Sequence[str],
    members: list[Surrogate],
    zero_d: pd.DataFrame,
    settings: dict[str, Any],
    seed: int,
) -> EnsembleSensitivity:
    """Indices of every member, their interval, and the 0D comparison.

    ``problem``: the SALib problem of the model's sampled inputs (physical bounds);
    ``output_names``: the scalar outputs the members predict (in their order);
    ``zero_d``: the 0D indices (``output, input, S1, ST, ST_conf``);
    ``settings``: ``nn_base_samples``, ``bootstrap_resamples``, ``conf_level``.
    """
    names = list(problem["names"])
    start = time.perf_counter()
    table = ensemble_sobol(
        [_member_function(m, names) for m in members], problem, settings["nn_base_samples"],
        seed, output_names=list(output_names), conf_level=settings["conf_level"],
        num_resamples=settings["bootstrap_resamples"],
    )  # fmt: skip
    seconds = time.perf_counter() - start
    reference = zero_d[["output", "input", "S1", "ST", "ST_conf"]].rename(
        columns={"S1": "S1_0d", "ST": "ST_0d", "ST_conf": "ST_0d_conf"}
    )
    table = table.merge(reference, on=["output", "input"], how="left")
    defined = table[["ST_low", "ST_high", "ST_0d"]].notna().all(axis=1)
    conf = table["ST_0d_conf"].fillna(0.0)
    table["inside"] = defined & table["ST_0d"].between(table["ST_low"], table["ST_high"])
    table["inside_widened"] = defined & (table["ST_0d"] + conf >= table["ST_low"]) & (
        table["ST_0d"] - conf <= table["ST_high"]
    )
    kept = table[defined]
    share = share_widened = float("nan")
    if not kept.empty:
        check = kept[["output", "input", "ST_0d"]].rename(columns={"ST_0d": "ST"})
        share = coverage(check, kept)
        widened = kept.assign(ST_low=kept["ST_low"] - kept["ST_0d_conf"].fillna(0.0),
                              ST_high=kept["ST_high"] + kept["ST_0d_conf"].fillna(0.0))
        share_widened = coverage(check, widened)
    summary = {
        "members": len(members),
        "base_samples": int(settings["nn_base_samples"]),
        "pairs": len(table),
        "pairs_compared": len(kept),
        "coverage_strict": share,
        "coverage_widened": share_widened,
        "mean_interval_width": float((kept["ST_high"] - kept["ST_low"]).mean()),
        "mean_0d_half_width": float(kept["ST_0d_conf"].mean()),
    }
    # the time goes to the log (and the job's benchmark file), not into the summary, which
    # is the same file for the same config
    log.info("ensemble Sobol' in %.1f s: %s", seconds, summary)
    return EnsembleSensitivity(table, summary)
