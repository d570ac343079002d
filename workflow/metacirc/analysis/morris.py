"""Morris screening (elementary effects) of a model's full parameter set, through SALib.

The design is SALib's Morris sampler (``SALib.sample.morris.sample``, seeded) over the
chosen parameters (by default every input of the model's parameter space, sampled or not),
the others held at their defaults. Each of the ``trajectories`` trajectories is d + 1 runs
that change one parameter at a time by Δ = p/(2(p − 1)) of its range (p levels).

Failed runs: a trajectory with a run whose status is not ``ok`` gives no elementary effect
for the parameter of that step and corrupts the neighbouring ones, so the whole trajectory
is dropped; the analysis uses the complete trajectories only, and the result says how many
were dropped (and why). At least two complete trajectories are needed.

For each scalar output, ``SALib.analyze.morris.analyze`` gives μ* (mean absolute elementary
effect, in the output's unit per unit of the normalised parameter range), its bootstrap
confidence half-width, σ (spread of the effects: interactions or non-linearity) and μ. The
tidy table also holds, per output, μ* normalised by its largest value and the rank (1 =
most influential), and an ``overall`` pseudo-output: the mean over outputs of normalised μ*,
ranked likewise (the screening's answer to "which parameters matter at all").
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field

import numpy as np
import pandas as pd
from SALib.analyze import morris as morris_analyze
from SALib.sample import morris as morris_sample

from metacirc.models.base import OK, Model

log = logging.getLogger(__name__)

#: Name of the pseudo-output that aggregates all outputs.
OVERALL = "overall"

#: Columns of the ranking table, in order.
COLUMNS = ("output", "parameter", "sampled", "mu_star", "mu_star_conf", "sigma", "mu",
           "mu_star_normalised", "rank", "trajectories")


@dataclass(frozen=True)
class MorrisSettings:
    """Design and analysis settings: trajectories r, levels p, seed, parameters.

    ``parameters`` None means every input of the model. ``num_resamples`` bootstrap
    resamples give ``mu_star_conf`` at ``conf_level``. (How many runs are simulated
    together is no setting of the screening: it is the study's one batching knob,
    ``simulation.batch_size``, passed to :func:`morris_screening`.)
    """

    trajectories: int = 20
    levels: int = 4
    seed: int = 0
    parameters: tuple[str, ...] | None = None
    num_resamples: int = 1000
    conf_level: float = 0.95

    def __post_init__(self) -> None:
        if self.trajectories < 2:
            raise ValueError(f"Morris trajectories must be >= 2, got {self.trajectories}")
        if self.levels < 2:
            raise ValueError(f"Morris levels must be >= 2, got {self.levels}")


@dataclass
class MorrisResult:
    """The ranking table and the bookkeeping of the screening.

    ``table``: one row per (output, parameter), columns :data:`COLUMNS`; ``design``: the
    runs with their outputs, ``status`` and ``reason``; ``trajectories_used`` of
    ``trajectories_total``; ``dropped_reasons``: count of failed runs per status.
    """

    table: pd.DataFrame
    design: pd.DataFrame
    trajectories_total: int
    trajectories_used: int
    dropped_reasons: dict[str, int] = field(default_factory=dict)


def morris_design(model: Model, settings: MorrisSettings) -> tuple[dict, pd.DataFrame]:
    """The SALib problem and the Morris design (one row per run) for ``model``.

    SALib scales its levels as lb + level·(ub − lb), which can land one rounding step
    above ub; the design is clipped into the bounds so that no run is rejected for it.
    """
    names = list(settings.parameters) if settings.parameters is not None else None
    problem = model.space.salib_problem(names or model.space.input_names)
    x = morris_sample.sample(problem, settings.trajectories, num_levels=settings.levels,
                             seed=settings.seed)
    bounds = np.asarray(problem["bounds"], dtype=float)
    x = np.clip(x, bounds[:, 0], bounds[:, 1])
    return problem, pd.DataFrame(x, columns=problem["names"])


def _simulate(model: Model, design: pd.DataFrame, batch_size: int) -> pd.DataFrame:
    if batch_size < 1:
        raise ValueError(f"Morris: batch_size must be >= 1, got {batch_size}")
    parts = []
    for start in range(0, len(design), batch_size):
        block = design.iloc[start:start + batch_size]
        parts.append(model.simulate(block))
        log.info("Morris: simulated %d of %d runs", start + len(block), len(design))
    return pd.concat(parts)


def complete_trajectories(status: np.ndarray, trajectory_size: int) -> np.ndarray:
    """Boolean mask (one per trajectory) of the trajectories whose runs are all ``ok``."""
    ok = np.asarray(status == OK).reshape(-1, trajectory_size)
    return ok.all(axis=1)


def analyse(
    model: Model,
    problem: dict,
    design: pd.DataFrame,
    results: pd.DataFrame,
    settings: MorrisSettings,
) -> tuple[pd.DataFrame, int]:
    """Ranking table from a simulated design; returns it and the trajectories used."""
    size = problem["num_vars"] + 1
    keep = complete_trajectories(results["status"].to_numpy(), size)
    used = int(keep.sum())
    if used < 2:
        raise ValueError(
            f"Morris screening of {model.name}/{model.variant}: only {used} of {keep.size} "
            "trajectories have every run ok; at least 2 are needed (see the runs' reasons)"
        )
    rows = np.repeat(keep, size)
    x = design.to_numpy()[rows]
    sampled = {p.name for p in model.sampled_inputs}
    frames = []
    for output in model.space.scalar_outputs:
        y = results[output.name].to_numpy()[rows]
        si = morris_analyze.analyze(problem, x, y, num_resamples=settings.num_resamples,
                                    conf_level=settings.conf_level, num_levels=settings.levels,
                                    seed=settings.seed)
        frame = pd.DataFrame({
            "output": output.name,
            "parameter": problem["names"],
            "mu_star": np.asarray(si["mu_star"], dtype=float),
            "mu_star_conf": np.asarray(si["mu_star_conf"], dtype=float),
            "sigma": np.asarray(si["sigma"], dtype=float),
            "mu": np.asarray(si["mu"], dtype=float),
        })
        frames.append(frame)
    table = pd.concat(frames, ignore_index=True)
    largest = table.groupby("output")["mu_star"].transform("max")
    table["mu_star_normalised"] = np.where(largest > 0, table["mu_star"] / largest, 0.0)
    overall = (table.groupby("parameter", sort=False)["mu_star_normalised"].mean()
               .rename("mu_star_normalised").reset_index())
    overall["output"] = OVERALL
    for column in ("mu_star", "mu_star_conf", "sigma", "mu"):
        overall[column] = np.nan
    table = pd.concat([table, overall], ignore_index=True)
    table["rank"] = (table.groupby("output", sort=False)["mu_star_normalised"]
                     .rank(ascending=False, method="min").astype(int))
    table["sampled"] = table["parameter"].isin(sampled)
    table["trajectories"] = used
    table = table.sort_values(["output", "rank", "parameter"], kind="stable")
    order = [o.name for o in model.space.scalar_outputs] + [OVERALL]
    table["output"] = pd.Categorical(table["output"], categories=order, ordered=True)
    table = table.sort_values(["output", "rank", "parameter"], kind="stable")
    table["output"] = table["output"].astype(str)
    return table[list(COLUMNS)].reset_index(drop=True), used


def morris_screening(
    model: Model, settings: MorrisSettings | None = None, batch_size: int = 2048
) -> MorrisResult:
    """Morris screening of ``model`` (one variant): design, simulation, ranking.

    ``batch_size`` runs are simulated together (the study's ``simulation.batch_size``);
    results do not depend on it. Never fails on failed runs (they drop their trajectory,
    see the module docstring); raises ``ValueError`` when fewer than two trajectories are
    complete.
    """
    settings = settings or MorrisSettings()
    problem, design = morris_design(model, settings)
    size = problem["num_vars"] + 1
    log.info("Morris %s/%s: %d parameters, %d trajectories, %d levels, %d runs, seed %d",
             model.name, model.variant, problem["num_vars"], settings.trajectories,
             settings.levels, len(design), settings.seed)
    results = _simulate(model, design, batch_size)
    failed = results["status"] != OK
    reasons = results.loc[failed, "status"].value_counts().to_dict()
    table, used = analyse(model, problem, design, results, settings)
    total = len(design) // size
    if used < total:
        log.warning("Morris %s/%s: dropped %d of %d trajectories with failed runs %s",
                    model.name, model.variant, total - used, total, reasons)
    full = pd.concat([design.reset_index(drop=True), results.reset_index(drop=True)], axis=1)
    return MorrisResult(table, full, total, used, {str(k): int(v) for k, v in reasons.items()})
