"""One way to read a model's options, option values and parameter-space files checked
against their model when the study is loaded, and one batching knob that reruns nothing."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest
import yaml
from metacirc.models import CATALOG, MODEL_CONFIG_DIR, load_model
from metacirc.models.catalog import check_interface
from metacirc.models.options import (
    OptionError,
    complete_options,
    option_problems,
    settle_options,
    settle_space_options,
    shipped_options,
)
from metacirc.parameters import SIGNAL_FIELDS, ParameterSpaceError, load_parameter_space
from metacirc.study.checks import check_models
from metacirc.study.entries import simulation_batch_size
from metacirc.study.schema import ConfigError, validate_config
from workflow_copy import copy_workflow

SNAKEMAKE = str(Path(sys.executable).with_name("snakemake"))


def _shipped_data(model: str) -> dict:
    with (MODEL_CONFIG_DIR / f"{model}.yaml").open() as handle:
        return yaml.safe_load(handle)


# ------------------------------------------------------------------ the models' interfaces


@pytest.mark.parametrize("model", sorted(CATALOG))
def test_shipped_options_pass_their_checks(model):
    assert option_problems(model, _shipped_data(model)["options"]) == []


def test_the_pah_parameter_row_names_are_the_shipped_inputs():
    """pah.py orders its parameter row itself; the names must be the shipped file's."""
    from metacirc.models import pah

    space = load_parameter_space(MODEL_CONFIG_DIR / "pah.yaml")
    assert sorted(pah.INPUT_NAMES) == sorted(space.input_names)
    assert len(set(pah.INPUT_NAMES)) == len(pah.INPUT_NAMES)


def _edited(model: str, change) -> dict:
    data = _shipped_data(model)
    change(data)
    return data


@pytest.mark.parametrize(
    ("model", "change", "expected"),
    [
        ("pah", lambda d: d["inputs"].pop(3),
         ["missing shunt_loss_coefficient", "unknown none",
          "reads exactly 54 inputs, those of the shipped config/models/pah.yaml"]),
        ("liver", lambda d: d["outputs"][1].update(name="portal_presure"),
         ["outputs do not fit the liver model: missing portal_pressure",
          "unknown portal_presure", "computes exactly 12 outputs"]),
        ("perfusion", lambda d: d["inputs"].append({**d["inputs"][0], "name": "hematocrit"}),
         ["inputs do not fit the perfusion model: missing none", "unknown hematocrit",
          "stenosis_area_reduction, cardiac_output"]),
        ("perfusion", lambda d: d["outputs"].__setitem__(0, {
            k: v for k, v in d["outputs"][0].items() if k not in SIGNAL_FIELDS} | {"size": 1}),
         ["output concentration is a signal", "at least 2, got 1"]),
        ("perfusion", lambda d: d["outputs"][4].pop("range") and d["outputs"][4].update(size=3),
         ["output organ_flow of the perfusion model is a scalar", "got 3"]),
    ],
)
def test_a_file_that_does_not_fit_its_model_is_rejected_naming_it(
    write_space, model, change, expected
):
    path = write_space(_edited(model, change), name=f"my_{model}.yaml")
    space = load_parameter_space(path)  # a valid file: it fits no model in particular
    for build in (lambda: check_interface(model, space),
                  lambda: load_model(model, space_file=path)):
        with pytest.raises(ParameterSpaceError) as error:
            build()
        message = str(error.value)
        assert message.startswith(str(path))
        for part in expected:
            assert part in message, message


def test_a_study_with_a_file_that_does_not_fit_fails_its_check(write_space, repo, monkeypatch):
    path = write_space(_edited("perfusion", lambda d: d["inputs"].pop(1)), name="p.yaml")
    monkeypatch.chdir(repo)
    config = validate_config({"models": {"perfusion": {"space_file": str(path)}}})
    with pytest.raises(ConfigError) as error:
        check_models(config)
    assert f"config field models.perfusion.space_file: {path}" in str(error.value)
    assert "missing cardiac_output" in str(error.value)


# --------------------------------------------------------------------- reading the options


