"""Parse-time checks of a study: what the schema cannot check because it needs the
parameter-space files, the catalog or the registry.

:func:`check_study` is the one entry point (the workflow calls it from
``workflow/rules/common.smk`` once the config is validated): each entry's model, variant,
parameter-space file, options, filter ranges, design and user-model ``simulator:`` block
(:func:`check_models`), the methods' setting overrides (:func:`check_surrogates`), that
the study runs something, the shard count, and the application sections ``sensitivity``,
``inverse``, ``uq``, ``posterior``, ``identifiability`` and ``history_matching``
(:func:`check_applications`: that a bar-chart output, a UQ measurement or a held input
names an output or input of the right study entry, that held values lie inside their
input's bounds, that the UQ's two entries are the pre- and post-intervention variants of
Model 2 with a differentiable metamodel, and which inverse checks will run). Each raises
one :class:`~metacirc.study.schema.ConfigError` listing every problem, each naming its
config field and what it allows, and returns the warnings (what is allowed but worth a
word); the ``*_problems`` functions return the lines themselves.

Light on purpose: reads the parameter-space files only (no model is compiled, no
TensorFlow, no numba).
"""

from __future__ import annotations

import itertools
from typing import Any

from metacirc.adaptive import adaptive_problems
from metacirc.analysis.history_matching import RULES, HistoryMatchingSettings, _as_schedule
from metacirc.models.catalog import CATALOG, check_interface
from metacirc.models.options import OptionError, settle_space_options
from metacirc.models.user.spec import simulator_problems, simulator_warnings
from metacirc.parameters import Parameter, ParameterSpace, ParameterSpaceError, load_parameter_space
from metacirc.study.entries import (
    NOT_WAVE_KEYS,
    enabled_models,
    is_user_model,
    matching_target,
    model_of,
    model_settings,
    space_file_of,
    surrogate_methods,
    variants_of,
)
from metacirc.study.roles import (
    entry_space,
    estimated_inputs,
    inverse_entries,
    inverse_role,
    uq_method,
)
from metacirc.study.schema import ConfigError, schema_default, user_entries
from metacirc.surrogates.registry import ROLES, setting_problems

#: The model the patient UQ runs on, and the variant each of its two roles needs.
UQ_MODEL = "pah"
UQ_ROLES = {"pre_model": "pre", "post_model": "post"}
#: The post-intervention outputs the UQ's comparison with Pant et al. 2022 reads.
UQ_COMPARED_OUTPUTS = ("qp_qs_ratio", "lv_stroke_volume", "rv_stroke_volume")


def _bounds_text(parameter: Parameter) -> str:
    unit = f" {parameter.unit}" if parameter.unit not in ("", "1") else ""
    return f"[{parameter.low:g}, {parameter.high:g}]{unit}"


def held_input_problems(
    field: str, values: dict[str, float], space: ParameterSpace, key: str
) -> list[str]:
    """Problems of inputs held at given values (``name -> value``, in the input's unit):
    each must be a sampled input of entry ``key``'s space, its value inside its bounds.
    ``field`` is the config field holding ``values`` (``uq.fixed_inputs``)."""
    problems = []
    sampled = [p.name for p in space.sampled_inputs]
    for name, value in values.items():
        if name not in space.input_names:
            problems.append(
                f"config field {field}.{name}: not an input of study entry {key} (model "
                f"{space.name}); its sampled inputs are {sampled}"
            )
            continue
        parameter = space.input(name)
        if not parameter.sampled:
            problems.append(
                f"config field {field}.{name}: input {name} of study entry {key} is not "
                f"sampled (sampled: false in {space.source}, held at its default "
                f"{parameter.default:g}), so its metamodel has no such input; the sampled "
                f"inputs are {sampled}"
            )
        elif not parameter.low <= float(value) <= parameter.high:
            problems.append(
                f"config field {field}.{name}: {value:g} is outside the bounds "
                f"{_bounds_text(parameter)} of input {name} of study entry {key} "
                f"({space.source}); give a value in {_bounds_text(parameter)}"
            )
    return problems


