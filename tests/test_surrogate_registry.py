"""The registry of metamodel methods: capabilities, setting types and ranges, the config
check built on them, and the schema that follows the registry."""

from __future__ import annotations

import pytest
from metacirc.study.checks import check_surrogates
from metacirc.study.schema import SCHEMA_PATH, ConfigError, study_schema, validate_config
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
    schema = study_schema()  # the method lists are filled in from the registry
    surrogates = schema["properties"]["surrogates"]["properties"]
    entry = schema["properties"]["models"]["additionalProperties"]["properties"]
    assert surrogates["methods"]["items"]["enum"] == method_names()
    assert surrogates["settings"]["propertyNames"]["enum"] == method_names()
    assert entry["methods"]["items"]["enum"] == method_names()
    schema_lines = SCHEMA_PATH.read_text().splitlines()  # the file keeps no list of its own
    assert not any("enum:" in line and "nn_ensemble" in line for line in schema_lines)
    with pytest.raises(ConfigError, match=r"surrogates\.methods\.0: 'kriging' is not one of"):
        validate_config({"surrogates": {"methods": ["kriging"]}})


def test_roles_name_registered_methods_and_choose_in_their_order():
    from metacirc.surrogates.registry import ROLES, role_method

    for name, role in ROLES.items():
        assert set(role.prefer) <= set(method_names()), name
        assert role.candidates(), f"no registered method serves role {name}"
    assert role_method("uq", ["pce", "nn_paper", "nn"]) == "nn"  # the default network first
    assert role_method("uq", ["pce", "nn_paper"]) == "nn_paper"
    assert role_method("uq", ["pce", "gp"]) is None
    assert role_method("signal", ["nn_signal", "lstm"]) == "nn_signal"  # the swept order
    assert role_method("inverse_signal", ["nn", "lstm"]) == "lstm"
    assert role_method("emulator_variance", ["nn", "gp"]) is None
    assert role_method("ensemble_sobol", ["nn", "nn_ensemble"]) == "nn_ensemble"
    with pytest.raises(ValueError, match="unknown method role"):
        role_method("calibration", ["nn"])
