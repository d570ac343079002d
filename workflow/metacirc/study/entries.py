"""The study's entries: each entry's settled settings, its model and parameter space.

The settings of an entry come from the global sections and the entry's own overrides, so
that rules read one settled value (:func:`model_settings`); :func:`build_model` and
:func:`model_space` turn them into the model a job runs and the space it reads. A study
entry is a key of ``models:``; its model is a built-in model's name or, for a user model
(an entry with a ``simulator:`` block), the key itself.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass, field
from typing import Any

from metacirc.models import load_model
from metacirc.models.base import Model
from metacirc.models.catalog import shipped_space_file
from metacirc.models.catalog import variants_of as builtin_variants
from metacirc.models.options import settle_space_options
from metacirc.models.user.model import build_user_model
from metacirc.parameters import ParameterSpace, load_parameter_space
from metacirc.sampling import design_runs
from metacirc.study.schema import schema_default
from metacirc.study.seeds import derive_seed
from metacirc.surrogates.registry import methods_for

#: The fewest runs of an independent test set whose size follows the design's.
MIN_TEST_RUNS = 64


@dataclass(frozen=True)
class ModelSettings:
    """The settled settings of one model of a study.

    ``name`` is the model: a built-in model's name, or for a user model (an entry with a
    ``simulator:`` block) the entry's key. ``simulator`` is that raw block (JSON-able, for
    rule params), ``None`` for a built-in model.
    """

    name: str
    variant: str | None
    space_file: str | None
    options: dict[str, Any] = field(default_factory=dict)
    base_samples: int = 1024
    second_order: bool = True
    filter_ranges: dict[str, list[float | None]] = field(default_factory=dict)
    sampling_seed: int = 0
    split_seed: int = 0
    simulator: dict[str, Any] | None = None
    design_scheme: str = "saltelli"
    design_runs: int | None = None
    adaptive: dict[str, Any] | None = None
    test_design: dict[str, Any] | None = None
    test_seed: int = 0

    @property
    def is_user_model(self) -> bool:
        """Whether these are the settings of a user model (they have a ``simulator``)."""
        return self.simulator is not None

    @property
    def is_saltelli(self) -> bool:
        """Whether the entry's design is a Saltelli design (the 0D Sobol' indices need one)."""
        return self.design_scheme == "saltelli"

    @property
    def is_adaptive(self) -> bool:
        """Whether the entry's design is chosen in waves (``scheme: adaptive``)."""
        return self.design_scheme == "adaptive"

    def runs(self, n_inputs: int) -> int:
        """0D runs of the entry's design over ``n_inputs`` sampled inputs (an adaptive
        design's budget: the most it runs)."""
        if self.is_adaptive:
            return int((self.adaptive or {})["budget"])
        return design_runs(self.design_scheme, n_inputs, self.base_samples, self.second_order,
                           self.design_runs)

    def test_runs(self, n_inputs: int, test_fraction: float) -> int:
        """0D runs of the entry's independent test set (0 without one): its ``runs``, or
        as many as the paper's protocol holds out of the design (``test_fraction`` x its
        runs, at least :data:`MIN_TEST_RUNS`)."""
        if self.test_design is None:
            return 0
        if self.test_design["runs"] is not None:
            return int(self.test_design["runs"])
        return max(MIN_TEST_RUNS, round(test_fraction * self.runs(n_inputs)))


def model_of(config: dict[str, Any], key: str) -> str:
    """The model of the study entry ``key``: a built-in model (``perfusion``, ``liver``,
    ``pah``, ...) or, for a user model, the key itself.

    A study may hold one model several times under keys of its own (``pah`` and
    ``pah_pre``, say), each entry naming its model with ``model:``; an entry whose key is
    a model name may leave it out.
    """
    return config["models"].get(key, {}).get("model") or key


def is_user_model(config: dict[str, Any], key: str) -> bool:
    """Whether the study entry ``key`` is a user model (it has a ``simulator:`` block)."""
    return config["models"].get(key, {}).get("simulator") is not None