def test_options_complete_key_by_key_at_every_level():
    defaults = {"a": 1, "solver": {"steps": 200, "cycles": 60}, "pair": [1, 2]}
    merged = complete_options(defaults, {"solver": {"cycles": 80}, "pair": [3, 4]}, "f.yaml")
    assert merged == {"a": 1, "solver": {"steps": 200, "cycles": 80}, "pair": [3, 4]}
    assert defaults["solver"]["cycles"] == 60  # the defaults are not touched


def test_unknown_and_mistyped_keys_are_all_listed_with_the_allowed_keys():
    defaults = {"a": 1, "solver": {"steps": 200, "cycles": 60}}
    with pytest.raises(OptionError) as error:
        complete_options(defaults, {"b": 2, "a": {"x": 1}, "solver": {"cycle": 80}},
                         "config field models.liver.options")
    assert error.value.problems == [
        "config field models.liver.options: unknown key(s) ['b']; allowed keys are "
        "['a', 'solver']",
        "config field models.liver.options.a: must be a single value (default 1), not a "
        "mapping",
        "config field models.liver.options.solver: unknown key(s) ['cycle']; allowed keys "
        "are ['cycles', 'steps']",
    ]
    with pytest.raises(OptionError, match=r"options\.solver: must be a mapping with the keys"):
        complete_options(defaults, {"solver": 3}, "options")


@pytest.mark.parametrize("model", sorted(CATALOG))
def test_a_file_with_some_options_is_completed_from_the_shipped_file(write_space, model):
    data = _shipped_data(model)
    shipped = data["options"]
    first = next(iter(shipped))
    data["options"] = {first: shipped[first]}
    space = settle_space_options(load_parameter_space(write_space(data)), None, builtin=model)
    assert space.options == shipped_options(model)
    # a user model's own file is its defaults: nothing is added from a shipped file
    assert settle_space_options(load_parameter_space(write_space(data)), None).options == {
        first: shipped[first]}


def test_an_unknown_option_in_a_file_names_the_file(write_space):
    data = _shipped_data("pah")
    data["options"]["max_cycle"] = 10
    path = write_space(data, name="my_pah.yaml")
    with pytest.raises(OptionError, match=rf"{path}: options: unknown key\(s\) \['max_cycle'\]"):
        settle_space_options(load_parameter_space(path), None, builtin="pah")


def test_a_bad_value_is_reported_where_it_was_set(write_space):
    data = _shipped_data("perfusion")
    data["options"]["dose_mg"] = 0
    path = str(write_space(data, name="my_perfusion.yaml"))
    with pytest.raises(OptionError) as error:
        settle_options("perfusion", data["options"], path, {"window_end_s": -5},
                       "config field models.perfusion.options")
    assert error.value.problems == [
        f"{path}: options.dose_mg: 0 is not allowed; it must be a number > 0 (mg)",
        "config field models.perfusion.options.window_end_s: -5 is not allowed; it must be "
        "a number > 0 (s)",
    ]


@pytest.mark.parametrize(
    ("model", "options", "field", "allowed"),
    [
        ("liver", {"resection": "middle"}, "resection", "right or left"),
        ("liver", {"resection": 1.0}, "resection", "a fraction in (0, 1)"),
        ("liver", {"valves": {"r_min": 100000.0}}, "valves.r_min", "below valves.r_max"),
        ("liver", {"chambers": {"lv": {"t_relaxation": 0.9}}}, "chambers.lv.t_relaxation",
         "at most 1 - t_contraction"),
        ("liver", {"solver": {"steps_per_cycle": 300}}, "solver.steps_per_cycle",
         "a multiple of samples_per_cycle (200)"),
        ("pah", {"shunt_origin": "aorta"}, "shunt_origin", "left_pa, main_pa"),
        ("pah", {"solver": {"max_cycles": 2.5}}, "solver.max_cycles", "an integer >= 1"),
        ("pah", {"solver": {"max_steps_per_cycle": 400}}, "solver.max_steps_per_cycle",
         "at least steps_per_cycle (600)"),
        ("pah", {"solver": {"stiffness_limit": 0}}, "solver.stiffness_limit",
         "a number > 0 (rate times step)"),
        ("pah", {"solver": {"flow_balance_tolerance": -1e-4}}, "solver.flow_balance_tolerance",
         "null (no flow-balance test) or a number > 0"),
        ("perfusion", {"dose_mg": "abc"}, "dose_mg", "a number > 0 (mg)"),
        ("perfusion", {"window_end_s": 300.0}, "window_end_s", "at most half of"),
        ("perfusion", {"window_start_s": 130.0}, "window_start_s", "below window_end_s"),
        ("perfusion", {"transform_step_s": 0.3}, "transform_step_s", "a whole fraction"),
        ("perfusion", {"recirculation_passes": 1.5}, "recirculation_passes", "null (all"),
        ("perfusion", {"organ_flow_pulsatility": True}, "organ_flow_pulsatility", "in [0, 1]"),
    ],
)
def test_option_values_are_checked_naming_the_field_and_what_it_allows(
    model, options, field, allowed
):
    where = f"config field models.{model}.options"
    with pytest.raises(OptionError) as error:
        settle_options(model, shipped_options(model), f"config/models/{model}.yaml", options,
                       where)
    [problem] = error.value.problems
    assert problem.startswith(f"{where}.{field}: ")
    assert allowed in problem