def _uq_entry_problems(
    config: dict[str, Any], field: str
) -> tuple[list[str], ParameterSpace | None]:
    """Problems of ``uq.pre_model`` or ``uq.post_model``, and the entry's space if usable."""
    uq = config["uq"]
    key = uq[field]
    variant = UQ_ROLES[field]
    role = "pre-intervention model (no shunt)" if variant == "pre" else (
        "post-intervention model (with the shunt)")
    wanted = f"an entry of model {UQ_MODEL} with variant {variant}"
    suitable = [k for k in enabled_models(config) if model_of(config, k) == UQ_MODEL
                and (model_settings(config, k).variant or "post") == variant]
    hint = f"entries that fit: {suitable}" if suitable else "the study has none"
    where = f"config field uq.{field}: {key!r}"
    if key not in config["models"]:
        return [f"{where} is not a study entry (entries are {list(config['models'])}); the "
                f"{role} must be {wanted} ({hint}), or set uq.enabled: false"], None
    if key not in enabled_models(config):
        return [f"{where} is a study entry with enabled: false; enable it (the {role} must "
                f"be {wanted}) or set uq.enabled: false"], None
    model = model_of(config, key)
    if model != UQ_MODEL:
        return [f"{where} is an entry of model {model}; the {role} must be {wanted} "
                f"({hint}), or set uq.enabled: false"], None
    own = model_settings(config, key).variant or "post"
    if own != variant:
        return [f"{where} is model {UQ_MODEL} with variant {own}; the {role} must have "
                f"variant {variant} (models.{key}.variant; {hint})"], None
    space = entry_space(config, key)
    if space is None:
        return [], None
    if uq_method(config, key) is None:
        swept = surrogate_methods(config, key)
        why = "surrogates.enabled is false" if not config["surrogates"]["enabled"] else (
            f"its methods are {swept}")
        scalar_networks = ROLES["uq"].candidates()
        return [f"{where} sweeps no differentiable metamodel of its scalar outputs ({why}); "
                f"the UQ solves its inverse problems through one, so give entry {key} one of "
                f"{scalar_networks} (models.{key}.methods or surrogates.methods)"], space
    return [], space


def uq_problems(config: dict[str, Any]) -> list[str]:
    """Problems of the ``uq`` section of a validated study (none when it is disabled).

    The entries' roles (model ``pah``, variants ``pre`` and ``post``, each with a
    differentiable scalar metamodel); the measurements, outputs of the pre-intervention
    entry; ``fixed_inputs`` (held in the inverse UQ), sampled inputs of the
    pre-intervention entry inside their bounds, leaving at least one to estimate; and
    ``intervention`` (set for the forward UQ), sampled inputs of the post-intervention
    entry inside their bounds.
    """
    uq = config["uq"]
    if not uq["enabled"]:
        return []
    pre_problems, pre = _uq_entry_problems(config, "pre_model")
    post_problems, post = _uq_entry_problems(config, "post_model")
    problems = pre_problems + post_problems
    wanted = uq["reference_problems"]
    if wanted != "all" and int(wanted) > uq["samples"]:
        problems.append(
            f"config field uq.reference_problems: {wanted} is more than the {uq['samples']} "
            f"inverse problems (uq.samples); allowed: a number from 0 to {uq['samples']}, "
            f"or all"
        )
    if pre is not None:
        outputs = [o.name for o in pre.scalar_outputs]
        problems += [
            f"config field uq.measurements.{name}: not an output of the pre-intervention "
            f"entry {uq['pre_model']}; its outputs are {outputs}"
            for name in uq["measurements"] if name not in outputs
        ]
        problems += held_input_problems("uq.fixed_inputs", uq["fixed_inputs"], pre,
                                        uq["pre_model"])
        sampled = [p.name for p in pre.sampled_inputs]
        if sampled and set(sampled) <= set(uq["fixed_inputs"]):
            problems.append(
                f"config field uq.fixed_inputs: holds every sampled input of entry "
                f"{uq['pre_model']} ({sampled}), so the inverse UQ would estimate nothing; "
                f"leave at least one out"
            )
    if post is not None:
        problems += held_input_problems("uq.intervention", uq["intervention"], post,
                                        uq["post_model"])
    return problems


