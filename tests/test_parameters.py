"""Parameter-space files: shipped ones load; broken ones fail naming file, entry and problem."""

from __future__ import annotations

import copy

import numpy as np
import pandas as pd
import pytest
from metacirc.models import MODEL_CONFIG_DIR, REGISTRY
from metacirc.parameters import (
    ParameterSpaceError,
    full_inputs,
    load_parameter_space,
    parse_parameter_space,
)

VALID = {
    "name": "toy",
    "inputs": [
        {
            "name": "heart_rate",
            "unit": "1/min",
            "low": 50,
            "high": 100,
            "default": 70,
            "description": "heart rate",
        },
        {
            "name": "resistance",
            "unit": "mmHg*s/mL",
            "low": 0.5,
            "high": 2.0,
            "default": 1.0,
            "description": "resistance",
            "sampled": False,
        },
    ],
    "outputs": [
        {"name": "pressure", "unit": "mmHg", "description": "mean pressure", "range": [60, None]},
        {"name": "signal", "unit": "mg/L", "description": "a signal", "size": 3},
    ],
    "options": {"lobe": "right"},
}


@pytest.mark.parametrize("model", sorted(REGISTRY))
def test_shipped_parameter_spaces_load(model):
    path = MODEL_CONFIG_DIR / f"{model}.yaml"
    space = load_parameter_space(path)
    assert space.name == model
    assert space.sampled_inputs
    for p in space.inputs:
        assert p.low <= p.default <= p.high and p.unit


def test_valid_space_gives_columns_problem_and_defaults(write_space):
    space = load_parameter_space(write_space(VALID))
    assert space.output_columns == ["pressure", "signal_0", "signal_1", "signal_2"]
    assert space.salib_problem() == {"num_vars": 1, "names": ["heart_rate"], "bounds": [[50, 100]]}
    assert space.defaults() == {"heart_rate": 70.0, "resistance": 1.0}
    assert space.outputs[0].physiological_range == (60.0, None)


def _broken(path_to_field, value):
    data = copy.deepcopy(VALID)
    target = data
    for key in path_to_field[:-1]:
        target = target[key]
    if value is KeyError:
        del target[path_to_field[-1]]
    else:
        target[path_to_field[-1]] = value
    return data


@pytest.mark.parametrize(
    ("path", "value", "message"),
    [
        (("inputs", 0, "low"), 120, "inputs[0] (heart_rate): low 120.0 must be below high 100.0"),
        (("inputs", 0, "default"), 40, "default 40.0 lies outside [low, high] = [50.0, 100.0]"),
        (("inputs", 0, "unit"), "", "inputs[0] (heart_rate): unit must be a non-empty string"),
        (("inputs", 0, "unit"), KeyError, "inputs[0] (heart_rate): missing field 'unit'"),
        (("inputs", 1, "name"), "heart_rate", "input name 'heart_rate' appears more than once"),
        (("inputs", 0, "lo"), 1, "unknown field(s) ['lo']"),
        (("inputs", 0, "high"), "high", "high must be a number"),
        (("outputs", 0, "range"), [90, 60], "range low 90.0 must be below high 60.0"),
        (("outputs", 1, "size"), 0, "size must be a positive integer"),
        (("inputs", 0, "sampled"), False, "at least one input must have sampled: true"),
    ],
)
def test_broken_space_names_file_entry_and_problem(write_space, path, value, message):
    file = write_space(_broken(path, value), name="broken.yaml")
    with pytest.raises(ParameterSpaceError) as error:
        load_parameter_space(file)
    assert str(file) in str(error.value)
    assert message in str(error.value)


def test_missing_file_is_named(tmp_path):
    with pytest.raises(ParameterSpaceError, match=r"nowhere\.yaml does not exist"):
        load_parameter_space(tmp_path / "nowhere.yaml")


def test_option_and_range_overrides_are_checked():
    space = parse_parameter_space(VALID, "toy.yaml")
    assert space.with_options({"lobe": "left"}).options == {"lobe": "left"}
    with pytest.raises(ParameterSpaceError, match=r"unknown key\(s\) \['lob'\]"):
        space.with_options({"lob": "left"})
    assert space.with_ranges({"pressure": [70, 110]}).outputs[0].physiological_range == (70, 110)
    with pytest.raises(ParameterSpaceError, match="unknown output"):
        space.with_ranges({"flow": [0, 1]})


def test_full_inputs_fills_defaults_and_rejects_unknown_columns():
    space = parse_parameter_space(VALID, "toy.yaml")
    values = full_inputs(space, pd.DataFrame({"heart_rate": [60.0, 80.0]}))
    np.testing.assert_array_equal(values["resistance"], [1.0, 1.0])
    with pytest.raises(ParameterSpaceError, match=r"unknown input column\(s\) \['hr'\]"):
        full_inputs(space, pd.DataFrame({"hr": [60.0]}))


def test_a_file_that_names_a_model_is_checked_against_its_inputs(write_space):
    from metacirc.models.interfaces import INTERFACES

    data = copy.deepcopy(VALID)
    data["name"] = "perfusion"
    with pytest.raises(ParameterSpaceError) as error:
        load_parameter_space(write_space(data, name="named.yaml"))
    message = str(error.value)
    assert "named.yaml: inputs do not fit the perfusion model" in message
    assert "unknown resistance;" in message  # heart_rate is an input of Model 3
    assert "named.yaml: outputs do not fit the perfusion model" in message
    for name in INTERFACES["perfusion"].outputs:
        assert name in message
