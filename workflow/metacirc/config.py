"""Study configuration: validation against the schema and per-model settings.

The workflow (``workflow/rules/common.smk``) validates the study with
:func:`validate_config` against ``workflow/schemas/config.schema.yaml``, listing every error
with its field and what it allows, then checks each model's options and parameter-space
file (:func:`check_models`) before any job runs; tests and the Python API call the same
functions. The module also resolves each model's settings from the global sections and
the model's own overrides, so that rules read one settled value.
"""

from __future__ import annotations

import copy
import json
import sys
import zlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import jsonschema
import numpy as np
import yaml

SCHEMA_PATH = Path(__file__).resolve().parents[1] / "schemas" / "config.schema.yaml"


class ConfigError(ValueError):
    """The study configuration breaks its schema."""


def _schema() -> dict[str, Any]:
    with SCHEMA_PATH.open() as handle:
        return yaml.safe_load(handle)


def user_entries(config: dict[str, Any] | None) -> list[str]:
    """Keys of the study's user-model entries (those with a ``simulator:`` block), in
    config order; works on a raw or a validated config."""
    models = (config or {}).get("models") or {}
    return [key for key, own in models.items()
            if isinstance(own, dict) and own.get("simulator") is not None]


def study_schema(config: dict[str, Any] | None = None) -> dict[str, Any]:
    """The study schema with its model and method lists filled in: from the catalog
    (:data:`metacirc.models.catalog.CATALOG`), ``models.<name>.model`` is one of the
    built-in models, ``morris.model`` one of them or a user-model entry of ``config``;
    from the surrogate registry (:data:`metacirc.surrogates.registry.METHODS`),
    ``models.<name>.methods``, ``surrogates.methods`` and the keys of
    ``surrogates.settings`` are registered methods."""
    from metacirc.models.catalog import model_names
    from metacirc.surrogates.registry import method_names

    schema = _schema()
    builtins = model_names()
    entry = schema["properties"]["models"]["additionalProperties"]["properties"]
    entry["model"]["enum"] = builtins
    morris = schema["properties"]["morris"]["properties"]["model"]
    morris["enum"] = builtins + [k for k in user_entries(config) if k not in builtins]
    surrogates = schema["properties"]["surrogates"]["properties"]
    for node in (entry["methods"]["items"], surrogates["methods"]["items"],
                 surrogates["settings"]["propertyNames"]):
        node["enum"] = method_names()
    return schema


def _fill_defaults(instance: dict[str, Any], schema: dict[str, Any]) -> None:
    """Fill missing properties with their schema defaults, recursively into objects."""
    for key, sub in schema.get("properties", {}).items():
        if key not in instance and "default" in sub:
            instance[key] = copy.deepcopy(sub["default"])
        if isinstance(instance.get(key), dict) and sub.get("type") == "object":
            _fill_defaults(instance[key], sub)


def _field(error: jsonschema.ValidationError) -> str:
    path = ".".join(str(p) for p in error.absolute_path)
    return path or "<top level>"


def validate_config(config: dict[str, Any] | None) -> dict[str, Any]:
    """Check ``config`` against the schema and return a copy with defaults filled in.

    Raises :class:`ConfigError` naming every offending field and what it allows.
    """
    config = copy.deepcopy(config or {})
    schema = study_schema(config)
    validator = jsonschema.Draft202012Validator(schema)
    errors = sorted(validator.iter_errors(config), key=lambda e: list(e.absolute_path))
    if errors:
        lines = [f"config field {_field(e)}: {e.message}" for e in errors]
        raise ConfigError("invalid study configuration:\n  " + "\n  ".join(lines))
    _fill_defaults(config, schema)
    return config


def check_yaml_syntax(path: str | Path) -> None:
    """Check that the study config file ``path`` parses as YAML (or JSON).

    A syntax error is a :class:`ConfigError` naming the file, the line and the column
    (Snakemake's own loader says only that the file is not valid JSON or YAML). Only the
    syntax is checked; the values are :func:`validate_config`'s. A missing file is left to
    Snakemake.
    """
    path = Path(path)
    if not path.is_file():
        return
    text = path.read_text(encoding="utf-8")
    try:
        json.loads(text)  # Snakemake reads a JSON config first
        return
    except ValueError:
        pass
    try:
        for _ in yaml.compose_all(text, Loader=yaml.SafeLoader):
            pass
    except yaml.MarkedYAMLError as error:
        raise ConfigError(_yaml_error_message(path, error)) from None
    except yaml.YAMLError as error:
        raise ConfigError(f"{path}: not valid YAML: {error}") from None


def _yaml_error_message(path: Path, error: yaml.MarkedYAMLError) -> str:
    """``FILE, line L, column C: not valid YAML: PROBLEM (CONTEXT at line L', column C')``."""
    mark = error.problem_mark or error.context_mark
    where = f"{path}, line {mark.line + 1}, column {mark.column + 1}" if mark else str(path)
    message = f"{where}: not valid YAML: {error.problem or error.context}"
    if error.context and error.problem and error.context_mark:
        context = error.context_mark
        message += f" ({error.context} at line {context.line + 1}, column {context.column + 1})"
    if "'\\t'" in message:
        message += "; YAML indents with spaces, not tabs"
    return message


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
    from metacirc.parameters import load_parameter_space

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