def sensitivity_problems(config: dict[str, Any]) -> tuple[list[str], list[str]]:
    """Problems and warnings of the ``sensitivity`` section of a validated study (none
    when it is disabled): each ``bar_outputs`` value must be a scalar output of its
    entry; a key that is no enabled study entry is ignored, with a warning."""
    sensitivity = config["sensitivity"]
    if not sensitivity["enabled"]:
        return [], []
    problems, warnings = [], []
    entries = enabled_models(config)
    for key, output in sensitivity["bar_outputs"].items():
        if key not in config["models"]:
            warnings.append(
                f"config field sensitivity.bar_outputs.{key}: not a study entry (entries are "
                f"{list(config['models'])}); it is ignored"
            )
            continue
        if key not in entries:
            continue  # a disabled entry: nothing to plot
        space = entry_space(config, key)
        if space is None:
            continue
        outputs = [o.name for o in space.scalar_outputs]
        if output not in outputs:
            problems.append(
                f"config field sensitivity.bar_outputs.{key}: {output!r} is not a scalar "
                f"output of study entry {key} (model {space.name}); its scalar outputs are "
                f"{outputs}"
            )
    return problems, warnings


def _inverse_entry_problems(
    key: str, entry: dict[str, Any], space: ParameterSpace
) -> list[str]:
    """Problems of ``inverse.entries.<key>``: estimated, fixed and shown inputs."""
    field = f"inverse.entries.{key}"
    sampled = [p.name for p in space.sampled_inputs]
    problems = [
        f"config field {field}.estimate[{k}]: {name!r} is not a sampled input of study entry "
        f"{key} (model {space.name}); its sampled inputs are {sampled}"
        for k, name in enumerate(entry.get("estimate") or []) if name not in sampled
    ]
    fixed = entry.get("fixed", {})
    problems += held_input_problems(f"{field}.fixed", fixed, space, key)
    both = [n for n in (entry.get("estimate") or []) if n in fixed]
    if both:
        problems.append(
            f"config field {field}.fixed: {both} are also in {field}.estimate; an input is "
            f"either estimated or held fixed"
        )
    estimated = estimated_inputs(entry, space)
    if not estimated:
        problems.append(
            f"config field {field}: estimates no input (every sampled input is held); "
            f"estimate at least one of {sampled}"
        )
    shown = entry.get("shown")
    if shown is not None and estimated and shown not in estimated:
        problems.append(
            f"config field {field}.shown: {shown!r} is not an estimated input of study entry "
            f"{key}; the estimated inputs are {estimated}"
        )
    return problems