def test_the_liver_calibration_values_are_checked_where_present():
    problems = option_problems("liver", {"calibration": {
        "mode": "both", "tolerance": 1e-4, "intrathoracic_pressure_range_mmhg": [5.0, -1.0]}})
    assert problems == [
        ("calibration.mode", "both", "one of six_targets, cardiac_output"),
        ("calibration.intrathoracic_pressure_range_mmhg", [5.0, -1.0],
         "[low, high] in mmHg with low < high"),
    ]


def test_the_models_run_the_same_check_when_built():
    with pytest.raises(OptionError, match=r"perfusion options\.dose_mg: 'abc' is not allowed"):
        load_model("perfusion", options={"dose_mg": "abc"})


def test_every_model_keeps_its_solver_settings_in_one_section():
    """One layout: the periodic solver's settings of every closed-loop model are its
    ``solver`` section, checked by the one solver check."""
    for model in ("liver", "pah"):
        solver = shipped_options(model)["solver"]
        assert {"max_cycles", "tolerance", "steps_per_cycle", "samples_per_cycle",
                "max_steps_per_cycle", "acceleration_window", "warmup_cycles"} <= set(solver)
    assert not {"max_cycles", "tolerance", "stiffness_limit"} & set(shipped_options("pah"))


def test_an_option_of_the_old_layout_names_its_new_key(write_space):
    """pah's solver settings moved from the top level to ``solver:``: a study or a file
    that still sets one there is told where it went, not just that the key is unknown."""
    where = "config field models.pah.options"
    with pytest.raises(OptionError) as error:
        settle_options("pah", None, "config/models/pah.yaml",
                       {"max_cycles": 80, "shunt_origin": "left_pa"}, where)
    assert error.value.problems == [
        f"{where}.max_cycles: this option has moved to {where}.solver.max_cycles; write "
        "solver: {max_cycles: 80}"]
    data = _shipped_data("pah")
    data["options"]["flow_balance_tolerance"] = None
    path = write_space(data, name="old_pah.yaml")
    with pytest.raises(OptionError, match=rf"{path}: options\.flow_balance_tolerance: this "
                       rf"option has moved to {path}: options\.solver\.flow_balance_tolerance"):
        load_model("pah", space_file=path)
    with pytest.raises(OptionError, match=r"pah options\.tolerance: this option has moved"):
        load_model("pah", options={"tolerance": 1e-3})


def test_a_model_settles_its_options_once(monkeypatch):
    """load_model settles (completes and checks) the options; the model takes them."""
    from metacirc.models import options as options_module

    calls = []
    settle = options_module.settle_options

    def counted(model, *args, **kwargs):
        calls.append(model)
        return settle(model, *args, **kwargs)

    monkeypatch.setattr(options_module, "settle_options", counted)
    for model in sorted(CATALOG):
        built = load_model(model)
        assert built.options == shipped_options(model)
    assert calls == sorted(CATALOG)


# ------------------------------------------------------------------- the study, parse time


