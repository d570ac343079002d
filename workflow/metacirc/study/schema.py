"""The study schema: loading it, filling in its method and model lists, validating a study
config against it, and checking a config file's YAML syntax.

The workflow validates the study with :func:`validate_config` against
``workflow/schemas/config.schema.yaml``, listing every error with its field and what it
allows; what the schema cannot say is :mod:`metacirc.study.checks`'.
"""

from __future__ import annotations

import copy
import json
from pathlib import Path
from typing import Any

import jsonschema
import yaml

from metacirc.models.catalog import model_names
from metacirc.surrogates.registry import method_names

SCHEMA_PATH = Path(__file__).resolve().parents[2] / "schemas" / "config.schema.yaml"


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


def schema_default(*path: str) -> Any:
    """The schema's default of the field ``path`` (``"simulation", "batch_size"``), or
    None where it has none."""
    node = _schema()
    for key in path:
        node = node["properties"][key]
    return node.get("default")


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