def model_settings(config: dict[str, Any], name: str) -> ModelSettings:
    """Settings of the study entry ``name`` from a validated config (global values, then
    the entry's overrides). ``name`` is the entry's key; the settings' ``name`` is its model.
    Seeds derive from the key, so two entries of one model get independent designs."""
    own = config["models"].get(name, {})  # a model used only by, e.g., Morris screening
    sampling = config["sampling"]
    design = own.get("design") or {}
    return ModelSettings(
        name=model_of(config, name),
        variant=own.get("variant"),
        space_file=own.get("space_file"),
        options=dict(own.get("options", {})),
        base_samples=int(own.get("base_samples", sampling["base_samples"])),
        second_order=bool(own.get("second_order", sampling["second_order"])),
        filter_ranges=dict(own.get("filter_ranges", {})),
        sampling_seed=derive_seed(config["seed"], "sampling", name),
        split_seed=derive_seed(config["seed"], "split", name),
        simulator=copy.deepcopy(own["simulator"]) if own.get("simulator") is not None
        else None,
        design_scheme=design.get("scheme", "saltelli"),
        design_runs=design.get("runs"),
        adaptive={k: v for k, v in design.items() if k != "scheme"}
        if design.get("scheme") == "adaptive" else None,
        test_design=test_design_of(config, name),
        test_seed=derive_seed(config["seed"], "test_design", name),
    )


def test_design_of(config: dict[str, Any], key: str) -> dict[str, Any] | None:
    """The independent test set of study entry ``key`` (``{"scheme", "runs"}``, ``runs``
    None for the held-out rows' count: :meth:`ModelSettings.test_runs`), or None.

    A built-in entry takes the study's ``test_design`` section unless it sets its own
    (key by key) or ``test_design: false``; a user entry has one only when it sets its
    own block, whose missing keys come from the section."""
    own = config["models"].get(key, {})
    entry = own.get("test_design")
    if entry is False:
        return None
    if entry is None and own.get("simulator") is not None:
        return None
    section = config.get("test_design") or {}
    merged = {"scheme": section.get("scheme", "sobol"), "runs": section.get("runs")}
    merged.update(entry or {})
    runs = merged["runs"]
    return {"scheme": str(merged["scheme"]), "runs": None if runs is None else int(runs)}


def enabled_models(config: dict[str, Any]) -> list[str]:
    """Names of the models the study runs, in config order."""
    return [name for name, own in config["models"].items() if own.get("enabled", True)]


def space_file_of(config: dict[str, Any], name: str) -> str:
    """The parameter-space file of study entry ``name``, relative to the working dir."""
    own = config["models"].get(name, {}).get("space_file")
    return own or f"config/models/{model_of(config, name)}.yaml"


def variants_of(config: dict[str, Any], key: str) -> tuple[str, ...]:
    """The variants of study entry ``key``'s model, first the default: a built-in model's
    catalog line's, ``("default",)`` for a user model (``ValueError`` for an entry that is
    neither)."""
    if is_user_model(config, key):
        return ("default",)
    return builtin_variants(model_of(config, key))


def simulation_batch_size(config: dict[str, Any]) -> int:
    """``simulation.batch_size`` of a study config (raw or validated; the schema's default
    when unset): the samples simulated together in every simulation and Morris job.

    A performance knob only: results do not depend on it, so rules read it from the config
    in their scripts, not from ``params:`` (a params change makes Snakemake rerun a job).
    """
    simulation = (config or {}).get("simulation") or {}
    if "batch_size" in simulation:
        return int(simulation["batch_size"])
    return int(schema_default("simulation", "batch_size"))


def surrogate_methods(config: dict[str, Any], name: str) -> list[str]:
    """The metamodel methods swept on model ``name``: those of the study that apply to it
    (a scalar method on a model with scalar outputs, a signal method only on a model with
    a signal output: an output of size > 1), in the study's order."""
    surrogates = config["surrogates"]
    if not surrogates["enabled"]:
        return []
    chosen = config["models"].get(name, {}).get("methods", surrogates["methods"])
    space = load_parameter_space(space_file_of(config, name))
    return methods_for(space, list(chosen))


def model_space(settings: ModelSettings) -> ParameterSpace:
    """The parameter space of ``settings``' model, its options settled (a built-in model's
    against its shipped file, a user model's against its own file), without building the
    model: what a job that plots or reads the space needs (signal time grids, say)."""
    user = settings.is_user_model
    path = settings.space_file or shipped_space_file(settings.name)
    return settle_space_options(
        load_parameter_space(path), settings.options,
        f"config field models.{settings.name}.options" if user else None,
        builtin=None if user else settings.name,
    )