def test_every_option_problem_of_a_study_is_listed_at_once(repo, monkeypatch):
    monkeypatch.chdir(repo)
    config = validate_config({
        "models": {
            "liver": {"options": {"resection": "middle", "solver": {"max_cycle": 3}}},
            "perfusion": {"options": {"dose_mg": "abc", "window_end_s": -5}},
            "pah": {"variant": "during"},
        },
        "morris": {"enabled": False},
    })
    with pytest.raises(ConfigError) as error:
        check_models(config)
    lines = str(error.value).splitlines()
    assert lines[0] == "invalid study configuration:"
    for start in (
        "config field models.liver.options.solver: unknown key(s) ['max_cycle']",
        "config field models.perfusion.options.dose_mg: 'abc' is not allowed; it must be a "
        "number > 0 (mg)",
        "config field models.perfusion.options.window_end_s: -5 is not allowed",
        "config field models.pah.variant: model 'pah' has no variant 'during'",
    ):
        assert any(line.strip().startswith(start) for line in lines), (start, lines)


def test_the_study_check_compiles_no_model(repo):
    """The check runs at every job's parse: it must not import a model module (numba)."""
    script = (
        "import sys, yaml\n"
        "from metacirc.study.checks import check_models\n"
        "from metacirc.study.schema import validate_config\n"
        "check_models(validate_config(yaml.safe_load(open('config/config.yaml'))))\n"
        "heavy = [m for m in sys.modules if m.startswith('metacirc.models.') and m.split('.')[2]"
        " in ('liver', 'pah', 'perfusion', 'solver', 'transport', 'components', 'jit')]\n"
        "assert not heavy, heavy\n"
        "assert 'numba' not in sys.modules\n"
    )
    subprocess.run([sys.executable, "-c", script], cwd=repo, check=True, timeout=120)


@pytest.mark.parametrize("module", ["metacirc.models", "metacirc.models.catalog",
                                    "metacirc.models.options", "metacirc.models.user.spec"])
def test_the_light_modules_load_no_numba(module):
    """numba is set up in metacirc.models.jit, which only the compiled modules import."""
    script = f"import sys, {module}\nassert 'numba' not in sys.modules, '{module}'\n"
    subprocess.run([sys.executable, "-c", script], check=True, timeout=120)


@pytest.mark.parametrize("module", ["metacirc.study.entries", "metacirc.sampling"])
def test_reading_entry_settings_loads_neither_salib_nor_scipy_stats(module):
    """Almost every job reads its entry's settings (metacirc.study.entries), which asks
    metacirc.sampling for a design's size: SALib and scipy.stats (about 2 s of CPU to
    import) load only where a design is drawn."""
    script = (f"import sys, {module}\n"
              f"heavy = [m for m in ('SALib', 'scipy.stats') if m in sys.modules]\n"
              f"assert not heavy, heavy\n")
    subprocess.run([sys.executable, "-c", script], check=True, timeout=120)


# --------------------------------------------------------------------- one batching knob


def test_the_batch_size_defaults_to_the_schema():
    assert simulation_batch_size({}) == validate_config({})["simulation"]["batch_size"]
    assert simulation_batch_size({"simulation": {"batch_size": 7}}) == 7


def test_no_model_option_batches_on_its_own():
    """One knob: the models simulate the batch they are given (simulation.batch_size)."""
    for model in ("liver", "pah", "perfusion"):
        assert "batch_size" not in str(shipped_options(model))


@pytest.mark.slow
def test_changing_the_batch_size_reruns_no_simulation(repo, tmp_path):
    workdir = copy_workflow(repo, tmp_path / "study")
    study = yaml.safe_load((repo / ".test" / "config" / "config.yaml").read_text())
    study["morris"] = {"enabled": True, "model": "perfusion", "variants": ["default"],
                       "trajectories": 2, "threads": 1}
    config = workdir / "config" / "config.yaml"
    config.write_text(yaml.safe_dump(study))
    run = [SNAKEMAKE, "--cores", "2"]
    result = subprocess.run(run, cwd=workdir, capture_output=True, text=True, timeout=900)
    assert result.returncode == 0, result.stdout[-3000:] + result.stderr[-3000:]
    study["simulation"]["batch_size"] = 7
    config.write_text(yaml.safe_dump(study))
    planned = subprocess.run([SNAKEMAKE, "-n", "--quiet", "rules"], cwd=workdir,
                             capture_output=True, text=True, timeout=300)
    assert planned.returncode == 0, planned.stderr[-3000:]
    for rule in ("sample_design", "scatter_design", "simulate_shard", "merge_shards",
                 "morris_screening"):
        assert rule not in planned.stdout, planned.stdout
