"""The study config is checked against its schema, with the offending field named."""

from __future__ import annotations

import copy

import pytest
import yaml
from metacirc.config import (
    SCHEMA_PATH,
    ConfigError,
    check_models,
    derive_seed,
    enabled_models,
    model_settings,
    validate_config,
)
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
    from metacirc.config import check_models

    config = validate_config(study)
    monkeypatch.chdir(repo)  # space files are relative to the working dir, as in Snakemake
    with pytest.raises(ConfigError) as error:
        check_models(config)
    assert f"config field {field}" in str(error.value)
    assert allowed in str(error.value)


def test_registry_variants_match_the_model_classes():
    import importlib

    from metacirc.models import REGISTRY, VARIANTS

    for name, (module, cls) in REGISTRY.items():
        assert getattr(importlib.import_module(module), cls).variants == VARIANTS[name]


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