def inverse_section_problems(config: dict[str, Any]) -> tuple[list[str], list[str]]:
    """Problems and warnings of the ``inverse`` section of a validated study (none when
    it is disabled).

    Warnings: an entry of ``inverse.models`` that is not an enabled study entry, or has no
    metamodel the check can use, is skipped; ``test_cases`` above the most test samples an
    entry can have (its runs x ``split.test_fraction``) is clipped; settings under
    ``inverse.entries`` of an entry whose check does not run are ignored. Problems: the
    estimated, fixed and shown inputs of ``inverse.entries``.
    """
    inverse = config["inverse"]
    if not inverse["enabled"]:
        return [], []
    problems, warnings = [], []
    entries = enabled_models(config)
    running = inverse_entries(config)
    for k, key in enumerate(inverse["models"]):
        where = f"config field inverse.models[{k}]: {key!r}"
        if key not in config["models"]:
            warnings.append(f"{where} is not a study entry (entries are "
                            f"{list(config['models'])}); its inverse check is skipped")
        elif key not in entries:
            warnings.append(f"{where} has enabled: false; its inverse check is skipped")
        elif key not in running:
            space = entry_space(config, key)
            signal = space is not None and inverse_role(space) == "inverse_signal"
            role = ROLES["inverse_signal" if signal else "inverse_scalars"]
            such_as = " or ".join(role.candidates())
            needs = (f"a differentiable signal metamodel such as {such_as} (its model has a "
                     f"signal output)") if signal else (
                f"a differentiable metamodel such as {such_as}")
            swept = surrogate_methods(config, key)
            why = "surrogates.enabled is false" if not config["surrogates"]["enabled"] else (
                f"it sweeps {swept}")
            warnings.append(f"{where} has no metamodel the inverse check can use: it needs "
                            f"{needs} and {why}; its inverse check is skipped")
    fraction = config["split"]["test_fraction"]
    default_entries = schema_default("inverse", "entries") or {}
    for key in running:
        space = entry_space(config, key)
        if space is None:
            continue
        settings = model_settings(config, key)
        if settings.test_design is not None:
            most = settings.test_runs(len(space.sampled_inputs), fraction)
            source = f"{most} runs of its test_design"
        else:
            runs = settings.runs(len(space.sampled_inputs))
            most = max(1, round(fraction * runs))
            source = f"{runs} runs x split.test_fraction {fraction:g}"
        if inverse["test_cases"] > most:
            warnings.append(
                f"config field inverse.test_cases: {inverse['test_cases']} problems, but study "
                f"entry {key} has at most {most} test samples ({source}, fewer after the "
                f"filter); its inverse check solves at most {most}"
            )
        problems += _inverse_entry_problems(key, inverse["entries"].get(key, {}), space)
    for key, entry in inverse["entries"].items():
        if key not in running and entry != default_entries.get(key):
            warnings.append(
                f"config field inverse.entries.{key}: study entry {key!r} has no inverse "
                f"check that runs (those that run: {running}); these settings are ignored"
            )
    return problems, warnings


def check_applications(config: dict[str, Any]) -> list[str]:
    """Check the ``sensitivity``, ``inverse``, ``uq``, ``posterior`` and ``identifiability``
    sections of a validated study
    against the parameter-space files; return the warnings.

    Raises :class:`ConfigError` listing every problem at once, each naming its config
    field and what it allows (the style of :func:`metacirc.study.checks.check_models`).
    """
    sensitivity, sensitivity_warnings = sensitivity_problems(config)
    inverse, inverse_warnings = inverse_section_problems(config)
    problems = (uq_problems(config) + sensitivity + inverse + posterior_problems(config)
                + history_matching_problems(config) + design_efficiency_problems(config))
    if problems:
        raise ConfigError("invalid study configuration:\n  " + "\n  ".join(problems))
    return sensitivity_warnings + inverse_warnings


def design_efficiency_problems(config: dict[str, Any]) -> list[str]:
    """What in the ``efficiency`` section (runs against accuracy) cannot run, each naming
    its config field: an entry that is no enabled study entry or has no independent test
    set or no scalar output, the settings' relations (the adaptive wave 0 above the largest
    size), the largest size beyond an entry's Saltelli design."""
    from metacirc.design_efficiency import efficiency_entries, efficiency_problems
    from metacirc.sampling import design_size

    section = config["efficiency"]
    if not section["enabled"]:
        return []
    where = "config field efficiency"
    problems = efficiency_problems(section, where)
    entries = efficiency_entries(config)
    if not entries:
        problems.append(f"{where}.models: empty, and no enabled study entry has an "
                        f"independent test set (test_design); name the entries to compare")
    running = enabled_models(config)
    for key in entries:
        if key not in running:
            problems.append(f"{where}.models: {key!r} is no enabled study entry; they are "
                            f"{running}")
            continue
        settings = model_settings(config, key)
        if settings.test_design is None:
            problems.append(f"{where}.models: {key!r} has no independent test set; give "
                            f"models.{key}.test_design (runs: ...)")
        space = load_parameter_space(space_file_of(config, key))
        if not space.scalar_outputs:
            problems.append(f"{where}.models: {key!r} has no scalar output to score")
        runs = design_size(len(space.sampled_inputs), settings.base_samples,
                           settings.second_order)
        if "saltelli" in section["schemes"] and max(section["sizes"]) > runs:
            problems.append(f"{where}.sizes: the largest, {max(section['sizes'])}, exceeds "
                            f"the {runs} rows of the Saltelli design of {key!r} "
                            f"(base_samples {settings.base_samples}); give smaller sizes, a "
                            f"larger models.{key}.base_samples, or drop saltelli from "
                            "efficiency.schemes")
    return problems


