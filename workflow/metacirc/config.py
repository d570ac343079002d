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
    schema = _schema()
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
    from metacirc.sampling import design_size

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
        runs = design_size(len(space.sampled_inputs), settings.base_samples,
                           settings.second_order)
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


@dataclass(frozen=True)
class ModelSettings:
    """The settled settings of one model of a study."""

    name: str
    variant: str | None
    space_file: str | None
    options: dict[str, Any] = field(default_factory=dict)
    base_samples: int = 1024
    second_order: bool = True
    filter_ranges: dict[str, list[float | None]] = field(default_factory=dict)
    sampling_seed: int = 0
    split_seed: int = 0


def model_of(config: dict[str, Any], key: str) -> str:
    """The model (``perfusion``, ``liver``, ``pah``) of the study entry ``key``.

    A study may hold one model several times under keys of its own (``pah`` and
    ``pah_pre``, say), each entry naming its model with ``model:``; an entry whose key is
    a model name may leave it out.
    """
    return config["models"].get(key, {}).get("model") or key


def model_settings(config: dict[str, Any], name: str) -> ModelSettings:
    """Settings of the study entry ``name`` from a validated config (global values, then
    the entry's overrides). ``name`` is the entry's key; the settings' ``name`` is its model.
    Seeds derive from the key, so two entries of one model get independent designs."""
    own = config["models"].get(name, {})  # a model used only by, e.g., Morris screening
    sampling = config["sampling"]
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
    )


def enabled_models(config: dict[str, Any]) -> list[str]:
    """Names of the models the study runs, in config order."""
    return [name for name, own in config["models"].items() if own.get("enabled", True)]


def space_file_of(config: dict[str, Any], name: str) -> str:
    """The parameter-space file of study entry ``name``, relative to the working dir."""
    own = config["models"].get(name, {}).get("space_file")
    return own or f"config/models/{model_of(config, name)}.yaml"


def check_models(config: dict[str, Any]) -> None:
    """Check what the schema cannot: each entry's model and variant, its parameter-space
    file against the model's inputs and outputs, its option keys and values, and its
    filter ranges.

    Reads the parameter-space files only (no model is compiled, no numba function is
    called), so that a misspelt option, a bad option value or a file that does not fit
    its model fails before any job runs. Raises :class:`ConfigError` listing every
    problem, each naming its config field (or file) and what is allowed.
    """
    from metacirc.models import REGISTRY, VARIANTS
    from metacirc.models.options import OptionError
    from metacirc.parameters import ParameterSpaceError, load_parameter_space

    errors: list[str] = []
    morris = config["morris"]
    studied = []
    for key in enabled_models(config):
        if model_of(config, key) in REGISTRY:
            studied.append(key)
        else:
            errors.append(
                f"config field models.{key}.model: {key!r} is not a model name, so the entry "
                f"must say which model it is; allowed models are {sorted(REGISTRY)}"
            )
    checks = [
        (model_of(config, key), model_settings(config, key).variant, f"models.{key}.variant",
         key)
        for key in studied
    ]
    if morris["enabled"]:
        checks += [
            (morris["model"], variant, f"morris.variants[{k}]", morris["model"])
            for k, variant in enumerate(morris["variants"])
        ]
    checked: set[str] = set()
    for name, variant, field_name, key in checks:
        allowed = VARIANTS[name]
        if variant is not None and variant not in allowed:
            errors.append(
                f"config field {field_name}: model {name!r} has no variant {variant!r}; "
                f"allowed variants are {list(allowed)}"
            )
        if key in checked:
            continue
        checked.add(key)
        settings = model_settings(config, key)
        own_file = config["models"].get(key, {}).get("space_file")
        try:
            space = load_parameter_space(space_file_of(config, key))
        except ParameterSpaceError as error:
            errors.append(f"config field models.{key}{'.space_file' if own_file else ''}: "
                          f"{error}")
            continue
        try:
            space = space.with_options(settings.options, f"config field models.{key}.options")
        except OptionError as error:
            errors.extend(error.problems)
        try:
            space.with_ranges(settings.filter_ranges)
        except ParameterSpaceError as error:
            errors.append(f"config field models.{key}.filter_ranges: {error}")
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
    (a signal method only on a model with a signal output)."""
    from metacirc.assessment.sweep import methods_for
    from metacirc.parameters import load_parameter_space

    surrogates = config["surrogates"]
    if not surrogates["enabled"]:
        return []
    chosen = config["models"].get(name, {}).get("methods", surrogates["methods"])
    space = load_parameter_space(space_file_of(config, name))
    return methods_for(space, list(chosen))


def check_surrogates(config: dict[str, Any]) -> None:
    """Check each method's setting overrides against the method's settings (names only)."""
    from metacirc.surrogates.registry import method_settings

    for method, overrides in config["surrogates"]["settings"].items():
        try:
            method_settings(method, overrides)
        except ValueError as error:
            raise ConfigError(f"config field surrogates.settings.{method}: {error}") from error


def build_model(settings: ModelSettings):  # -> metacirc.models.Model (lazy import)
    """The model of ``settings``: its variant, parameter-space file and option overrides."""
    from metacirc.models import load_model

    return load_model(
        settings.name,
        variant=settings.variant,
        space_file=settings.space_file,
        options=settings.options,
    )


def settings_from_dict(data: dict[str, Any]) -> ModelSettings:
    """Rebuild :class:`ModelSettings` from its ``dataclasses.asdict`` form (rule params)."""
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
