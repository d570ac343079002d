"""Adaptive batch design: waves of 0D runs chosen where the emulator knows least.

Wave 0 is a scrambled Sobol' design of ``initial`` runs over the input box. Every further
wave, from all runs so far:

1. an emulator with a predictive spread: one exact Gaussian process per scalar output
   (scikit-learn, anisotropic RBF plus a white-noise nugget, inputs scaled to the unit box,
   outputs standardised), fitted on the runs of the training pool (``filter.train_on``), at
   most ``emulator_runs`` of them (a seeded subset beyond). A stationary GP's variance
   returns to its prior variance away from the data by construction, so its spread grows
   where no run is: the property the batch needs (an ensemble of networks trained on one
   pool need not have it);
2. the score of every point of a fresh Sobol' candidate pool (``candidates`` points): how
   much one run there would reduce the GP's posterior variance averaged over a uniform
   reference set of the box (ALC, "active learning Cohn": Cohn, "Neural network
   exploration using optimal experiment design", NIPS 1994/Neural Networks 9, 1996;
   Gramacy and Lee 2009), in standardised units summed over the outputs, so that an output
   still poorly known, whatever its units, leads; scaled to [0, 1]. The largest spread at
   the point itself (the simpler rule) was measured to send 94-98 % of each wave's runs
   within 0.05 of a face of the box, where a stationary GP is least sure, and to lose
   accuracy inside (``benchmarks/bench_designs.py``);
3. the probability that a run there lands in the training pool (converged, and
   physiological where the study trains on that): a random-forest classifier on every
   run so far, every status counted; it multiplies the score, since a failed or
   unphysiological run costs as much as a good one;
4. the batch: ``batch`` candidates picked one at a time by ranked batch-mode selection
   (Cardoso, Silva and Silva, "Ranked batch-mode active learning", Information Sciences 379,
   2017; modAL's ``uncertainty_batch_sampling``): the next pick maximises
   ``p · (α · (1 − similarity) + (1 − α) · score)``, with ``similarity = 1 / (1 + d)``,
   ``d`` the distance in the unit box to the nearest run so far or pick of this batch, and
   ``α = |pool| / (|pool| + |runs so far|)``: diverse early, led by the spread later.

The design stops at ``budget`` runs (every run counts, failed ones too) or, with
``target``, once the spread-estimated error reaches it: the 99th percentile, over the
candidates likely to land in the pool, of the GP's own predicted relative error
``|ε| / |μ|`` with ``ε ~ N(0, sd²)`` (one seeded draw per candidate and output), the worst
output. It estimates the GP emulator's error, not a study metamodel's; each wave records it
beside the same GP's measured 99th-percentile relative error on the independent test set,
where the entry has one. Waves after a stop are empty.

Every function is a pure function of its inputs and seed, so the same runs give the same
next wave bit for bit (the proposal runs on one thread).
"""

from __future__ import annotations

import math
import time
import warnings
from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd

from metacirc.filtering import apply_filter
from metacirc.parameters import ParameterSpace
from metacirc.sampling import point_set_design
from metacirc.splitting import split_pool

#: Points of the uniform reference set over which a candidate's variance reduction is
#: averaged (ALC).
REFERENCE_POINTS = 1024
#: The columns of a wave's summary row (``waves.csv``).
WAVE_COLUMNS = [
    "wave", "runs_before", "runs", "pool_runs", "emulator_runs", "estimated_p99_rel_error",
    "test_p99_rel_error", "worst_output", "mean_success_probability", "stopped", "seconds",
]