def history_matching_problems(config: dict[str, Any]) -> list[str]:
    """What in the ``history_matching`` section cannot run: its settings' relations (the
    candidates below a wave, the burn-in past the steps, too few walkers) and its target
    (:func:`metacirc.study.entries.matching_target`): an entry that is no
    enabled study entry, an entry other than ``uq.pre_model`` without ``measurements``, a
    measurement naming no scalar output of the entry (listing them) or with no error
    (value 0), fixed inputs that are not sampled or lie outside their bounds, or that
    leave nothing to estimate, a rule that needs more measurements than given; each
    naming its config field."""
    section = config["history_matching"]
    problems = []
    try:
        HistoryMatchingSettings.from_dict(
            {k: v for k, v in section.items() if k not in NOT_WAVE_KEYS})
    except ValueError as error:
        problems.append(str(error))
    target = matching_target(config)
    own = "history_matching." in target.measurements_field + target.fixed_field
    if not target.runs or (target.patient and not own):
        # the patient's entry, measurements and fixed inputs are the uq section's, checked
        # by uq_problems; the walkers against its estimated inputs by _sampler_problems
        return problems + _sampler_problems(config, section["posterior"], section["enabled"],
                                            "history_matching.posterior")
    key = target.entry
    where = f"config field history_matching.entry: {key!r}"
    if key not in config["models"]:
        return [*problems, f"{where} is not a study entry; the entries are "
                           f"{list(config['models'])}"]
    if key not in enabled_models(config):
        return [*problems, f"{where} is a study entry with enabled: false; enable it or "
                           f"match an enabled entry ({enabled_models(config)})"]
    space = entry_space(config, key)
    if space is None:
        return problems  # check_models reports the file
    outputs = [o.name for o in space.scalar_outputs]
    measurements = target.measurements
    if measurements is None:
        problems.append(f"config field history_matching.measurements: missing; history "
                        f"matching of study entry {key} (not uq.pre_model) needs its "
                        f"measurements, output -> {{value, relative_error}}, among its "
                        f"outputs {outputs}")
        measurements = {}
    field = target.measurements_field
    for name, measured in measurements.items():
        if name not in outputs:
            problems.append(f"config field {field}.{name}: not an output of study entry "
                            f"{key} (model {space.name}); its outputs are {outputs}")
        elif float(measured["value"]) * float(measured["relative_error"]) == 0:
            problems.append(f"config field {field}.{name}: value {measured['value']:g} with "
                            f"relative_error {measured['relative_error']:g} gives an "
                            f"observation sd of 0; allowed are a non-zero value and a "
                            f"relative_error in (0, 1)")
    fixed = target.fixed_inputs
    problems += held_input_problems(target.fixed_field, fixed, space, key)
    sampled = [p.name for p in space.sampled_inputs]
    estimated = [name for name in sampled if name not in fixed]
    if sampled and not estimated:
        problems.append(f"config field {target.fixed_field}: holds every sampled input of "
                        f"study entry {key} ({sampled}), so the history matching would "
                        f"estimate nothing; leave at least one out")
    if measurements:
        for rule in dict.fromkeys(_as_schedule(section["rule"])):
            if RULES.get(rule, 0) > len(measurements):
                problems.append(f"config field history_matching.rule: {rule} needs at least "
                                f"{RULES[rule]} measurements, {field} has "
                                f"{len(measurements)}; allowed with them: "
                                f"{[r for r, k in RULES.items() if k <= len(measurements)]}")
    sampler = section["posterior"]
    if sampler["burn_in"] >= sampler["steps"]:
        problems.append(f"config field history_matching.posterior.burn_in: "
                        f"{sampler['burn_in']} must be below history_matching.posterior.steps "
                        f"({sampler['steps']})")
    if estimated and sampler["walkers"] < 2 * len(estimated):
        problems.append(f"config field history_matching.posterior.walkers: "
                        f"{sampler['walkers']} is below twice the {len(estimated)} inputs the "
                        f"posterior samples ({2 * len(estimated)}, emcee's minimum)")
    return problems


