"""The registry of metamodel methods: capabilities, setting types and ranges, the config
check built on them, and the schema that follows the registry."""

from __future__ import annotations

import pytest
import yaml
from metacirc.config import SCHEMA_PATH, ConfigError, check_surrogates, validate_config
from metacirc.surrogates.registry import (
    METHODS,
    method_names,
    method_settings,
    methods_serving,
    setting_docs,
    setting_problems,
)


def test_capabilities_select_methods_in_the_order_given():
    order = ["pce", "lstm", "nn_paper", "gp", "nn", "nn_signal"]
    assert methods_serving(order, differentiable=True) == ["lstm", "nn_paper", "nn", "nn_signal"]
    assert methods_serving(order, targets="signal") == ["lstm", "nn_signal"]
    assert methods_serving(order, targets="scalars", differentiable=True) == ["nn_paper", "nn"]
    assert methods_serving(order, analytic_sobol=True) == ["pce"]
    assert methods_serving(order, targets="scalars", differentiable=False,
                           analytic_sobol=False) == ["gp"]  # fmt: skip
    with pytest.raises(ValueError, match="unknown surrogate method 'rf'"):
        methods_serving(["rf"])


def test_every_default_is_allowed_and_every_setting_is_documented():
    for name, method in METHODS.items():
        assert setting_problems(name, method.defaults) == []
        rows = setting_docs(name)
        assert [row["setting"] for row in rows] == list(method.settings)
        assert all(row["type"] and row["description"] for row in rows)


@pytest.mark.parametrize(("method", "overrides", "line"), [
    ("nn", {"hidden_layers": "abc"},
     "hidden_layers: 'abc' is not allowed; allowed: a non-empty list of integers each >= 1"),
    ("nn", {"batch_size": 0}, "batch_size: 0 is not allowed; allowed: an integer >= 1"),
    ("nn", {"learning_rate": -0.01},
     "learning_rate: -0.01 is not allowed; allowed: a number in (0, 1]"),
    ("nn", {"validation_fraction": 1.5},
     "validation_fraction: 1.5 is not allowed; allowed: a number in (0, 1)"),
    ("nn", {"epochs": -5}, "epochs: -5 is not allowed; allowed: an integer >= 1"),
    ("nn", {"activation": "sigmoid"},
     "activation: 'sigmoid' is not allowed; allowed: one of relu, silu, tanh, gelu"),
    ("nn", {"log_outputs": 1}, "log_outputs: 1 is not allowed; allowed: true or false"),
    ("pce", {"max_degree": -1}, "max_degree: -1 is not allowed; allowed: an integer >= 1"),
    ("pce", {"q_values": []},
     "q_values: [] is not allowed; allowed: a non-empty list of numbers each in (0, 1]"),
    ("gp", {"noise_level": -1},
     "noise_level: -1 is not allowed; allowed: a number in [1e-10, 0.1]"),
    ("gp", {"max_train": 1.5},
     "max_train: 1.5 is not allowed; allowed: an integer >= 2, or null"),
])  # fmt: skip
def test_a_bad_value_names_the_setting_the_value_and_what_is_allowed(method, overrides, line):
    assert setting_problems(method, overrides) == [line]
    with pytest.raises(ValueError, match="surrogate method"):
        method_settings(method, overrides)


def test_allowed_values_pass():
    assert setting_problems("gp", {"max_train": None, "restarts": 0}) == []
    assert setting_problems("nn", {"hidden_layers": [3, 2], "epochs": 1.0}) == []


def test_the_study_check_lists_every_problem_with_its_config_field():
    config = validate_config({"surrogates": {"settings": {
        "nn": {"batch_size": 0, "epochs": 0, "hidden": [3]},
        "pce": {"q_values": []},
    }}})  # fmt: skip
    with pytest.raises(ConfigError) as error:
        check_surrogates(config)
    lines = str(error.value).splitlines()
    assert lines[0] == ("config field surrogates.settings.nn.batch_size: 0 is not allowed; "
                        "allowed: an integer >= 1")
    assert lines[1].startswith("config field surrogates.settings.nn.epochs: 0")
    assert lines[2].startswith("config field surrogates.settings.nn.hidden: unknown setting")
    assert lines[3].startswith("config field surrogates.settings.pce.q_values: []")
    assert len(lines) == 4
    check_surrogates(validate_config({"surrogates": {"settings": {"gp": {"max_train": 50}}}}))


def test_the_schema_names_the_registered_methods():
    schema = yaml.safe_load(SCHEMA_PATH.read_text())
    surrogates = schema["properties"]["surrogates"]["properties"]
    assert surrogates["methods"]["items"]["enum"] == method_names()
    assert surrogates["settings"]["propertyNames"]["enum"] == method_names()