def adaptive_problems(values: dict[str, Any], where: str = "design") -> list[str]:
    """What is wrong with an adaptive design's settings ``values`` (``initial``, ``batch``,
    ``budget`` and the optional ones), each problem naming its field under ``where`` and
    what it allows."""
    initial, batch, budget = values["initial"], values["batch"], values["budget"]
    candidates = values.get("candidates") or 4096
    target = values.get("target")
    emulator_runs = values.get("emulator_runs") or 500
    success_power = values.get("success_power")
    found = []
    if initial < 2:
        found.append(f"{where}.initial: {initial} runs; wave 0 needs at least 2")
    if batch < 1:
        found.append(f"{where}.batch: {batch} runs per wave; give at least 1")
    if budget < initial:
        found.append(f"{where}.budget: {budget} runs is below {where}.initial ({initial}); "
                     f"the budget counts every run, wave 0's included")
    if candidates < max(batch, 1):
        found.append(f"{where}.candidates: {candidates} candidates cannot give a batch of "
                     f"{batch}; give at least the batch")
    if target is not None and not target > 0:
        found.append(f"{where}.target: {target}; give a relative error > 0 (or null)")
    if emulator_runs < 10:
        found.append(f"{where}.emulator_runs: {emulator_runs}; give at least 10")
    if success_power is not None and not success_power >= 0:
        found.append(f"{where}.success_power: {success_power}; give a number >= 0 (1 the "
                     f"probability of landing in the pool as it is, 0 none)")
    return found


@dataclass(frozen=True)
class AdaptiveSettings:
    """The settings of one entry's adaptive design (``models.<entry>.design``).

    ``initial``: runs of wave 0; ``batch``: runs of each further wave; ``budget``: 0D runs
    in all (failed ones included); ``candidates``: the pool scored per wave; ``target``:
    stop once the spread-estimated 99th-percentile relative error is at most this (None:
    spend the budget); ``emulator_runs``: the most runs a wave's GP is fitted on;
    ``success_power``: a candidate's weight is its probability of landing in the pool to
    this power, 1 (the default: the probability as it is), 0 (the classifier left out:
    every candidate scored as if its run were sure to land) or between (a tempered weight,
    which lets more runs go to the pool's edge; ``benchmarks/bench_success_weighting.py``).
    """

    initial: int
    batch: int
    budget: int
    candidates: int = 4096
    target: float | None = None
    emulator_runs: int = 500
    success_power: float = 1.0

    def __post_init__(self) -> None:
        problems = adaptive_problems(vars(self))
        if problems:
            raise ValueError("; ".join(problems))

    @property
    def waves(self) -> int:
        """Number of waves, wave 0 included: enough batches to spend the budget."""
        return 1 + math.ceil((self.budget - self.initial) / self.batch)

    def wave_runs(self, wave: int) -> int:
        """Runs wave ``wave`` proposes when the design has not stopped (the last wave
        takes what is left of the budget)."""
        if wave == 0:
            return self.initial
        spent = self.initial + (wave - 1) * self.batch
        return max(0, min(self.batch, self.budget - spent))

    @classmethod
    def from_config(cls, design: dict[str, Any]) -> AdaptiveSettings:
        """The settings of a validated ``design`` block (``scheme: adaptive``)."""
        keys = ("initial", "batch", "budget", "candidates", "target", "emulator_runs",
                "success_power")
        return cls(**{key: design[key] for key in keys if design.get(key) is not None})


def pool_flags(runs: pd.DataFrame, space: ParameterSpace, train_on: str) -> np.ndarray:
    """Whether each run lands in the training pool (``ok``, and physiological by the
    ranges of ``space`` where ``train_on`` is ``physiological``)."""
    if runs.empty:
        return np.zeros(0, dtype=bool)
    flagged, _ = apply_filter(runs, space)
    return split_pool(flagged, train_on)


def _unit(space: ParameterSpace, table: pd.DataFrame) -> np.ndarray:
    problem = space.salib_problem()
    bounds = np.asarray(problem["bounds"], dtype=float)
    values = table[problem["names"]].to_numpy(dtype=float)
    return (values - bounds[:, 0]) / (bounds[:, 1] - bounds[:, 0])


