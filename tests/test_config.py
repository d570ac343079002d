"""The study config is checked against its schema, with the offending field named."""

from __future__ import annotations

import copy
import dataclasses

import pytest
import yaml
from metacirc.study.checks import check_models
from metacirc.study.entries import (
    build_model,
    enabled_models,
    is_user_model,
    model_settings,
    model_space,
    settings_from_dict,
)
from metacirc.study.schema import SCHEMA_PATH, ConfigError, validate_config
from metacirc.study.seeds import derive_seed
from snakemake.exceptions import WorkflowError
from snakemake.utils import validate


@pytest.fixture
def default_config(repo):
    with (repo / "config" / "config.yaml").open() as handle:
        return yaml.safe_load(handle)


def test_default_config_is_valid_and_gets_defaults(default_config):
    config = validate_config(default_config)
    assert config["split"]["test_fraction"] == 0.2
    assert config["simulation"]["batch_size"] >= 1
    assert enabled_models(config) == list(default_config["models"])


def test_empty_config_is_a_valid_study():
    config = validate_config({})
    assert list(config["models"]) == ["perfusion"]
    assert config["sampling"]["base_samples"] == 1024
    assert config["filter"]["train_on"] == "physiological"


@pytest.mark.parametrize(
    ("change", "field", "allowed"),
    [
        ({"models": {"liver": {"base_samples": 1000}}}, "models.liver.base_samples", "1024"),
        ({"models": {"Heart": {}}}, "models", "does not match"),
        ({"models": {"pah_pre": {"model": "lung"}}}, "models.pah_pre.model", "perfusion"),
        ({"simulation": {"shards": 0}}, "simulation.shards", "minimum"),
        ({"filter": {"train_on": "all"}}, "filter.train_on", "physiological"),
        ({"split": {"test_fraction": 1.5}}, "split.test_fraction", "maximum"),
        ({"sampling": {"second_order": "yes"}}, "sampling.second_order", "boolean"),
        ({"seed": -1}, "seed", "minimum"),
        ({"sampls": {}}, "<top level>", "sampls"),
        (
            {"models": {"perfusion": {"filter_ranges": {"peak_time": [1]}}}},
            "models.perfusion.filter_ranges.peak_time",
            "short",
        ),
    ],
)
def test_wrong_config_names_the_field(default_config, change, field, allowed):
    config = copy.deepcopy(default_config)
    for key, value in change.items():
        config[key] = value
    with pytest.raises(ConfigError) as error:
        validate_config(config)
    message = str(error.value)
    assert f"config field {field}:" in message
    assert allowed in message


def test_snakemake_validate_rejects_the_same_config(default_config):
    config = copy.deepcopy(default_config)
    config["simulation"] = {"shards": "four"}
    with pytest.raises(WorkflowError, match="four"):
        validate(config, str(SCHEMA_PATH))


def test_model_settings_take_overrides_then_globals(default_config):
    config = validate_config(
        {"models": {"liver": {"base_samples": 64}, "pah": {}}, "sampling": {"base_samples": 256}}
    )
    assert model_settings(config, "liver").base_samples == 64
    assert model_settings(config, "pah").base_samples == 256
    assert (
        model_settings(config, "liver").sampling_seed != model_settings(config, "pah").sampling_seed
    )


def test_derived_seeds_are_stable_and_distinct():
    assert derive_seed(1, "sampling", "liver") == derive_seed(1, "sampling", "liver")
    assert derive_seed(1, "sampling", "liver") != derive_seed(1, "split", "liver")
    assert derive_seed(1, "sampling", "liver") != derive_seed(2, "sampling", "liver")


