"""config/README.md is the text rendered from the schema and the parameter-space files, and
the catalog's conventions (.snakemake-workflow-catalog.yml, .test) hold."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import yaml
from metacirc.config_docs import REGENERATE, main, render_config_readme, render_repository_readme
from metacirc.study.schema import study_schema

REPO = Path(__file__).resolve().parents[1]
SNAKEMAKE = str(Path(sys.executable).with_name("snakemake"))


def test_config_readme_is_the_rendered_text():
    schema = study_schema()  # the schema file, its model lists filled in from the catalog
    current = (REPO / "config" / "README.md").read_text()
    assert current == render_config_readme(schema, REPO / "config" / "models"), (
        "config/README.md differs from what the schema (workflow/schemas/config.schema.yaml) "
        f"and config/models/*.yaml give; regenerate it from the repository root: {REGENERATE}"
    )


def _fields(node: dict, schema: dict, path: str) -> list[str]:
    """Every dotted field path of a schema node, as the README names them."""
    if "$ref" in node:
        name = node["$ref"].rsplit("/", 1)[-1]
        node = {**schema["$defs"][name], **node}
    paths = [path]
    for key, sub in node.get("properties", {}).items():
        paths += _fields(sub, schema, f"{path}.{key}")
    extra = node.get("additionalProperties")
    if isinstance(extra, dict) and extra.get("properties"):
        paths += _fields(extra, schema, f"{path}.<name>")
    return paths


def test_every_study_field_and_model_file_is_documented():
    schema = study_schema()
    text = render_config_readme(schema, REPO / "config" / "models")
    for key, node in schema["properties"].items():
        assert f"### `{key}`" in text
        for path in _fields(node, schema, key):
            assert f"| `{path}` |" in text, path
    for space in sorted((REPO / "config" / "models").glob("*.yaml")):
        data = yaml.safe_load(space.read_text())
        assert f"### `config/models/{space.name}`" in text
        for entry in data["inputs"] + data["outputs"]:
            assert f"| `{entry['name']}` |" in text, (space.name, entry["name"])
        for option in data.get("options", {}):
            assert f"| `{option}` |" in text, (space.name, option)


def test_the_model_lists_are_the_catalog_s():
    from metacirc.models.catalog import CATALOG

    text = render_config_readme(study_schema(), REPO / "config" / "models")
    allowed = "one of " + ", ".join(f"`{name}`" for name in CATALOG)
    assert f"| `models.<name>.model` | string |  | {allowed} |" in text
    assert f"| `morris.model` | string | `pah` | {allowed} |" in text


def test_renderer_handles_refs_enums_arrays_maps_and_defaults(tmp_path):
    schema = {
        "description": "A study.",
        "properties": {
            "size": {"$ref": "#/$defs/power", "default": 8, "description": "Local words."},
            "mode": {"enum": ["fast", "exact"], "default": "fast"},
            "limits": {
                "type": "object",
                "description": "Limits by name.",
                "propertyNames": {"enum": ["a", "b"]},
                "additionalProperties": {
                    "type": "object",
                    "required": ["low"],
                    "additionalProperties": False,
                    "properties": {"low": {"type": "number", "exclusiveMinimum": 0}},
                },
            },
            "sizes": {
                "type": "array",
                "items": {"type": "integer", "minimum": 10},
                "minItems": 1,
                "uniqueItems": True,
                "default": [10, 20],
            },
            "pairs": {
                "type": "object",
                "additionalProperties": {
                    "type": "array",
                    "minItems": 2,
                    "maxItems": 2,
                    "items": {"type": ["number", "null"]},
                },
            },
            "seed": {"type": ["integer", "null"], "default": None, "description": "a | b"},
        },
        "$defs": {"power": {"enum": [2, 4, 8], "description": "Referenced words."}},
    }
    (tmp_path / "toy.yaml").write_text(
        yaml.safe_dump(
            {
                "name": "toy",
                "title": "Toy",
                "inputs": [
                    {
                        "name": "x",
                        "unit": "mL",
                        "low": 0.0,
                        "high": 1.0,
                        "default": 0.5,
                        "description": "An input.",
                        "sampled": False,
                    },
                ],
                "outputs": [
                    {"name": "y", "unit": "mg*s/L", "description": "Out.", "range": [1, None]}
                ],
                "options": {"steps": 3, "valves": {"r": 0.1}},
            }
        )
    )
    text = render_config_readme(schema, tmp_path)
    assert "| `size` | integer | `8` | one of `2`, `4`, `8` | Local words. |" in text
    assert "| `mode` | string | `fast` | one of `fast`, `exact` |" in text
    assert "| `limits` | mapping of name → mapping |  | keys: `a`, `b` |" in text
    assert "| `limits.<name>` | mapping |  | requires `low`; no other keys |" in text
    assert "| `limits.<name>.low` | number |  | > 0 |" in text
    assert "Limits by name." in text
    assert (
        "| `sizes` | list of integer | `[10, 20]` | at least 1 item; no repeats; each item ≥ 10 |"
        in text
    )
    assert "| `pairs` | mapping of name → list of number or null |" in text
    assert "| `seed` | integer or null | `null` |  | a \\| b |" in text
    assert "| `x` |  | `mL` | 0.0 | 1.0 | 0.5 | no | An input. |" in text
    assert "| `y` | `mg*s/L` | [1, open] | 1 | Out. |" in text
    assert "| `valves` | `{r: 0.1}` |" in text


def test_command_line_writes_checks_and_prints(tmp_path, capsys):
    target = tmp_path / "README.md"
    assert main([str(target)]) == 0
    assert target.read_text() == render_repository_readme()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["README.md"]  # no temporary left
    assert main(["--check", str(target)]) == 0
    target.write_text("stale\n")
    assert main(["--check", str(target)]) == 1
    assert REGENERATE in capsys.readouterr().err
    assert main([]) == 0
    assert capsys.readouterr().out == render_repository_readme()


def test_catalog_settings_name_the_usage():
    settings = yaml.safe_load((REPO / ".snakemake-workflow-catalog.yml").read_text())
    usage = settings["usage"]
    assert set(usage["mandatory-flags"]) == {"desc", "flags"}
    assert usage["software-stack-deployment"]["conda"] is True
    assert usage["report"] is True


def test_catalog_test_study_is_a_valid_tiny_study():
    """``snakemake --directory .test`` plans the tiny study (the catalog's CI convention);
    every job, whatever a run of it left in .test (``--forceall``, ``--nolock``)."""
    result = subprocess.run(
        [SNAKEMAKE, "-n", "--directory", ".test", "--quiet", "rules", "--forceall", "--nolock"],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert result.returncode == 0, result.stdout[-3000:] + result.stderr[-3000:]
    planned = result.stdout + result.stderr
    assert "simulate_shard" in planned and "split_dataset" in planned
    assert "morris_screening" not in planned