@dataclass
class WaveEmulator:
    """One GP per output on unit-box inputs; predicts mean and sd in physical units."""

    outputs: list[str]
    models: list[Any]
    mean: np.ndarray
    scale: np.ndarray

    def variance_reduction(self, unit: np.ndarray, reference: np.ndarray) -> np.ndarray:
        """ALC (Cohn 1996): for each point of ``unit``, the mean reduction over the points of
        ``reference`` of the GP's posterior variance that one run there would bring,
        ``mean_r k_n(r, x)² / σ_n²(x)``, in standardised units, summed over the outputs
        (an output still poorly known weighs most). ``(len(unit),)``."""
        from scipy.linalg import solve_triangular

        total = np.zeros(len(unit))
        for model in self.models:
            kernel, train = model.kernel_, model.X_train_
            lower = model.L_
            cross_unit = solve_triangular(lower, kernel(train, unit), lower=True)
            cross_reference = solve_triangular(lower, kernel(train, reference), lower=True)
            covariance = kernel(reference, unit) - cross_reference.T @ cross_unit
            variance = np.maximum(kernel.diag(unit) - (cross_unit**2).sum(axis=0), 1e-12)
            total += (covariance**2).mean(axis=0) / variance
        return total

    def predict(self, unit: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Mean and sd, each ``(len(unit), len(outputs))``, in the outputs' units."""
        means, sds = [], []
        for k, model in enumerate(self.models):
            mu, sd = model.predict(unit, return_std=True)
            means.append(self.mean[k] + self.scale[k] * mu)
            sds.append(self.scale[k] * sd)
        return np.column_stack(means), np.column_stack(sds)


def fit_wave_emulator(unit: np.ndarray, values: pd.DataFrame, seed: int) -> WaveEmulator:
    """One exact GP per column of ``values`` (its constant columns left out) on inputs in
    the unit box, hyperparameters by maximum likelihood from one start (seeded)."""
    from sklearn.exceptions import ConvergenceWarning
    from sklearn.gaussian_process import GaussianProcessRegressor
    from sklearn.gaussian_process.kernels import RBF, ConstantKernel, WhiteKernel

    outputs, models, means, scales = [], [], [], []
    d = unit.shape[1]
    for name in values.columns:
        y = values[name].to_numpy(dtype=float)
        scale = float(np.std(y))
        if not np.isfinite(scale) or scale <= 0.0:
            continue
        kernel = (ConstantKernel(1.0, (1e-3, 1e3)) * RBF(np.full(d, 0.5), (1e-2, 1e2))
                  + WhiteKernel(1e-4, (1e-10, 1e-1)))
        model = GaussianProcessRegressor(kernel, normalize_y=False, n_restarts_optimizer=0,
                                         random_state=seed)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", ConvergenceWarning)
            model.fit(unit, (y - y.mean()) / scale)
        outputs.append(name)
        models.append(model)
        means.append(float(y.mean()))
        scales.append(scale)
    return WaveEmulator(outputs, models, np.asarray(means), np.asarray(scales))


def success_probability(unit_runs: np.ndarray, in_pool: np.ndarray, unit: np.ndarray,
                        seed: int) -> np.ndarray:
    """Probability that a run at each point of ``unit`` lands in the training pool: a
    seeded random forest on every run so far (its share, where all runs agree)."""
    if in_pool.all() or not in_pool.any():
        return np.full(len(unit), float(in_pool.mean()) if len(in_pool) else 1.0)
    from sklearn.ensemble import RandomForestClassifier

    forest = RandomForestClassifier(n_estimators=100, min_samples_leaf=3, random_state=seed,
                                    n_jobs=1)
    forest.fit(unit_runs, in_pool)
    return forest.predict_proba(unit)[:, list(forest.classes_).index(True)]


def relative_error_outputs(values: pd.DataFrame) -> list[str]:
    """The outputs whose relative error means something: those that keep one sign."""
    return [c for c in values.columns
            if (values[c] > 0).all() or (values[c] < 0).all()]


def estimated_p99_relative_error(mean: np.ndarray, sd: np.ndarray, outputs: list[str],
                                 relative: list[str], weight: np.ndarray,
                                 rng: np.random.Generator) -> tuple[float, str]:
    """The GP's own 99th-percentile relative error, the worst output: one draw of
    ``ε ~ N(0, sd²)`` per candidate and output, over the candidates with ``weight`` > 0.5."""
    keep = weight > 0.5
    if not keep.any():
        keep = np.ones_like(weight, dtype=bool)
    noise = rng.standard_normal(sd.shape) * sd
    worst, name = 0.0, ""
    for k, output in enumerate(outputs):
        if output not in relative:
            continue
        value = float(np.quantile(np.abs(noise[keep, k]) / np.abs(mean[keep, k]), 0.99))
        if value > worst:
            worst, name = value, output
    return worst, name


def measured_p99_relative_error(emulator: WaveEmulator, space: ParameterSpace,
                                test: pd.DataFrame, relative: list[str]) -> float:
    """The emulator's worst 99th-percentile relative error on ``test`` (its pool rows)."""
    mean, _ = emulator.predict(_unit(space, test))
    worst = 0.0
    for k, output in enumerate(emulator.outputs):
        if output in relative:
            observed = test[output].to_numpy(dtype=float)
            error = np.abs(mean[:, k] - observed) / np.abs(observed)
            worst = max(worst, float(np.quantile(error, 0.99)))
    return worst


def ranked_batch(unit_pool: np.ndarray, score: np.ndarray, probability: np.ndarray,
                 unit_runs: np.ndarray, size: int) -> np.ndarray:
    """Indices into the pool of a batch of ``size``, by ranked batch-mode selection
    (Cardoso et al. 2017; see the module's docstring)."""
    chosen: list[int] = []
    if size <= 0:
        return np.zeros(0, dtype=np.int64)
    nearest = np.full(len(unit_pool), np.inf)
    for start in range(0, len(unit_runs), 1024):
        block = unit_runs[start:start + 1024]
        distance = np.sqrt(((unit_pool[:, None, :] - block[None, :, :]) ** 2).sum(axis=2))
        nearest = np.minimum(nearest, distance.min(axis=1))
    available = np.ones(len(unit_pool), dtype=bool)
    labelled = len(unit_runs)
    for _ in range(min(size, len(unit_pool))):
        alpha = len(unit_pool) / (len(unit_pool) + labelled)
        similarity = 1.0 / (1.0 + nearest)
        value = probability * (alpha * (1.0 - similarity) + (1.0 - alpha) * score)
        value[~available] = -np.inf
        pick = int(np.argmax(value))
        chosen.append(pick)
        available[pick] = False
        labelled += 1
        nearest = np.minimum(nearest, np.sqrt(((unit_pool - unit_pool[pick]) ** 2).sum(axis=1)))
    return np.asarray(chosen, dtype=np.int64)


def propose_wave(
    space: ParameterSpace,
    settings: AdaptiveSettings,
    wave: int,
    runs: pd.DataFrame,
    stopped: bool,
    seed: int,
    train_on: str = "physiological",
    test: pd.DataFrame | None = None,
) -> tuple[pd.DataFrame, dict[str, Any]]:
    """The design of wave ``wave`` (``sample_id`` numbered from 0 within the wave, as a
    shard merge expects; :func:`assemble_waves` numbers the runs on across waves) and its
    summary row (:data:`WAVE_COLUMNS`).

    ``runs``: every run of the earlier waves (inputs, ``status``, outputs); ``stopped``:
    whether an earlier wave stopped the design; ``space`` carries the study's filter
    ranges; ``test``: the entry's independent test rows, to measure the emulator's error
    (or None).
    """
    start = time.perf_counter()
    size = 0 if stopped else settings.wave_runs(wave)
    summary: dict[str, Any] = {column: np.nan for column in WAVE_COLUMNS}
    summary.update(wave=wave, runs_before=len(runs), runs=size, stopped=bool(stopped),
                   worst_output="")
    names = [p.name for p in space.sampled_inputs]
    if wave == 0:
        design = point_set_design(space, "sobol", size, seed) if size else _empty(names)
    elif size == 0:
        design = _empty(names)
    else:
        design, found = _adaptive_wave(space, settings, runs, size, seed, train_on, test)
        summary.update(found)
        if settings.target is not None and found["estimated_p99_rel_error"] <= settings.target:
            # the emulator is as good as asked: this wave and those after it run nothing
            design, summary["runs"], summary["stopped"] = _empty(names), 0, True
    design = design.assign(sample_id=np.arange(len(design), dtype=np.int64))
    summary["seconds"] = round(time.perf_counter() - start, 3)
    # JSON has no NaN: what a wave did not measure is null
    summary = {k: (None if isinstance(v, float) and not np.isfinite(v) else v)
               for k, v in summary.items()}
    return design[["sample_id", *names]], summary


def _empty(names: list[str]) -> pd.DataFrame:
    return pd.DataFrame({"sample_id": np.zeros(0, dtype=np.int64),
                         **{n: np.zeros(0) for n in names}})


def _adaptive_wave(space, settings, runs, size, seed, train_on, test):
    rng = np.random.default_rng(seed)
    in_pool = pool_flags(runs, space, train_on)
    scalars = [o.name for o in space.scalar_outputs if o.name in runs.columns]
    pool = runs.loc[in_pool]
    if len(pool) > settings.emulator_runs:
        pool = pool.iloc[np.sort(rng.choice(len(pool), settings.emulator_runs, replace=False))]
    if len(pool) < 3:
        raise ValueError(f"only {len(pool)} of the {len(runs)} runs so far are in the training "
                         f"pool ({train_on}); the adaptive design needs at least 3 to fit its "
                         f"emulator (give design.initial more runs)")
    values = pool[scalars]
    emulator = fit_wave_emulator(_unit(space, pool), values, int(rng.integers(2**31)))
    candidates = point_set_design(space, "sobol", settings.candidates, int(rng.integers(2**31)))
    unit_pool = _unit(space, candidates)
    mean, sd = emulator.predict(unit_pool)
    # where a run would most reduce the emulator's variance over the whole box (a uniform
    # reference set, the measure the test set samples): the largest spread alone sends
    # runs to the faces of the box, where a stationary GP is least sure
    reference = _unit(space, point_set_design(space, "sobol", REFERENCE_POINTS,
                                              int(rng.integers(2**31))))
    gain = emulator.variance_reduction(unit_pool, reference)
    score = gain / gain.max() if gain.max() > 0 else gain
    unit_runs = _unit(space, runs)
    classifier_seed = int(rng.integers(2**31))  # drawn either way: the same later seeds
    # p ** 1.0 is p to the bit; power 0 needs no classifier
    power = float(settings.success_power)
    probability = (success_probability(unit_runs, in_pool, unit_pool, classifier_seed) ** power
                   if power else np.ones(len(unit_pool)))
    relative = relative_error_outputs(values)
    estimate, worst = estimated_p99_relative_error(mean, sd, emulator.outputs, relative,
                                                   probability, rng)
    chosen = ranked_batch(unit_pool, score, probability, unit_runs, size)
    found = {"pool_runs": int(in_pool.sum()), "emulator_runs": len(pool),
             "estimated_p99_rel_error": estimate, "worst_output": worst,
             "mean_success_probability": float(probability.mean())}
    if test is not None and len(test):
        found["test_p99_rel_error"] = measured_p99_relative_error(emulator, space, test,
                                                                  relative)
    return candidates.iloc[chosen].reset_index(drop=True), found


def assemble_waves(designs: list[pd.DataFrame], simulations: list[pd.DataFrame],
                   summaries: list[dict[str, Any]]) -> tuple[pd.DataFrame, pd.DataFrame,
                                                              pd.DataFrame]:
    """The entry's whole design, its simulations and the waves' table, from every wave's
    design, simulations and summary (in wave order): ``sample_id`` numbered on across the
    waves (wave 0 first), a ``wave`` column in the design and the simulations."""
    parts, runs, offset = [], [], 0
    for wave, (design, simulated) in enumerate(zip(designs, simulations, strict=True)):
        if len(design) != len(simulated):
            raise ValueError(f"wave {wave}: {len(simulated)} simulated runs for a design of "
                             f"{len(design)}")
        parts.append(design.assign(sample_id=design["sample_id"] + offset, wave=wave))
        runs.append(simulated.assign(sample_id=simulated["sample_id"] + offset, wave=wave))
        offset += len(design)
    design = pd.concat(parts, ignore_index=True)
    columns = max(runs, key=len).columns  # an empty wave may lack a model's extra columns
    simulated = pd.concat(runs, ignore_index=True)[columns]
    waves = pd.DataFrame(summaries).reindex(columns=WAVE_COLUMNS)
    return design, simulated, waves