def build_model(settings: ModelSettings, threads: int = 1) -> Model:
    """The model of ``settings``: for a built-in model its variant, parameter-space file
    and option overrides (:func:`metacirc.models.load_model`); for a user model the
    :class:`metacirc.models.user.model.UserModel` running its ``simulator`` with ``threads``
    threads (samples run side by side)."""
    if settings.is_user_model:
        return build_user_model(settings, threads)
    return load_model(
        settings.name,
        variant=settings.variant,
        space_file=settings.space_file,
        options=settings.options,
    )


def settings_from_dict(data: dict[str, Any]) -> ModelSettings:
    """Rebuild :class:`ModelSettings` from its ``dataclasses.asdict`` form (rule params;
    the fields a rule leaves out take their defaults)."""
    return ModelSettings(**data)


#: Keys of the ``history_matching`` section that name its target, not a setting of the waves.
TARGET_KEYS = ("entry", "measurements", "fixed_inputs")
#: Keys of the section that are no setting of the waves (:class:`HistoryMatchingSettings`).
NOT_WAVE_KEYS = ("enabled", "posterior", *TARGET_KEYS)


@dataclass(frozen=True)
class MatchingTarget:
    """What the ``history_matching`` section matches (:func:`matching_target`).

    ``entry``: the study entry whose 0D model runs the waves; ``measurements``: output ->
    ``{value, relative_error}`` (the output's unit; the half-width of the uniform error
    relative to ``|value|``), None when the section gives none for an entry other than
    ``uq.pre_model`` (:func:`metacirc.study.checks.history_matching_problems` reports it);
    ``fixed_inputs``: sampled input -> value held (its unit); ``patient``: the PAH patient
    of the ``uq`` section (the shunt predictive and the comparison with the full-design
    posterior follow); ``runs``: whether the stage runs; ``folder``: its results folder;
    ``label``: the name of its log and benchmark files (``patient`` or the entry);
    ``measurements_field``, ``fixed_field``: the config fields the two come from
    (``history_matching.measurements`` or ``uq.measurements``, and the same for
    ``fixed_inputs``).
    """

    entry: str
    measurements: dict[str, dict[str, float]] | None
    fixed_inputs: dict[str, float]
    patient: bool
    runs: bool
    folder: str
    label: str
    measurements_field: str
    fixed_field: str

    def as_dict(self) -> dict[str, Any]:
        """The target's ``measurements`` and ``fixed_inputs`` (rule params of the stage)."""
        return {"entry": self.entry, "measurements": self.measurements,
                "fixed_inputs": self.fixed_inputs}


def matching_target(config: dict[str, Any]) -> MatchingTarget:
    """The target of a validated study's ``history_matching`` section.

    ``entry`` defaults to ``uq.pre_model``; on that entry ``measurements`` and
    ``fixed_inputs`` default to the ``uq`` section's (each on its own), elsewhere to none
    and ``{}``. The
    target is the PAH patient (``patient``) when it is ``uq.pre_model`` and the ``uq``
    section is enabled; its results then stay in ``results/<uq.post_model>/history_matching``
    (the default study's). Without ``entry`` the stage runs only with the ``uq`` section,
    as before the section could name one.
    """
    section, uq = config["history_matching"], config["uq"]
    entry = section.get("entry") or uq["pre_model"]
    on_patient = entry == uq["pre_model"]
    measurements = section.get("measurements") or (uq["measurements"] if on_patient else None)
    fixed = section.get("fixed_inputs", uq["fixed_inputs"] if on_patient else {})
    patient = on_patient and bool(uq["enabled"])
    runs = bool(section["enabled"]) and ("entry" in section or bool(uq["enabled"]))
    return MatchingTarget(
        entry=entry, measurements=dict(measurements) if measurements is not None else None,
        fixed_inputs={k: float(v) for k, v in fixed.items()}, patient=patient, runs=runs,
        folder=(f"results/{uq['post_model']}/history_matching" if patient
                else f"results/{entry}/history_matching"),
        label="patient" if patient else entry,
        measurements_field=("history_matching.measurements" if "measurements" in section
                            or not on_patient else "uq.measurements"),
        fixed_field=("history_matching.fixed_inputs" if "fixed_inputs" in section
                     or not on_patient else "uq.fixed_inputs"))