@pytest.mark.parametrize(
    ("study", "field", "allowed"),
    [
        ({"models": {"pah": {"variant": "during"}}}, "models.pah.variant", "'post', 'pre'"),
        ({"models": {"liver": {"options": {"resektion": "left"}}}}, "models.liver", "resection"),
        (
            {"models": {"liver": {"options": {"resection": "middle"}}}},
            "models.liver.options.resection: 'middle'",
            "right or left",
        ),
        (
            {"models": {"perfusion": {"options": {"dose_mg": "abc"}}}},
            "models.perfusion.options.dose_mg: 'abc'",
            "a number > 0 (mg)",
        ),
        (
            {"models": {"perfusion": {"options": {"window_end_s": -5}}}},
            "models.perfusion.options.window_end_s: -5",
            "a number > 0 (s)",
        ),
        (
            {"models": {"liver": {"filter_ranges": {"portal_presure": [3, 30]}}}},
            "models.liver",
            "portal_pressure",
        ),
        (
            {"models": {"perfusion": {}}, "morris": {"model": "liver", "variants": ["post"]}},
            "morris.variants[0]",
            "'default'",
        ),
    ],
)
def test_model_settings_are_checked_against_the_parameter_spaces(
    study, field, allowed, repo, monkeypatch
):
    from metacirc.study.checks import check_models

    config = validate_config(study)
    monkeypatch.chdir(repo)  # space files are relative to the working dir, as in Snakemake
    with pytest.raises(ConfigError) as error:
        check_models(config)
    assert f"config field {field}" in str(error.value)
    assert allowed in str(error.value)


def test_the_schema_model_lists_come_from_the_catalog():
    from metacirc.models.catalog import CATALOG
    from metacirc.study.schema import study_schema

    schema = study_schema({"models": {"mine": {"simulator": {"callable": "m.py:f"}}}})
    entry = schema["properties"]["models"]["additionalProperties"]["properties"]
    assert entry["model"]["enum"] == list(CATALOG)
    assert schema["properties"]["morris"]["properties"]["model"]["enum"] == [*CATALOG, "mine"]
    with pytest.raises(ConfigError, match=r"config field morris\.model: 'lung' is not one of"):
        validate_config({"morris": {"model": "lung"}})


def test_a_study_may_hold_one_model_twice_under_its_own_keys(default_config):
    config = validate_config(
        {"models": {"pah": {}, "pah_pre": {"model": "pah", "variant": "pre"}}}
    )
    check_models(config)
    assert model_settings(config, "pah_pre").name == "pah"
    assert model_settings(config, "pah_pre").variant == "pre"
    assert model_settings(config, "pah_pre").sampling_seed != model_settings(
        config, "pah"
    ).sampling_seed


def test_an_entry_that_is_no_model_must_name_its_model():
    config = validate_config({"models": {"heart": {}}})
    with pytest.raises(ConfigError, match=r"models\.heart\.model: .*allowed models are"):
        check_models(config)


# ------------------------------------------------------------------------- user models

USER_SPACE = {
    "name": "double",
    "inputs": [
        {"name": "x", "unit": "1", "low": 0.0, "high": 1.0, "default": 0.5, "description": "x"},
        {"name": "c", "unit": "1", "low": 0.0, "high": 2.0, "default": 1.0, "description": "c",
         "sampled": False},
    ],
    "outputs": [{"name": "y", "unit": "1", "description": "y = 2 x", "range": [0.0, 2.0]}],
    "options": {"gain": 2.0, "solver": {"steps": 10, "tolerance": 1e-6}},
}

SIMULATE = """
import pandas as pd


def simulate(inputs):
    return pd.DataFrame({"y": 2.0 * inputs["x"].to_numpy()}, index=inputs.index)
"""


@pytest.fixture
def user_study(tmp_path, monkeypatch):
    """A working directory holding a user model's space file and callable; returns a
    function making a study whose entry ``mine`` is that model, with ``own`` merged in."""
    (tmp_path / "double.yaml").write_text(yaml.safe_dump(USER_SPACE, sort_keys=False))
    (tmp_path / "double.py").write_text(SIMULATE)
    monkeypatch.chdir(tmp_path)

    def study(key: str = "mine", **own) -> dict:
        entry = {"space_file": "double.yaml", "simulator": {"callable": "double.py:simulate"},
                 **own}
        return validate_config({"models": {key: {k: v for k, v in entry.items()
                                                 if v is not None}},
                                "morris": {"enabled": False}})

    return study


def test_a_user_entry_is_checked_and_settled(user_study):
    config = user_study(options={"solver": {"steps": 20}}, filter_ranges={"y": [0.0, 1.5]})
    check_models(config)
    assert is_user_model(config, "mine")
    settings = model_settings(config, "mine")
    assert settings.is_user_model and settings.name == "mine"
    assert settings.simulator == {"callable": "double.py:simulate"}
    assert settings_from_dict(dataclasses.asdict(settings)) == settings
    # its options: its own file's, completed by the study's key by key
    assert model_space(settings).options == {"gain": 2.0,
                                             "solver": {"steps": 20, "tolerance": 1e-6}}