def _sampler_problems(config: dict[str, Any], sampler: dict[str, Any], enabled: bool,
                      where: str) -> list[str]:
    """An emcee sampler's settings (``steps``, ``burn_in``, ``walkers``) under the config
    field ``where``: the burn-in below the steps, at least two walkers per input the
    patient's posterior samples (emcee's minimum)."""
    problems = []
    if sampler["burn_in"] >= sampler["steps"]:
        problems.append(f"config field {where}.burn_in: {sampler['burn_in']} must be below "
                        f"{where}.steps ({sampler['steps']})")
    uq = config["uq"]
    if enabled and uq["enabled"] and uq["pre_model"] in config["models"]:
        space = load_parameter_space(space_file_of(config, uq["pre_model"]))
        estimated = [p for p in space.sampled_inputs if p.name not in uq["fixed_inputs"]]
        if sampler["walkers"] < 2 * len(estimated):
            problems.append(f"config field {where}.walkers: {sampler['walkers']} is below "
                            f"twice the {len(estimated)} inputs the posterior samples "
                            f"({2 * len(estimated)}, emcee's minimum)")
    return problems


def posterior_problems(config: dict[str, Any]) -> list[str]:
    """What in the ``posterior`` and ``identifiability`` sections cannot run, each naming
    its config field (checked when the workflow is read, before any job)."""
    posterior = config["posterior"]
    problems = _sampler_problems(config, posterior, posterior["enabled"], "posterior")
    clinical = config["identifiability"]["clinical"]
    edges = list(clinical["bands"])
    if any(b <= a for a, b in itertools.pairwise(edges)):
        problems.append(f"config field identifiability.clinical.bands: {edges} must ascend")
    if (config["identifiability"]["enabled"] and clinical["enabled"]
            and clinical["model"] in config["models"]):
        space = load_parameter_space(space_file_of(config, clinical["model"]))
        names = [p.name for p in space.sampled_inputs]
        for field, wanted in (("held", list(clinical["held"])), ("target", [clinical["target"]])):
            unknown = [n for n in wanted if n not in names]
            if unknown:
                problems.append(f"config field identifiability.clinical.{field}: {unknown} are "
                                f"not sampled inputs of {clinical['model']}; they are {names}")
        if clinical["target"] in clinical["held"]:
            problems.append("config field identifiability.clinical.held: holds the target "
                            f"{clinical['target']!r}, which is to be estimated")
    return problems


def check_study_runs_something(config: dict[str, Any]) -> None:
    """A validated study must run something: an enabled entry of ``models`` or Morris'
    screening. A study with every entry ``enabled: false`` is a :class:`ConfigError`."""
    if enabled_models(config) or config["morris"]["enabled"]:
        return
    raise ConfigError(
        f"config field models: every entry has enabled: false ({sorted(config['models'])}) "
        f"and morris.enabled is false, so the study would run nothing; enable an entry "
        f"(remove its enabled: false) or the Morris screening"
    )


