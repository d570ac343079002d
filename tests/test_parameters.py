"""Parameter-space files: shipped ones load; broken ones fail naming file, entry and problem."""

from __future__ import annotations

import copy

import numpy as np
import pandas as pd
import pytest
from metacirc.models import CATALOG, MODEL_CONFIG_DIR
from metacirc.parameters import (
    SIGNAL_FEATURES,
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


@pytest.mark.parametrize("model", sorted(CATALOG))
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
    assert space.options == {"lobe": "right"}  # a copy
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


def test_a_file_that_names_a_model_is_checked_against_the_shipped_file(write_space):
    """Reading a file checks its format only; whether it fits a built-in model is the
    catalog's check, against the shipped file (the parameter-space layer knows no model)."""
    from metacirc.models.catalog import check_interface, shipped_space

    data = copy.deepcopy(VALID)
    data["name"] = "perfusion"
    space = load_parameter_space(write_space(data, name="named.yaml"))
    with pytest.raises(ParameterSpaceError) as error:
        check_interface("perfusion", space)
    message = str(error.value)
    assert "named.yaml: inputs do not fit the perfusion model" in message
    assert "unknown resistance;" in message  # heart_rate is an input of Model 3
    assert "named.yaml: outputs do not fit the perfusion model" in message
    for output in shipped_space("perfusion").outputs:
        assert output.name in message


def test_the_parameter_space_layer_imports_no_model_layer():
    import subprocess
    import sys

    script = (
        "import sys\n"
        "import metacirc.parameters\n"
        "assert not [m for m in sys.modules if m.startswith('metacirc.models')], sys.modules\n"
    )
    subprocess.run([sys.executable, "-c", script], check=True, timeout=60)


# ------------------------------------------------------------------------- signal outputs

SIGNAL = {
    "name": "concentration",
    "unit": "mg/L",
    "description": "a signal",
    "size": 5,
    "time": {"start": 0.0, "end": "window_end_s", "unit": "s"},
    "features": {"peak": "peak_value", "area": "area"},
    "examples_input": "stenosis",
}


def _signal_space(change=None) -> dict:
    data = {
        "name": "toy_signal",
        "inputs": [
            {"name": "stenosis", "unit": "1", "low": 0, "high": 0.9, "default": 0,
             "description": "s"},
        ],
        "outputs": [
            copy.deepcopy(SIGNAL),
            {"name": "peak_value", "unit": "mg/L", "description": "peak"},
            {"name": "area", "unit": "mg*s/L", "description": "area"},
        ],
        "options": {"window_end_s": 40.0},
    }
    if change:
        change(data)
    return data


def test_a_signal_declares_its_grid_features_and_examples_input(write_space):
    space = load_parameter_space(write_space(_signal_space()))
    [signal] = space.signal_outputs
    assert signal.is_signal and not space.outputs[1].is_signal
    assert signal.signal_features == {"peak": "peak_value", "area": "area"}
    assert signal.examples_input == "stenosis"
    assert signal.time.unit == "s"
    np.testing.assert_array_equal(space.signal_times("concentration"), [0, 10, 20, 30, 40])
    # the grid follows the option it names, overrides included
    np.testing.assert_array_equal(
        space.with_options({"window_end_s": 8.0}).signal_times("concentration"),
        [0, 2, 4, 6, 8])
    assert space.outputs[1].times() is None  # no grid: a scalar


def test_signal_features_are_those_the_assessment_computes():
    from metacirc.analysis.features import signal_features

    computed = signal_features(np.linspace(0.0, 1.0, 5), np.array([[0.0, 1.0, 3.0, 1.0, 0.0]]))
    assert tuple(computed) == SIGNAL_FEATURES


def _set(path, value):
    def change(data):
        target = data
        for key in path[:-1]:
            target = target[key]
        if value is KeyError:
            del target[path[-1]]
        else:
            target[path[-1]] = value

    return change


@pytest.mark.parametrize(
    ("change", "message"),
    [
        (_set(("outputs", 0, "time"), [0, 40]), "time must be a mapping {start: ..., end: ..."),
        (_set(("outputs", 0, "time", "unit"), KeyError),
         "time needs exactly the keys ['start', 'end', 'unit']; missing ['unit']"),
        (_set(("outputs", 0, "time", "step"), 1), "unknown ['step']"),
        (_set(("outputs", 0, "time", "end"), -1.0), "time.start 0.0 must be below time.end -1.0"),
        (_set(("outputs", 0, "time", "start"), True), "time.start must be a number"),
        (_set(("outputs", 0, "features", "peak_height"), "peak_value"),
         "unknown feature(s) ['peak_height']; allowed features are peak_time, peak, area"),
        (_set(("outputs", 0, "features", "peak"), "peak_concentration"),
         "outputs[0] (concentration): features.peak names 'peak_concentration', which is no "
         "scalar output of this file; scalar outputs are ['peak_value', 'area']"),
        (_set(("outputs", 0, "features", "peak"), "concentration"), "which is no scalar output"),
        (_set(("outputs", 0, "time"), KeyError), "features need the signal's time grid"),
        (_set(("outputs", 0, "examples_input"), "stenosis_area_reduction"),
         "examples_input names 'stenosis_area_reduction', which is no input of this file; "
         "inputs are ['stenosis']"),
        (_set(("outputs", 1, "examples_input"), "stenosis"),
         "outputs[1] (peak_value): examples_input describe a signal; only an output with "
         "size > 1 may have them"),
        (_set(("outputs", 0, "features"), {}), "features must be a non-empty mapping"),
    ],
)
def test_broken_signal_metadata_names_file_entry_and_problem(write_space, change, message):
    path = write_space(_signal_space(change), name="signal.yaml")
    with pytest.raises(ParameterSpaceError) as error:
        load_parameter_space(path)
    assert str(error.value).startswith(f"{path}: outputs[")
    assert message in str(error.value)


def test_a_grid_naming_a_missing_option_fails_when_its_times_are_asked(write_space):
    path = write_space(_signal_space(_set(("options",), {"window_s": 40.0})), name="s.yaml")
    space = load_parameter_space(path)  # the options may be completed later (shipped file)
    with pytest.raises(ParameterSpaceError) as error:
        space.signal_times("concentration")
    assert str(error.value) == (
        f"{path}: output concentration: time.end names the option 'window_end_s', which the "
        f"model's options do not have; options are ['window_s']"
    )
    space = space.with_options_replaced({"window_end_s": "long"})
    with pytest.raises(ParameterSpaceError, match=r"time\.end \(option window_end_s\) must be "
                       r"a number, got 'long'"):
        space.signal_times("concentration")


def test_the_shipped_signal_grid_is_the_one_the_model_samples():
    from metacirc.models.catalog import shipped_space

    space = shipped_space("perfusion")
    [signal] = space.signal_outputs
    assert signal.time.start == "window_start_s" and signal.time.end == "window_end_s"
    times = space.signal_times("concentration")
    assert times[0] == space.options["window_start_s"]
    assert times[-1] == space.options["window_end_s"] and times.size == signal.size
