"""``config/README.md``, rendered from the study schema, the model catalog and the
parameter-space files.

The README is generated, never edited by hand, so that it cannot drift from what the
workflow checks: ``tests/test_config_docs.py`` fails when the file differs from the text
rendered here. Regenerate it after changing ``workflow/schemas/config.schema.yaml``, the
catalog (``workflow/metacirc/models/catalog.py``) or a file of ``config/models/``::

    python -m metacirc.config_docs config/README.md     # write it (atomically)
    python -m metacirc.config_docs                      # print it
    python -m metacirc.config_docs --check config/README.md   # exit 1 if it is stale

The renderer handles what JSON schemas of studies use: nested objects, ``$ref`` into
``$defs`` (local keys such as ``default`` or ``description`` win over the referenced ones),
enums, type lists, string patterns, arrays and their items, ``additionalProperties`` maps
(a row for the map, then rows for its values under ``<name>``), ``propertyNames`` enums,
numeric bounds and defaults.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

import yaml

from metacirc.io import atomic_path
from metacirc.study.schema import study_schema
from metacirc.surrogates.registry import METHODS, setting_docs

#: The repository root (this file is workflow/metacirc/config_docs.py).
REPO = Path(__file__).resolve().parents[2]
MODELS_DIR = REPO / "config" / "models"
README_PATH = REPO / "config" / "README.md"
REGENERATE = "python -m metacirc.config_docs config/README.md"

_FIELD_HEADER = "| Field | Type | Default | Allowed | Description |\n|---|---|---|---|---|"


def _one_line(text: Any) -> str:
    """Prose for a Markdown table cell: whitespace collapsed; ``|``, ``*`` and ``<`` escaped
    (so that ``<model>`` is not taken for an HTML tag, nor ``a*b*c`` for emphasis)."""
    line = " ".join(str(text).split())
    for char, escaped in (("|", "\\|"), ("*", "\\*"), ("<", "&lt;")):
        line = line.replace(char, escaped)
    return line


def _inline(text: Any) -> str:
    """A short literal (unit, symbol) as inline code; empty stays empty."""
    text = " ".join(str(text).split())
    return f"`{text}`".replace("|", "\\|") if text else ""


def _value(value: Any) -> str:
    """A YAML-like flow rendering of a value (``true``, ``null``, ``[1, 2]``, ``{a: 1}``)."""
    if value is None:
        return "null"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return value if value else "''"
    if isinstance(value, dict):
        return "{" + ", ".join(f"{k}: {_value(v)}" for k, v in value.items()) + "}"
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_value(v) for v in value) + "]"
    return repr(value)


def _code(value: Any) -> str:
    return "`" + _value(value).replace("|", "\\|") + "`"


def _resolve(node: dict[str, Any], schema: dict[str, Any]) -> dict[str, Any]:
    """``node`` with a local ``$ref`` (``#/$defs/...``) merged in; local keys win."""
    ref = node.get("$ref")
    if not ref:
        return node
    if not ref.startswith("#/"):
        raise ValueError(f"only local $ref into the same schema are supported, got {ref!r}")
    target: Any = schema
    for part in ref[2:].split("/"):
        target = target[part]
    merged = {**_resolve(target, schema), **node}
    merged.pop("$ref")
    return merged


def _type(node: dict[str, Any], schema: dict[str, Any]) -> str:
    """The node's type in words: ``integer``, ``string or null``, ``list of integer`` ..."""
    types = node.get("type")
    if types is None:
        if "enum" in node:
            kinds = sorted({type(v).__name__ for v in node["enum"]})
            names = {"int": "integer", "str": "string", "float": "number", "bool": "boolean"}
            types = [names.get(k, k) for k in kinds]
        elif "properties" in node or "additionalProperties" in node:
            types = "object"
        else:
            return "any"
    if isinstance(types, str):
        types = [types]
    words = []
    for kind in types:
        if kind == "array":
            items = node.get("items")
            item = _type(_resolve(items, schema), schema) if isinstance(items, dict) else "any"
            words.append(f"list of {item}")
        elif kind == "object":
            extra = node.get("additionalProperties")
            if isinstance(extra, dict) and not node.get("properties"):
                words.append(f"mapping of name → {_type(_resolve(extra, schema), schema)}")
            else:
                words.append("mapping")
        else:
            words.append(kind)
    return " or ".join(words)


def _bounds(node: dict[str, Any]) -> list[str]:
    parts = []
    for key, sign in (
        ("minimum", "≥"),
        ("exclusiveMinimum", ">"),
        ("maximum", "≤"),
        ("exclusiveMaximum", "<"),
    ):
        if key in node:
            parts.append(f"{sign} {_value(node[key])}")
    return parts


def _allowed(node: dict[str, Any], schema: dict[str, Any]) -> str:
    """What the schema allows beyond the type: enum values, bounds, sizes, key names."""
    parts = []
    if "enum" in node:
        parts.append("one of " + ", ".join(_code(v) for v in node["enum"]))
    parts += _bounds(node)
    if "pattern" in node:
        parts.append(f"a string matching {_inline(node['pattern'])}")
    if "minItems" in node or "maxItems" in node:
        low, high = node.get("minItems"), node.get("maxItems")
        if low is not None and low == high:
            parts.append(f"exactly {low} items")
        else:
            if low is not None:
                parts.append(f"at least {low} item{'s' if low != 1 else ''}")
            if high is not None:
                parts.append(f"at most {high} items")
    if node.get("uniqueItems"):
        parts.append("no repeats")
    items = node.get("items")
    if isinstance(items, dict):
        inner = _allowed(_resolve(items, schema), schema)
        if inner:
            parts.append(f"each item {inner}")
    names = node.get("propertyNames")
    if isinstance(names, dict) and "enum" in names:
        parts.append("keys: " + ", ".join(_code(v) for v in names["enum"]))
    if "minProperties" in node:
        count = node["minProperties"]
        parts.append(f"at least {count} entr{'y' if count == 1 else 'ies'}")
    if node.get("required"):
        parts.append("requires " + ", ".join(f"`{k}`" for k in node["required"]))
    if node.get("additionalProperties") is False and node.get("properties"):
        parts.append("no other keys")
    return "; ".join(parts)


def _rows(
    path: str, node: dict[str, Any], schema: dict[str, Any], describe: bool = True
) -> list[str]:
    """Table rows of ``node`` at dotted ``path`` and of everything nested in it.

    ``describe=False`` leaves the first row's description out (said above the table).
    """
    node = _resolve(node, schema)
    default = _code(node["default"]) if "default" in node else ""
    description = _one_line(node.get("description", "")) if describe else ""
    rows = [
        f"| `{path}` | {_type(node, schema)} | {default} | {_allowed(node, schema)} "
        f"| {description} |"
    ]
    for key, sub in node.get("properties", {}).items():
        rows += _rows(f"{path}.{key}", sub, schema)
    extra = node.get("additionalProperties")
    if isinstance(extra, dict):
        extra = _resolve(extra, schema)
        if extra.get("properties") or isinstance(extra.get("additionalProperties"), dict):
            rows += _rows(f"{path}.<name>", extra, schema)
    items = node.get("items")
    if isinstance(items, dict) and _resolve(items, schema).get("properties"):
        rows += _rows(f"{path}[]", items, schema)
    return rows


def _study_section(schema: dict[str, Any]) -> list[str]:
    lines = [
        "## Study fields (`config/config.yaml`)",
        "",
        _one_line(schema.get("description", "")),
        "",
        "Each section below is one top-level key of the study. Dotted names are nested keys "
        "(`simulation.shards` is `shards:` under `simulation:`); `<name>` stands for a key "
        "you choose (a model of `models:`, say), `[]` for each item of a list. A field "
        "without a default is optional and unset unless given.",
        "",
    ]
    for key, node in schema.get("properties", {}).items():
        lines += [f"### `{key}`", ""]
        resolved = _resolve(node, schema)
        nested = bool(resolved.get("properties")) or isinstance(
            resolved.get("additionalProperties"), dict
        )
        if nested and resolved.get("description"):
            lines += [_one_line(resolved["description"]), ""]
        lines += [_FIELD_HEADER, *_rows(key, node, schema, describe=not nested), ""]
    return lines


def _range(entry: dict[str, Any]) -> str:
    value = entry.get("range")
    if value is None:
        return ""
    low, high = value
    return f"[{_value(low)}, {_value(high)}]".replace("null", "open")


def _model_section(path: Path, shown: str) -> list[str]:
    data = yaml.safe_load(path.read_text()) or {}
    inputs = data.get("inputs") or []
    outputs = data.get("outputs") or []
    options = data.get("options") or {}
    sampled = sum(1 for p in inputs if p.get("sampled", True))
    signals = [o for o in outputs if o.get("size", 1) > 1]
    title = data.get("title", data.get("name", path.stem))
    lines = [f"### `{shown}`: {_one_line(title)}", ""]
    if data.get("description"):
        lines += [_one_line(data["description"]), ""]
    summary = (
        f"Model `{data.get('name', path.stem)}`: {len(inputs)} inputs ({sampled} sampled), "
        f"{len(outputs)} outputs"
    )
    if signals:
        sizes = ", ".join(f"`{o['name']}` of {o['size']} samples" for o in signals)
        summary += f" (signals: {sizes})"
    lines += [summary + f", {len(options)} options.", ""]
    lines += [
        "| Input | Symbol | Unit | Low | High | Default | Sampled | Description |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for p in inputs:
        cells = [
            f"`{p.get('name')}`",
            _inline(p.get("symbol", "")),
            _inline(p.get("unit")),
            _value(p.get("low")),
            _value(p.get("high")),
            _value(p.get("default")),
            "yes" if p.get("sampled", True) else "no",
            _one_line(p.get("description", "")),
        ]
        lines.append("| " + " | ".join(cells) + " |")
    lines += [
        "",
        "| Output | Unit | Physiological range | Size | Description |",
        "|---|---|---|---|---|",
    ]
    for o in outputs:
        lines.append(
            f"| `{o.get('name')}` | {_inline(o.get('unit'))} | {_range(o)} "
            f"| {o.get('size', 1)} | {_one_line(o.get('description', ''))} |"
        )
    if options:
        lines += ["", "| Option | Default |", "|---|---|"]
        lines += [f"| `{name}` | {_code(value)} |" for name, value in options.items()]
    return [*lines, ""]


def _models_section(models_dir: Path) -> list[str]:
    shown_dir = f"{models_dir.parent.name}/{models_dir.name}"
    files = sorted(models_dir.glob("*.yaml"))
    lines = [
        f"## Parameter-space files (`{shown_dir}/`)",
        "",
        "A model's interface, one YAML file per model, read and checked on load (`low < high`, "
        "default inside, a unit on every entry, unique names; an error names the file, the "
        "entry and the problem). A study entry uses `config/models/<model>.yaml` unless its "
        "`space_file` names another file, which for a built-in model must keep the shipped "
        "file's input and output names (and each output's kind, signal or scalar); a user "
        "model's `space_file` is its own. Each file holds:",
        "",
        "- `name`, `title`, `description`: the model it configures;",
        '- `inputs`: every parameter with `name`, `symbol`, `unit` (`"1"` if dimensionless), '
        "`low`, `high`, `default`, `description` and `sampled` (default `true`: varied by the "
        "designs; `false`: held at its default);",
        "- `outputs`: every result with `name`, `unit`, `description`, an optional "
        "physiological `range: [low, high]` (null for an open end; the filter keeps runs "
        "inside every range, a study's `filter_ranges` overrides them) and `size` (default "
        "1; above 1 a signal stored as `size` columns `<name>_000` ...); a signal may also "
        "give its `time` grid (`{start, end, unit}`: `size` equispaced samples, both ends "
        "included; `start` and `end` are numbers or the names of options), its `features` "
        "(`peak_time`, `peak`, `area` -> the scalar output of the file each stands for) and "
        "`examples_input` (the input whose low and high values make its healthy and "
        "diseased examples in the figures);",
        "- `options`: the model's named settings (numerics, fixed physiology, scenario); a "
        "study's `options` replaces top-level keys of it. The comments in each file explain "
        "every option.",
        "",
        "Files: " + ", ".join(f"`{path.name}`" for path in files) + ".",
        "",
    ]
    for path in files:
        lines += _model_section(path, f"{shown_dir}/{path.name}")
    return lines


def _methods_section() -> list[str]:
    """One table per metamodel method: its settings, what each allows, its default
    (metacirc.surrogates.registry, where every setting's type and range are declared)."""
    lines = [
        "## Metamodel settings (`surrogates.settings.<method>`)",
        "",
        "Each method's settings with what they allow and their defaults, from the methods' "
        "registry (`workflow/metacirc/surrogates/registry.py`); a study overrides any of them "
        "under `surrogates.settings.<method>`, checked before any job runs.",
        "",
    ]
    for name, method in METHODS.items():
        lines += [f"### `{name}`: {method.label or name}", "",
                  "| setting | allowed | default | description |", "|---|---|---|---|"]
        lines += [f"| `{row['setting']}` | {_one_line(row['type'])} | `{row['default']}` | "
                  f"{_one_line(row['description'])} |" for row in setting_docs(name)]
        lines.append("")
    return lines


def render_config_readme(schema: dict[str, Any], models_dir: Path) -> str:
    """The text of ``config/README.md`` for ``schema`` and the files in ``models_dir``."""
    lines = [
        "# Configuring a metacirc study",
        "",
        "<!-- Generated from workflow/schemas/config.schema.yaml and config/models/*.yaml; "
        f"do not edit. Regenerate: {REGENERATE} -->",
        "",
        "A study is one YAML file, `config/config.yaml` by default (another with "
        "`snakemake --configfile my_study.yaml`). It is validated against "
        "`workflow/schemas/config.schema.yaml` before any job runs: a wrong value fails "
        "naming the field and what it allows, and variants, option names and filter-range "
        "names are checked against the parameter-space files. Every field has a default or "
        "is optional, so an empty file is a valid study. `.test/config/config.yaml` is a "
        "tiny study that runs in a minute.",
        "",
        *_study_section(schema),
        *_methods_section(),
        *_models_section(Path(models_dir)),
    ]
    while lines and lines[-1] == "":
        lines.pop()
    return "\n".join(lines) + "\n"


def render_repository_readme() -> str:
    """The README for this repository's schema (its model lists filled in from the
    catalog, :func:`metacirc.study.schema.study_schema`) and ``config/models``."""
    return render_config_readme(study_schema(), MODELS_DIR)


def write_atomically(text: str, target: Path) -> None:
    """Write ``text`` to ``target`` through a temporary file in its folder and a rename."""
    with atomic_path(target) as tmp:
        tmp.write_text(text)


def main(argv: list[str] | None = None) -> int:
    """Command line: print the README, write it to a path, or check a path is current."""
    parser = argparse.ArgumentParser(
        prog="python -m metacirc.config_docs", description=__doc__.splitlines()[0]
    )
    parser.add_argument("output", nargs="?", type=Path, help="file to write (default: stdout)")
    parser.add_argument(
        "--check", action="store_true", help="do not write; exit 1 if OUTPUT differs"
    )
    args = parser.parse_args(argv)
    text = render_repository_readme()
    if args.check:
        if args.output is None:
            parser.error("--check needs OUTPUT")
        current = args.output.read_text() if args.output.exists() else ""
        if current != text:
            print(f"{args.output} is out of date; regenerate it: {REGENERATE}", file=sys.stderr)
            return 1
        return 0
    if args.output is None:
        sys.stdout.write(text)
    else:
        write_atomically(text, args.output)
    return 0


if __name__ == "__main__":
    sys.exit(main())