def check_shards(config: dict[str, Any], shards: int) -> list[str]:
    """Check the number of simulation shards of a validated study; return warnings.

    ``shards`` is the count in force: ``simulation.shards``, or Snakemake's
    ``--set-scatter simulate=K``. Fewer than one shard is a :class:`ConfigError` (nothing
    would be simulated); more shards than an entry has runs is a warning naming the entry,
    since the extra shard jobs are empty.
    """
    configured = config["simulation"]["shards"]
    origin = (
        "config field simulation.shards" if shards == configured
        else f"--set-scatter simulate={shards} (config field simulation.shards is {configured})"
    )
    if shards < 1:
        raise ConfigError(
            f"{origin}: {shards} simulation shards would simulate nothing; "
            f"give at least 1 (at most the number of runs of each study entry)"
        )
    warnings = []
    for key in enabled_models(config):
        settings = model_settings(config, key)
        space = load_parameter_space(space_file_of(config, key))
        runs = settings.runs(len(space.sampled_inputs))
        if shards > runs:
            warnings.append(
                f"{origin}: {shards} shards for the {runs} runs of study entry {key}, so "
                f"{shards - runs} of its shard jobs will be empty; {runs} shards or fewer "
                f"would do"
            )
    return warnings


def _user_entry_problems(config: dict[str, Any], key: str) -> list[str]:
    """What makes user-model entry ``key`` unusable before its file is read: a ``model:``,
    a key that is a built-in model's name, a missing ``space_file``."""
    own = config["models"][key]
    where = f"config field models.{key}"
    problems = []
    if own.get("model") is not None:
        problems.append(
            f"{where}.model: an entry with simulator: is a user model and names no built-in "
            f"model; remove model: (or simulator:, to run the built-in model "
            f"{own['model']!r})"
        )
    if key in CATALOG:
        problems.append(
            f"{where}: {key!r} is a built-in model, so a user model (an entry with "
            f"simulator:) cannot take its name; give the entry a key of its own (built-in "
            f"models are {sorted(CATALOG)})"
        )
    if not own.get("space_file"):
        problems.append(
            f"{where}.space_file: a user model (an entry with simulator:) must name its "
            f"parameter-space file (a YAML file in the format of config/models/*.yaml, "
            f"relative to the working directory)"
        )
    return problems


def design_problems(config: dict[str, Any], key: str) -> list[str]:
    """What is wrong with entry ``key``'s ``design`` block that the schema cannot say: a
    point-set scheme (sobol, lhs) without ``runs``, ``runs`` beside a saltelli design
    (whose size comes from ``base_samples``), an adaptive design without ``initial``,
    ``batch`` or ``budget`` or with a budget below ``initial``, or an adaptive setting
    under another scheme."""
    design = config["models"][key].get("design") or {}
    scheme = design.get("scheme", "saltelli")
    where = f"config field models.{key}.design"
    adaptive_keys = ("initial", "batch", "budget", "candidates", "target", "emulator_runs",
                     "success_power")
    if scheme == "adaptive":
        missing = [k for k in ("initial", "batch", "budget") if design.get(k) is None]
        if missing:
            return [f"{where}.{k}: an 'adaptive' design needs {k} (an integer; see "
                    f"config/README.md)" for k in missing]
        if design.get("runs") is not None:
            return [f"{where}.runs: an 'adaptive' design spends budget, not runs; remove runs"]
        return [f"config field {problem}"
                for problem in adaptive_problems(design, f"models.{key}.design")]
    stray = [k for k in adaptive_keys if design.get(k) is not None]
    if stray:
        return [f"{where}.{stray[0]}: only an 'adaptive' design takes {stray[0]} (scheme is "
                f"{scheme!r}); remove it, or choose scheme 'adaptive'"]
    if scheme != "saltelli" and design.get("runs") is None:
        return [f"{where}.runs: a {scheme!r} design needs its number of 0D runs (an integer "
                f">= 2); only scheme 'saltelli' takes its size from base_samples"]
    if scheme == "saltelli" and design.get("runs") is not None:
        return [f"{where}.runs: a 'saltelli' design has (2d+2)N runs set by base_samples and "
                f"second_order, not runs; remove runs, or choose scheme 'sobol' or 'lhs'"]
    return []


