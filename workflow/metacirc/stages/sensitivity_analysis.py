"""Sobol' indices of a study entry three ways, side by side (the paper's fig "test").

- ``0d``: straight from the Saltelli design the study simulated (``design.parquet`` keeps
  SALib's row order); a failed run drops its whole base-sample block, and the number of
  blocks lost is reported;
- a sampled metamodel (``nn``): on the full-size metamodel with a much larger Saltelli
  design (``(d+2)N`` predictions, seconds);
- a metamodel with analytic indices (``analytic_sobol`` in its registry entry: ``pce``):
  from the full-size expansion's coefficients.

Each metamodel's rows are labelled with its method name. For a model with a signal
(Model 3), the indices of every time sample too: ``0d`` from the simulated signals and
the signal metamodel's (``lstm``, else ``nn_signal``), labelled with its name.
The 0D indices need a Saltelli design: an entry whose design is a point set (``sobol``,
``lhs``) has none, and the metamodels' indices stand (the PCE's from its coefficients),
their agreement then measured against the PCE's.
The 0D indices are those of the model over the whole input box (every converged run);
the metamodels were trained on the study's training pool (``filter.train_on``), so where
that pool is the physiological subset, the metamodels extrapolate to the rest of the box.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd

from metacirc.analysis.sobol import sobol_from_design, sobol_from_pce, sobol_indices
from metacirc.parameters import ParameterSpace
from metacirc.surrogates.base import Surrogate
from metacirc.surrogates.registry import METHODS

log = logging.getLogger(__name__)


@dataclass
class SensitivityResult:
    """The long table of every source, the signal's table (or None), and block counts."""

    table: pd.DataFrame
    signal_table: pd.DataFrame | None
    blocks: dict[str, int]
    seconds: dict[str, float]


def _predictor(surrogate: Surrogate, names: list[str]):
    def predict(values: np.ndarray) -> np.ndarray:
        return surrogate.predict(pd.DataFrame(values, columns=names)).to_numpy()

    return predict


def sensitivity_study(
    space: ParameterSpace,
    design: pd.DataFrame,
    simulations: pd.DataFrame,
    second_order: bool,
    surrogates: dict[str, Surrogate],
    signal_surrogate: Surrogate | None,
    settings: dict[str, Any],
    seed: int,
    scheme: str = "saltelli",
) -> SensitivityResult:
    """Indices of every scalar output from the 0D design and from ``surrogates``
    (method name -> its full-size metamodel, e.g. ``{"nn": ..., "pce": ...}``; analytic
    for a method with ``analytic_sobol``, else from a Saltelli design of
    ``nn_base_samples``); ``settings`` holds ``nn_base_samples``,
    ``bootstrap_resamples`` and ``conf_level``. Sources are the method names.
    ``scheme``: the design's; any other than ``saltelli`` gives no 0D indices."""
    problem = space.salib_problem()
    names = problem["names"]
    scalars = [o.name for o in space.scalar_outputs]
    bootstrap = {
        "conf_level": settings["conf_level"],
        "num_resamples": settings["bootstrap_resamples"],
    }
    seconds: dict[str, float] = {}
    saltelli = scheme == "saltelli"
    tables = []
    if saltelli:
        start = time.perf_counter()
        zero_d, blocks = sobol_from_design(
            design, simulations, problem, scalars, second_order, seed, **bootstrap
        )
        seconds["0d"] = time.perf_counter() - start
        log.info("0d: %d of %d base-sample blocks kept", blocks["blocks_kept"],
                 blocks["blocks_total"])
        tables.append(zero_d.assign(source="0d"))
    else:
        blocks = {"zero_d": f"skipped: a {scheme} design is no Saltelli design; the "
                            f"metamodels' indices stand"}
        log.info("0d indices skipped (%s design); the metamodels' indices stand", scheme)
    for method, surrogate in surrogates.items():
        start = time.perf_counter()
        if METHODS[method].analytic_sobol:
            indices = sobol_from_pce(surrogate.chaos_results, surrogate.output_names, names)
        else:
            indices = sobol_indices(
                _predictor(surrogate, names), problem, settings["nn_base_samples"], seed,
                output_names=scalars, **bootstrap,
            )  # fmt: skip
        seconds[method] = time.perf_counter() - start
        tables.append(indices.assign(source=method))
    table = pd.concat(tables, ignore_index=True)
    table = table[["source", *[c for c in table.columns if c != "source"]]]
    signal_table = None
    signals = [o for o in space.outputs if o.size > 1]
    if signals:
        columns = signals[0].columns
        parts = []
        if saltelli:
            start = time.perf_counter()
            signal_0d, _ = sobol_from_design(
                design, simulations, problem, columns, second_order, seed, **bootstrap
            )
            parts.append(signal_0d.assign(source="0d"))
            seconds["signal_0d"] = time.perf_counter() - start
        if signal_surrogate is not None:
            start = time.perf_counter()
            signal_nn = sobol_indices(
                _predictor(signal_surrogate, names), problem,
                min(settings["nn_base_samples"], 4096), seed, output_names=columns, **bootstrap,
            )  # fmt: skip
            parts.append(signal_nn.assign(source=signal_surrogate.method_name))
            seconds[f"signal_{signal_surrogate.method_name}"] = time.perf_counter() - start
        if parts:
            signal_table = pd.concat(parts, ignore_index=True)
            signal_table = signal_table[["source", *[c for c in signal_table if c != "source"]]]
    log.info("seconds per source: %s", seconds)
    return SensitivityResult(table, signal_table, blocks, seconds)


def agreement(table: pd.DataFrame, source: str, reference: str = "0d") -> dict[str, Any]:
    """Mean and worst |ST_source − ST_reference| over (output, input) pairs."""
    left = table[table["source"] == source].set_index(["output", "input"])["ST"]
    right = table[table["source"] == reference].set_index(["output", "input"])["ST"]
    difference = (left - right).abs().dropna()
    if difference.empty:
        return {"source": source, "mean_abs_difference": np.nan}
    worst = difference.idxmax()
    return {
        "source": source,
        "reference": reference,
        "mean_abs_difference": float(difference.mean()),
        "max_abs_difference": float(difference.max()),
        "worst_output": worst[0],
        "worst_input": worst[1],
    }


def agreement_table(table: pd.DataFrame) -> pd.DataFrame:
    """:func:`agreement` of every metamodel source of ``table`` with the 0D indices or,
    where the design gave none (a point-set design), with the first source with analytic
    indices (the PCE's); empty where there is neither."""
    present = list(dict.fromkeys(table["source"]))
    analytic = [s for s in present if s in METHODS and METHODS[s].analytic_sobol]
    reference = "0d" if "0d" in present else next(iter(analytic), None)
    if reference is None:
        return pd.DataFrame(columns=["source", "reference", "mean_abs_difference"])
    return pd.DataFrame([agreement(table, source, reference)
                         for source in present if source != reference])