def test_a_built_in_entry_has_no_simulator(default_config):
    config = validate_config(default_config)
    assert not is_user_model(config, "pah")
    assert model_settings(config, "pah").simulator is None
    assert not model_settings(config, "pah").is_user_model


@pytest.mark.parametrize(
    ("key", "own", "expected"),
    [
        ("mine", {"space_file": None},
         "config field models.mine.space_file: a user model (an entry with simulator:) must "
         "name its parameter-space file"),
        ("mine", {"model": "pah"},
         "config field models.mine.model: an entry with simulator: is a user model"),
        ("perfusion", {},
         "config field models.perfusion: 'perfusion' is a built-in model, so a user model"),
        ("mine", {"variant": "pre"},
         "config field models.mine.variant: model 'mine' has no variant 'pre'; allowed "
         "variants are ['default']"),
        ("mine", {"options": {"gian": 3.0, "solver": {"step": 3}}},
         "config field models.mine.options: unknown key(s) ['gian']; allowed keys are "
         "['gain', 'solver']"),
        ("mine", {"options": {"solver": {"step": 3}}},
         "config field models.mine.options.solver: unknown key(s) ['step']"),
        ("mine", {"filter_ranges": {"z": [0, 1]}},
         "config field models.mine.filter_ranges: double.yaml: filter range for unknown"),
        ("mine", {"space_file": "nowhere.yaml"},
         "config field models.mine.space_file: parameter-space file nowhere.yaml does not "
         "exist"),
        ("mine", {"simulator": {"callable": "double.py:simulat"}},
         "config field models.mine.simulator.callable: 'double.py:simulat' cannot be loaded"),
        ("mine", {"simulator": {"callable": "double.py:simulate", "command": ["./run"]}},
         "config field models.mine.simulator: give exactly one of 'callable'"),
    ],
)
def test_a_user_entry_names_the_field_that_is_wrong(user_study, key, own, expected):
    with pytest.raises(ConfigError) as error:
        check_models(user_study(key, **own))
    assert expected in str(error.value), str(error.value)


def test_a_user_space_file_is_checked_as_a_file_but_against_no_model(user_study, tmp_path):
    """A user file named like a built-in model is not held to that model's interface."""
    (tmp_path / "double.yaml").write_text(yaml.safe_dump({**USER_SPACE, "name": "pah"}))
    check_models(user_study())
    broken = {**USER_SPACE, "outputs": [{**USER_SPACE["outputs"][0], "range": [3, 1]}]}
    (tmp_path / "double.yaml").write_text(yaml.safe_dump(broken))
    with pytest.raises(ConfigError, match=r"config field models\.mine\.space_file: double\.yaml: "
                       r"outputs\[0\] \(y\): range low 3\.0 must be below high 1\.0"):
        check_models(user_study())


def test_the_schema_checks_a_simulator_block(user_study):
    with pytest.raises(ConfigError) as error:
        user_study(simulator={"callable": "double.py:simulate", "formats": "csv"})
    assert "config field models.mine.simulator:" in str(error.value)
    assert "formats" in str(error.value)
    with pytest.raises(ConfigError, match=r"config field models\.mine\.simulator\.format: 'xlsx'"):
        user_study(simulator={"command": ["./run"], "format": "xlsx"})


def test_morris_may_screen_a_user_entry(user_study):
    config = user_study()
    config["morris"] = {**config["morris"], "enabled": True, "model": "mine",
                        "variants": ["default"]}
    check_models(validate_config(config))
    config["morris"]["variants"] = ["post"]
    with pytest.raises(ConfigError, match=r"config field morris\.variants\[0\]: model 'mine' "
                       r"has no variant 'post'"):
        check_models(validate_config(config))


def test_a_user_entry_builds_its_user_model(user_study):
    import pandas as pd

    settings = model_settings(user_study(options={"gain": 3.0}), "mine")
    model = build_model(settings)
    assert type(model).__name__ == "UserModel"
    assert model.options["gain"] == 3.0 and model.options["solver"]["steps"] == 10
    table = model.simulate(pd.DataFrame({"x": [0.25, 0.5]}))
    assert list(table["status"]) == ["ok", "ok"]
    assert list(table["y"]) == [0.5, 1.0]
