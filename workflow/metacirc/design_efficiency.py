"""Runs against accuracy: which design buys the study's NN most per 0D run (issue 20, item 4).

For each of ``seeds`` replicates and each size ``n`` of ``sizes``, the study's NN is trained
on the training-pool rows (converged, and physiological by the study's filter where it
trains on those) of ``n`` 0D runs of three schemes, and scored on one independent test set:

- ``saltelli``: ``n`` seeded random rows of the entry's Saltelli design, what a study
  trains on by default. Only the rows some replicate draws are simulated (a run's result
  does not depend on the others of its batch);
- ``sobol``: the first ``n`` points of one scrambled Sobol' design per replicate, of the
  largest size (a scrambled Sobol' sample's prefix is that sample at ``n`` bit for bit,
  checked), so one design per replicate is simulated;
- ``adaptive``: one adaptive design per replicate (:mod:`metacirc.adaptive`, budget the
  largest size), wave by wave in this process; the size-``n`` model trains on its first
  ``n`` runs in wave order.

Every scheme spends ``n`` 0D runs: failed and unphysiological ones count. Metrics on the
test set (:func:`~metacirc.analysis.metrics.metrics_table`): the lowest Q² over the
scalar outputs that vary, and the worst 99th-percentile relative error over the outputs
that neither cross zero nor stay constant; per (scheme, n) the median and min/max over the
replicates (:func:`summarise`).

The API is two calls: :func:`design_efficiency` (settings, a ``simulate`` callable, the
test rows) returns an :class:`EfficiencyResult`; :func:`plot_efficiency` draws its table.
``simulate`` takes a design (``sample_id`` plus the sampled inputs, in their units) and
returns it joined with the model's outputs and ``status`` (what
:func:`metacirc.simulation.simulate_design` returns), so built-in and user models both
work. Every seed is ``derive_seed(seed, *labels, scheme, replicate, ...)``: the same
arguments give the same result bit for bit (one thread).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from metacirc.adaptive import AdaptiveSettings, assemble_waves, pool_flags, propose_wave
from metacirc.io import atomic_path
from metacirc.parameters import ParameterSpace
from metacirc.sampling import point_set_design
from metacirc.study.seeds import derive_seed

#: The schemes compared, in the order of the table and the figure.
SCHEMES = ("saltelli", "sobol", "adaptive")
#: The columns of the per-replicate table (:attr:`EfficiencyResult.per_seed`).
PER_SEED_COLUMNS = ["scheme", "seed", "runs", "pool", "lowest_q2", "lowest_q2_output",
                    "worst_p99", "worst_p99_output", "fit_seconds"]
#: The metrics summarised per (scheme, runs) in :func:`summarise`.
SUMMARY_METRICS = ("lowest_q2", "worst_p99", "pool")

#: ``simulate(design) -> design joined with outputs, status`` (row order kept).
Simulate = Callable[[pd.DataFrame], pd.DataFrame]


def efficiency_entries(config: dict[str, Any]) -> list[str]:
    """The study entries the ``efficiency`` section compares (none while it is off): its
    ``models``, or, where that is empty, every enabled entry with an independent test set."""
    from metacirc.study.entries import enabled_models, test_design_of

    section = config.get("efficiency") or {}
    if not section.get("enabled"):
        return []
    if section.get("models"):
        return list(section["models"])
    return [key for key in enabled_models(config) if test_design_of(config, key) is not None]


def efficiency_problems(values: dict[str, Any], where: str = "efficiency") -> list[str]:
    """What is wrong with the comparison's settings ``values`` (the fields of
    :class:`EfficiencySettings`), each problem naming its field under ``where`` and what it
    allows."""
    found = []
    sizes = list(values.get("sizes") or [])
    seeds = values.get("seeds", 3)
    schemes = list(values.get("schemes") or [])
    if not sizes:
        found.append(f"{where}.sizes: no size given; give the 0D runs of each design, "
                     f"at least 2 each")
    elif min(sizes) < 2:
        found.append(f"{where}.sizes: {sizes} holds a size below 2; a design needs at "
                     f"least 2 runs")
    if not isinstance(seeds, int) or seeds < 1:
        found.append(f"{where}.seeds: {seeds!r}; give at least 1 replicate")
    unknown = [s for s in schemes if s not in SCHEMES]
    if not schemes or unknown:
        found.append(f"{where}.schemes: {unknown or schemes}; allowed: {list(SCHEMES)} "
                     f"(at least one)")
    extra = list(values.get("sobol_sizes") or [])
    if extra and min(extra) < 2:
        found.append(f"{where}.sobol_sizes: {extra} holds a size below 2")
    if "adaptive" in schemes and sizes and min(sizes) >= 2:
        adaptive = {"initial": values.get("initial", 250), "batch": values.get("batch", 250),
                    "budget": max(sizes), "candidates": values.get("candidates", 4096),
                    "success_power": values.get("success_power", 1.0)}
        for problem in _adaptive_problems(adaptive, where):
            found.append(problem)
    return found


def _adaptive_problems(adaptive: dict[str, Any], where: str) -> list[str]:
    from metacirc.adaptive import adaptive_problems

    # the adaptive design's budget is the largest size: say so in the field's name
    return [p.replace(f"{where}.budget", f"{where}.sizes (largest, the adaptive budget)")
            for p in adaptive_problems(adaptive, where)]


@dataclass(frozen=True)
class EfficiencySettings:
    """What the comparison runs.

    ``sizes``: 0D runs per design (every scheme); ``seeds``: replicates; ``schemes``: a
    subset of :data:`SCHEMES`; ``sobol_sizes``: further sizes for the Sobol' design alone
    (a reference beyond the others, 4,000 against adaptive at 2,000, say); ``initial``,
    ``batch``, ``candidates``, ``success_power``: the adaptive design's wave 0, later waves,
    candidate pool and success weight (:class:`~metacirc.adaptive.AdaptiveSettings`; its
    budget is the largest size); ``method``: the metamodel trained (the study's NN).
    """

    sizes: tuple[int, ...] = (250, 500, 1000, 2000)
    seeds: int = 3
    schemes: tuple[str, ...] = SCHEMES
    sobol_sizes: tuple[int, ...] = ()
    initial: int = 250
    batch: int = 250
    candidates: int = 4096
    success_power: float = 1.0
    method: str = "nn"

    def __post_init__(self) -> None:
        object.__setattr__(self, "sizes", tuple(sorted(set(int(n) for n in self.sizes))))
        object.__setattr__(self, "sobol_sizes",
                           tuple(sorted(set(int(n) for n in self.sobol_sizes))))
        object.__setattr__(self, "schemes", tuple(s for s in SCHEMES if s in self.schemes)
                           if set(self.schemes) <= set(SCHEMES) else tuple(self.schemes))
        problems = efficiency_problems(vars(self))
        if problems:
            raise ValueError("; ".join(problems))

    @property
    def largest(self) -> int:
        """The largest size of every scheme: the adaptive budget, the Saltelli rows drawn."""
        return self.sizes[-1]

    @property
    def all_sobol_sizes(self) -> tuple[int, ...]:
        """The Sobol' design's sizes: ``sizes`` and ``sobol_sizes``."""
        return tuple(sorted(set(self.sizes) | set(self.sobol_sizes)))

    @property
    def adaptive(self) -> AdaptiveSettings:
        """The adaptive design of each replicate."""
        return AdaptiveSettings(initial=self.initial, batch=self.batch, budget=self.largest,
                                candidates=self.candidates, success_power=self.success_power)

    @classmethod
    def from_config(cls, section: dict[str, Any]) -> EfficiencySettings:
        """The settings of a validated ``efficiency`` section (its other keys ignored)."""
        keys = ("sizes", "seeds", "schemes", "sobol_sizes", "initial", "batch", "candidates",
                "success_power")
        return cls(**{k: tuple(section[k]) if isinstance(section[k], list) else section[k]
                      for k in keys if section.get(k) is not None})

    def runs(self, saltelli_rows: int | None = None) -> int:
        """The most 0D runs the comparison spends (the test set's not counted): the
        largest Sobol' design and adaptive design per replicate, and at most
        ``seeds × largest`` Saltelli rows (fewer where replicates draw the same rows, at
        most ``saltelli_rows``, the design's size)."""
        total = 0
        if "sobol" in self.schemes:
            total += self.seeds * self.all_sobol_sizes[-1]
        if "adaptive" in self.schemes:
            total += self.seeds * self.largest
        if "saltelli" in self.schemes:
            drawn = self.seeds * self.largest
            total += drawn if saltelli_rows is None else min(drawn, saltelli_rows)
        return total


@dataclass
class EfficiencyResult:
    """What :func:`design_efficiency` found.

    ``table``: per (scheme, runs) the median, min and max over the replicates of the
    lowest Q², the worst p99 relative error (a fraction) and the pool rows
    (:func:`summarise`); ``per_seed``: one row per (scheme, replicate, runs)
    (:data:`PER_SEED_COLUMNS`, plus per-output ``q2`` and ``p99`` dicts); ``runs``: the
    simulated runs per (scheme, replicate) (Saltelli: the drawn rows of all replicates,
    replicate -1); ``waves``: each replicate's adaptive waves table; ``seconds``: wall
    time per part; ``simulated_runs``: 0D runs ``simulate`` was given.
    """

    table: pd.DataFrame
    per_seed: pd.DataFrame
    runs: dict[tuple[str, int], pd.DataFrame] = field(default_factory=dict)
    waves: dict[int, pd.DataFrame] = field(default_factory=dict)
    seconds: dict[str, float] = field(default_factory=dict)
    simulated_runs: int = 0


def score_runs(space: ParameterSpace, runs: pd.DataFrame, test: pd.DataFrame, train_on: str,
               method: str, overrides: dict[str, Any] | None, seed: int,
               threads: int = 1) -> dict[str, Any]:
    """The metamodel ``method`` (its settings and ``overrides``) trained on the pool rows of
    ``runs`` and scored on ``test`` (rows of the pool): runs, pool rows, the lowest Q² and
    worst p99 relative error with their outputs, the fit's seconds, per-output values."""
    from metacirc.analysis.metrics import metrics_table
    from metacirc.surrogates.registry import build_surrogate

    inputs = [p.name for p in space.sampled_inputs]
    outputs = [o.name for o in space.scalar_outputs]
    train = runs.loc[pool_flags(runs, space, train_on)]
    if len(train) < 2:
        raise ValueError(f"only {len(train)} of {len(runs)} runs are in the training pool "
                         f"({train_on}); give larger sizes")
    surrogate = build_surrogate(method, space.sampled_inputs, outputs, overrides, seed=seed,
                                threads=threads)
    surrogate.fit(train[inputs], train[outputs])
    predicted = surrogate.predict(test[inputs])
    table = metrics_table(test[outputs], predicted[outputs],
                          test["sample_id"].to_numpy()).set_index("output")
    varying = table.loc[~table["constant"].astype(bool)]
    if varying.empty:
        raise ValueError(f"every scalar output ({', '.join(outputs)}) is constant on the test "
                         f"set; there is no accuracy to compare")
    # a relative error means nothing for an output that crosses zero: where every output
    # does, the worst p99 is undefined (NaN), not an error
    relative = varying.loc[~varying["crosses_zero"].astype(bool), "p99_rel_error"]
    return {
        "runs": len(runs),
        "pool": len(train),
        "lowest_q2": float(varying["q2"].min()),
        "lowest_q2_output": str(varying["q2"].idxmin()),
        "worst_p99": float(relative.max()) if len(relative) else float("nan"),
        "worst_p99_output": str(relative.idxmax()) if len(relative) else "",
        "fit_seconds": round(surrogate.fit_seconds, 2),
        "q2": {k: round(float(v), 6) for k, v in varying["q2"].items()},
        "p99": {k: round(float(v), 6) for k, v in relative.items()},
    }


def design_efficiency(
    space: ParameterSpace,
    simulate: Simulate,
    test: pd.DataFrame,
    settings: EfficiencySettings,
    seed: int,
    labels: Sequence[str] = (),
    saltelli: pd.DataFrame | None = None,
    train_on: str = "physiological",
    overrides: dict[str, Any] | None = None,
    threads: int = 1,
    log: Callable[[str], None] | None = None,
) -> EfficiencyResult:
    """Runs against accuracy of the schemes of ``settings`` (see the module's docstring).

    ``space``: the entry's parameter space with the study's filter ranges; ``simulate``:
    the 0D model (:data:`Simulate`); ``test``: the independent test rows (pool rows, with
    ``sample_id``, inputs and outputs); ``seed`` and ``labels``: every seed is
    ``derive_seed(seed, *labels, ...)``; ``saltelli``: the entry's Saltelli design (needed
    for the ``saltelli`` scheme, at least the largest size rows; ``sample_id`` 0, 1, ...
    in order), or its simulated runs (a ``status`` column: the entry's own design, already
    run), whose drawn rows are then taken as they are instead of simulated; ``overrides``: the
    method's setting overrides (the study's); ``threads``: the fits' threads (1 keeps the
    result bit for bit); ``log``: a callable for progress lines.
    """
    say = log or (lambda line: None)
    labels = tuple(map(str, labels))

    def seed_of(*more: object) -> int:
        return derive_seed(seed, *labels, *map(str, more))

    if "saltelli" in settings.schemes:
        if saltelli is None:
            raise ValueError("the saltelli scheme needs the entry's Saltelli design "
                             "(argument saltelli)")
        if len(saltelli) < settings.largest:
            raise ValueError(f"sizes: the largest ({settings.largest}) exceeds the "
                             f"{len(saltelli)} rows of the Saltelli design")
    if len(test) < 2:
        raise ValueError(f"the test set has {len(test)} rows; give at least 2")
    started = time.perf_counter()
    seconds: dict[str, float] = {}
    simulated = [0]
    fit_seconds = {scheme: 0.0 for scheme in settings.schemes}

    def run(design: pd.DataFrame) -> pd.DataFrame:
        start = time.perf_counter()
        table = simulate(design)
        seconds["simulation"] = seconds.get("simulation", 0.0) + time.perf_counter() - start
        simulated[0] += len(design)
        if len(table) != len(design):
            raise ValueError(f"simulate returned {len(table)} rows for a design of "
                             f"{len(design)}")
        return table

    rows: list[dict[str, Any]] = []
    result = EfficiencyResult(table=pd.DataFrame(), per_seed=pd.DataFrame())

    def fit(scheme: str, replicate: int, runs: pd.DataFrame) -> None:
        start = time.perf_counter()
        found = score_runs(space, runs, test, train_on, settings.method, overrides,
                           seed_of("nn", replicate), threads)
        fit_seconds[scheme] += time.perf_counter() - start
        rows.append({"scheme": scheme, "seed": replicate, **found})
        say(f"{scheme} seed {replicate} n {len(runs)}: pool {found['pool']}, lowest Q² "
            f"{found['lowest_q2']:.6f} ({found['lowest_q2_output']}), worst p99 "
            f"{found['worst_p99']:.4%} ({found['worst_p99_output']}), "
            f"{found['fit_seconds']} s")

    replicates = range(settings.seeds)
    if "saltelli" in settings.schemes:
        # random rows of the Saltelli design; only the drawn ones are simulated
        orders = {k: np.random.default_rng(seed_of("saltelli", k)).permutation(len(saltelli))
                  for k in replicates}
        drawn = np.unique(np.concatenate([orders[k][:settings.largest] for k in replicates]))
        drawn_rows = saltelli.iloc[drawn].reset_index(drop=True)
        if "status" in saltelli.columns:  # the design's runs exist: the same rows bit for bit
            runs = drawn_rows
            say(f"saltelli: {len(drawn)} of {len(saltelli)} simulated design rows drawn")
        else:
            runs = run(drawn_rows)
            say(f"saltelli: {len(drawn)} of {len(saltelli)} design rows drawn and simulated")
        result.runs[("saltelli", -1)] = runs
        runs = runs.set_index("sample_id", drop=False)
        ids = saltelli["sample_id"].to_numpy()
        for k in replicates:
            for n in settings.sizes:
                fit("saltelli", k, runs.loc[ids[orders[k][:n]]].reset_index(drop=True))

    if "sobol" in settings.schemes:
        sizes = settings.all_sobol_sizes
        sobol_runs = {}
        for k in replicates:
            design = point_set_design(space, "sobol", sizes[-1], seed_of("sobol", k))
            for n in sizes[:-1]:  # a prefix is the design of that size bit for bit
                prefix = point_set_design(space, "sobol", n, seed_of("sobol", k))
                if not prefix.equals(design.iloc[:n]):
                    raise RuntimeError(f"the Sobol' design at {n} is no prefix of the "
                                       f"design at {sizes[-1]}")
            sobol_runs[k] = result.runs[("sobol", k)] = run(design)
        for k in replicates:
            for n in sizes:
                fit("sobol", k, sobol_runs[k].iloc[:n].reset_index(drop=True))

    if "adaptive" in settings.schemes:
        proposal = 0.0
        for k in replicates:
            runs, waves, spent = adaptive_design(space, settings.adaptive, run, test,
                                                 train_on, lambda *w, k=k: seed_of(
                                                     "adaptive", k, *w), say, k)
            proposal += spent
            result.runs[("adaptive", k)], result.waves[k] = runs, waves
            for n in settings.sizes:
                if n <= len(runs):
                    fit("adaptive", k, runs.iloc[:n].reset_index(drop=True))
        seconds["adaptive_proposals"] = proposal

    seconds.update({f"fits_{scheme}": v for scheme, v in fit_seconds.items()})
    seconds["total"] = time.perf_counter() - started
    result.per_seed = pd.DataFrame(rows)
    result.table = summarise(result.per_seed)
    result.seconds = {k: round(v, 1) for k, v in seconds.items()}
    result.simulated_runs = simulated[0]
    return result


def adaptive_design(space: ParameterSpace, settings: AdaptiveSettings, run: Simulate,
                    test: pd.DataFrame, train_on: str, seed_of: Callable[..., int],
                    say: Callable[[str], None], replicate: int
                    ) -> tuple[pd.DataFrame, pd.DataFrame, float]:
    """One adaptive design run wave by wave in this process (wave ``w`` proposed with seed
    ``seed_of(w)``): its runs (wave order), its waves table and the seconds its proposals
    took."""
    designs, simulated, summaries = [], [], []
    runs = pd.DataFrame({"sample_id": []})
    proposal = 0.0
    stopped = False
    for wave in range(settings.waves):
        start = time.perf_counter()
        design, summary = propose_wave(space, settings, wave, runs, stopped, seed_of(wave),
                                       train_on, test)
        proposal += time.perf_counter() - start
        stopped = bool(summary["stopped"])
        table = run(design) if len(design) else design.iloc[:0]
        designs.append(design)
        simulated.append(table)
        summaries.append(summary)
        _, runs, _ = assemble_waves(designs, simulated, summaries)
        say(f"adaptive replicate {replicate} wave {wave}: {len(runs)} runs, GP test p99 "
            f"{summary['test_p99_rel_error']}, {summary['seconds']} s")
    _, runs, waves = assemble_waves(designs, simulated, summaries)
    return runs, waves, proposal


def summarise(per_seed: pd.DataFrame) -> pd.DataFrame:
    """Per (scheme, runs): ``seeds`` and the median, min and max over the replicates of
    :data:`SUMMARY_METRICS`, and the outputs that gave the lowest Q² and worst p99."""
    out = []
    for (scheme, n), group in per_seed.groupby(["scheme", "runs"], sort=False):
        entry: dict[str, Any] = {"scheme": scheme, "runs": int(n), "seeds": len(group)}
        for metric in SUMMARY_METRICS:
            values = group[metric].to_numpy(float)
            if np.isnan(values).all():  # a worst p99 where no output keeps one sign
                entry.update({f"{metric}_{end}": float("nan") for end in ("median", "min",
                                                                          "max")})
                continue
            entry.update({f"{metric}_median": float(np.median(values)),
                          f"{metric}_min": float(values.min()),
                          f"{metric}_max": float(values.max())})
        entry["lowest_q2_outputs"] = ",".join(sorted(set(group["lowest_q2_output"])))
        entry["worst_p99_outputs"] = ",".join(sorted(set(group["worst_p99_output"])))
        out.append(entry)
    order = {s: k for k, s in enumerate(SCHEMES)}
    table = pd.DataFrame(out)
    if table.empty:
        return table
    return (table.sort_values(["scheme", "runs"],
                              key=lambda c: c.map(order) if c.name == "scheme" else c)
            .reset_index(drop=True))


def plot_efficiency(table: pd.DataFrame, path: str | Path, title: str) -> None:
    """Two panels of :attr:`EfficiencyResult.table` against the 0D runs (log-log): 1 − the
    lowest Q² and the worst p99 relative error on the test set, each scheme's median with
    its replicates' min–max band. Written to a temporary name, then renamed."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import matplotlib.ticker

    fig, axes = plt.subplots(1, 2, figsize=(10, 4), constrained_layout=True)
    panels = [("lowest_q2", "1 − lowest Q² (test set)", lambda v: 1.0 - v),
              ("worst_p99", "worst p99 relative error (test set)", lambda v: v)]
    for axis, (metric, label, transform) in zip(axes, panels, strict=True):
        if table[f"{metric}_median"].isna().all():  # no output keeps one sign: no p99
            axis.text(0.5, 0.5, "no output keeps one sign:\nno relative error",
                      ha="center", va="center", transform=axis.transAxes)
            axis.set_axis_off()
            continue
        for scheme in SCHEMES:
            part = table[table["scheme"] == scheme]
            if part.empty:
                continue
            x = part["runs"].to_numpy()
            low, high = (transform(part[f"{metric}_{end}"].to_numpy()) for end in ("min", "max"))
            line, = axis.plot(x, transform(part[f"{metric}_median"].to_numpy()), "o-",
                              label=scheme)
            axis.fill_between(x, np.minimum(low, high), np.maximum(low, high),
                              color=line.get_color(), alpha=0.2)
        axis.set_xscale("log")
        axis.set_yscale("log")
        ticks = sorted(set(table["runs"]))
        axis.set_xticks(ticks, [f"{t:,}" for t in ticks])
        axis.xaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
        axis.set_xlabel("0D runs")
        axis.set_ylabel(label)
        axis.grid(True, which="both", alpha=0.3)
    axes[0].legend(title="design (median, min–max of seeds)")
    fig.suptitle(title)
    with atomic_path(path) as tmp:  # a killed job leaves no half-written figure
        fig.savefig(tmp, dpi=150)
    plt.close(fig)