def check_models(config: dict[str, Any]) -> None:
    """Check what the schema cannot: each entry's model and variant, its parameter-space
    file (for a built-in model, against the shipped file's inputs and outputs), its option
    keys and values, its filter ranges, the time grid of its signals and, for a user
    model, its ``simulator:`` block.

    Reads the parameter-space files only (no model is compiled, no numba function is
    called), so that a misspelt option, a bad option value or a file that does not fit
    its model fails before any job runs. Raises :class:`ConfigError` listing every
    problem, each naming its config field (or file) and what is allowed.
    """
    errors: list[str] = []
    morris = config["morris"]
    studied = []
    for key in enabled_models(config):
        if is_user_model(config, key):
            problems = _user_entry_problems(config, key)
            errors.extend(problems)
            if not problems:
                studied.append(key)
        elif model_of(config, key) in CATALOG:
            studied.append(key)
        else:
            errors.append(
                f"config field models.{key}.model: {key!r} is not a model name, so the entry "
                f"must say which model it is; allowed models are {sorted(CATALOG)} (or give "
                f"it a simulator: block and a space_file to make it a user model)"
            )
    for key in studied:
        errors.extend(design_problems(config, key))
    checks = [
        (key, model_settings(config, key).variant, f"models.{key}.variant") for key in studied
    ]
    if morris["enabled"]:
        checks += [
            (morris["model"], variant, f"morris.variants[{k}]")
            for k, variant in enumerate(morris["variants"])
        ]
    checked: set[str] = set()
    for key, variant, field_name in checks:
        allowed = variants_of(config, key)
        if variant is not None and variant not in allowed:
            errors.append(
                f"config field {field_name}: model {model_of(config, key)!r} has no variant "
                f"{variant!r}; allowed variants are {list(allowed)}"
            )
        if key in checked:
            continue
        checked.add(key)
        settings = model_settings(config, key)
        user = settings.is_user_model
        own_file = config["models"].get(key, {}).get("space_file")
        field_of_file = f"config field models.{key}{'.space_file' if own_file else ''}"
        try:
            space = load_parameter_space(space_file_of(config, key))
            if not user:
                check_interface(settings.name, space)
        except ParameterSpaceError as error:
            errors.append(f"{field_of_file}: {error}")
            continue
        try:
            space = settle_space_options(
                space, settings.options, f"config field models.{key}.options",
                builtin=None if user else settings.name,
            )
        except OptionError as error:
            errors.extend(error.problems)
        else:
            for signal in space.signal_outputs:
                try:
                    space.signal_times(signal.name)
                except ParameterSpaceError as error:
                    errors.append(f"{field_of_file}: {error}")
        try:
            space.with_ranges(settings.filter_ranges)
        except ParameterSpaceError as error:
            errors.append(f"config field models.{key}.filter_ranges: {error}")
        if user:
            errors.extend(simulator_problems(
                settings.simulator, f"config field models.{key}.simulator", space))
    if errors:
        raise ConfigError("invalid study configuration:\n  " + "\n  ".join(errors))


def check_surrogates(config: dict[str, Any]) -> None:
    """Check each method's setting overrides against the method's settings: their names,
    types and ranges (the registry's), every problem listed at once."""
    problems = []
    for method, overrides in config["surrogates"]["settings"].items():
        try:
            found = setting_problems(method, overrides)
        except ValueError as error:  # an unknown method
            found = [str(error)]
        problems += [f"config field surrogates.settings.{method}.{line}" for line in found]
    if problems:
        raise ConfigError("\n".join(problems))


def check_study(config: dict[str, Any], shards: int) -> list[str]:
    """Every parse-time check of a validated study, in the order the workflow needs them;
    return the warnings.

    ``shards`` is the simulation shard count in force (``simulation.shards`` or
    ``--set-scatter simulate=K``). Raises :class:`ConfigError` at the first group of
    checks that finds a problem (the entries' models and files first, since the later
    checks read those files), listing every problem of that group.
    """
    check_models(config)
    check_surrogates(config)
    check_study_runs_something(config)
    warnings = check_applications(config)  # sensitivity, inverse, uq (raises on a problem)
    for key in user_entries(config):  # a command without {inputs}/{outputs}: allowed, but say so
        warnings += simulator_warnings(config["models"][key]["simulator"],
                                       f"models.{key}.simulator")
    return warnings + check_shards(config, shards)