def derive_seed(seed: int, *labels: str) -> int:
    """A 32-bit seed for one stage, derived from the master seed and stage labels.

    Stages get independent streams, and changing one label changes only that stream.
    """
    keys = [zlib.crc32(label.encode()) for label in labels]
    return int(np.random.SeedSequence([seed, *keys]).generate_state(1)[0])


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
        from metacirc.sampling import design_runs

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
    from metacirc.models.catalog import variants_of as builtin_variants

    if is_user_model(config, key):
        return ("default",)
    return builtin_variants(model_of(config, key))


def _user_entry_problems(config: dict[str, Any], key: str) -> list[str]:
    """What makes user-model entry ``key`` unusable before its file is read: a ``model:``,
    a key that is a built-in model's name, a missing ``space_file``."""
    from metacirc.models.catalog import CATALOG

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
    adaptive_keys = ("initial", "batch", "budget", "candidates", "target", "emulator_runs")
    if scheme == "adaptive":
        from metacirc.adaptive import adaptive_problems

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
    from metacirc.models.catalog import CATALOG, check_interface
    from metacirc.models.options import OptionError, settle_space_options
    from metacirc.parameters import ParameterSpaceError, load_parameter_space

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
            from metacirc.models.user.spec import simulator_problems

            errors.extend(simulator_problems(
                settings.simulator, f"config field models.{key}.simulator", space))
    if errors:
        raise ConfigError("invalid study configuration:\n  " + "\n  ".join(errors))


def simulation_batch_size(config: dict[str, Any]) -> int:
    """``simulation.batch_size`` of a study config (raw or validated; the schema's default
    when unset): the samples simulated together in every simulation and Morris job.

    A performance knob only: results do not depend on it, so rules read it from the config
    in their scripts, not from ``params:`` (a params change makes Snakemake rerun a job).
    """
    simulation = (config or {}).get("simulation") or {}
    if "batch_size" in simulation:
        return int(simulation["batch_size"])
    return int(_schema()["properties"]["simulation"]["properties"]["batch_size"]["default"])


def surrogate_methods(config: dict[str, Any], name: str) -> list[str]:
    """The metamodel methods swept on model ``name``: those of the study that apply to it
    (a scalar method on a model with scalar outputs, a signal method only on a model with
    a signal output: an output of size > 1), in the study's order."""
    from metacirc.parameters import load_parameter_space
    from metacirc.surrogates.registry import methods_for

    surrogates = config["surrogates"]
    if not surrogates["enabled"]:
        return []
    chosen = config["models"].get(name, {}).get("methods", surrogates["methods"])
    space = load_parameter_space(space_file_of(config, name))
    return methods_for(space, list(chosen))


def check_surrogates(config: dict[str, Any]) -> None:
    """Check each method's setting overrides against the method's settings: their names,
    types and ranges (the registry's), every problem listed at once."""
    from metacirc.surrogates.registry import setting_problems

    problems = []
    for method, overrides in config["surrogates"]["settings"].items():
        try:
            found = setting_problems(method, overrides)
        except ValueError as error:  # an unknown method
            found = [str(error)]
        problems += [f"config field surrogates.settings.{method}.{line}" for line in found]
    if problems:
        raise ConfigError("\n".join(problems))


def model_space(settings: ModelSettings):  # -> metacirc.parameters.ParameterSpace
    """The parameter space of ``settings``' model, its options settled (a built-in model's
    against its shipped file, a user model's against its own file), without building the
    model: what a job that plots or reads the space needs (signal time grids, say)."""
    from metacirc.models.catalog import shipped_space_file
    from metacirc.models.options import settle_space_options
    from metacirc.parameters import load_parameter_space

    user = settings.is_user_model
    path = settings.space_file or shipped_space_file(settings.name)
    return settle_space_options(
        load_parameter_space(path), settings.options,
        f"config field models.{settings.name}.options" if user else None,
        builtin=None if user else settings.name,
    )


def build_model(settings: ModelSettings, threads: int = 1):  # -> metacirc.models.base.Model
    """The model of ``settings``: for a built-in model its variant, parameter-space file
    and option overrides (:func:`metacirc.models.load_model`); for a user model the
    :class:`metacirc.models.user.model.UserModel` running its ``simulator`` with ``threads``
    threads (samples run side by side)."""
    if settings.is_user_model:
        from metacirc.models.user.model import build_user_model

        return build_user_model(settings, threads)
    from metacirc.models import load_model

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


def main(paths: list[str]) -> int:
    """``python -m metacirc.config FILE...``: check study config files (their YAML syntax,
    with line and column, then the schema); print each file's problems; exit status 1 if
    any."""
    failed = 0
    for path in paths:
        try:
            check_yaml_syntax(path)
            with open(path, encoding="utf-8") as handle:
                validate_config(yaml.safe_load(handle))
        except (ConfigError, OSError) as error:
            failed += 1
            print(f"{path}: {error}" if isinstance(error, OSError) else error, file=sys.stderr)
        else:
            print(f"{path}: valid study config")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
