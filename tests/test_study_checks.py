"""The application sections (sensitivity, inverse, uq) are checked before any job runs.

Each case of issue 16 (items 4 and 6) is reproduced on a validated study config: a bad
value is a problem naming its config field and what it allows, a skipped or clipped
setting a warning.
"""

from __future__ import annotations

import copy
import os
import subprocess
import sys
from pathlib import Path

import pytest
import yaml
from metacirc.study.checks import (
    check_applications,
    check_study,
    inverse_section_problems,
    sensitivity_problems,
    uq_problems,
)
from metacirc.study.roles import estimated_inputs, inverse_entries, uq_method
from metacirc.study.schema import ConfigError, validate_config
from workflow_copy import copy_workflow

SNAKEMAKE = str(Path(sys.executable).with_name("snakemake"))


@pytest.fixture
def default_study(repo):
    with (repo / "config" / "config.yaml").open() as handle:
        return yaml.safe_load(handle)


def study(base: dict, **sections) -> dict:
    """``base`` with ``sections`` merged in one level deep, validated (defaults filled)."""
    config = copy.deepcopy(base)
    for name, values in sections.items():
        config[name] = {**config.get(name, {}), **values}
    return validate_config(config)


def only(problems: list[str], field: str) -> str:
    """The one problem naming ``config field <field>``."""
    found = [p for p in problems if f"config field {field}" in p]
    assert len(found) == 1, problems
    return found[0]


def test_the_default_study_passes_without_a_warning(default_study):
    config = validate_config(default_study)
    assert check_applications(config) == []
    assert inverse_entries(config) == ["pah", "perfusion"]
    assert uq_method(config, "pah_pre") == "nn" and uq_method(config, "pah") == "nn"



def test_check_study_is_the_one_entry_point(default_study):
    """check_study runs the entries' checks before the sections' and the shard count's:
    a bad variant is raised naming its field, too many shards is a warning."""
    config = validate_config(default_study)
    assert check_study(config, config["simulation"]["shards"]) == []
    warnings = check_study(config, 10**6)
    assert warnings and all("--set-scatter simulate=1000000" in w for w in warnings)
    bad = study(default_study, models={**default_study["models"],
                                       "pah": {**default_study["models"]["pah"],
                                               "variant": "during"}})
    with pytest.raises(ConfigError, match=r"config field models\.pah\.variant: model 'pah' "
                                          r"has no variant 'during'"):
        check_study(bad, 10**6)
    with pytest.raises(ConfigError, match=r"simulation shards would simulate nothing"):
        check_study(config, 0)

# ---------------------------------------------------------------------------- uq (item 4)


def test_an_intervention_outside_its_bounds_names_the_input_value_and_bounds(default_study):
    config = study(default_study, uq={"intervention": {"shunt_diameter": 12.0,
                                                       "shunt_loss_coefficient": 3.0}})
    problem = only(uq_problems(config), "uq.intervention.shunt_diameter")
    assert "12 is outside the bounds [5, 10] mm" in problem
    assert "study entry pah" in problem


def test_reference_problems_are_a_number_up_to_the_samples_or_all(default_study):
    assert uq_problems(study(default_study, uq={"reference_problems": "all"})) == []
    assert uq_problems(study(default_study, uq={"samples": 64, "reference_problems": 64})) == []
    problem = only(uq_problems(study(default_study, uq={"samples": 32})),
                   "uq.reference_problems")
    assert "64 is more than the 32 inverse problems (uq.samples)" in problem
    assert "allowed: a number from 0 to 32, or all" in problem
    for value, message in (("every", "does not match '\\^all\\$'"), (-1, "minimum of 0"),
                           (2.5, "not of type")):
        with pytest.raises(ConfigError, match=f"uq.reference_problems: .*{message}"):
            study(default_study, uq={"reference_problems": value})


def test_fixed_inputs_out_of_bounds_are_named_not_indexed(default_study):
    config = study(default_study, uq={"fixed_inputs": {"shunt_diameter": 4.0,
                                                       "shunt_loss_coefficient": 3.5}})
    problems = uq_problems(config)
    assert len(problems) == 2, problems
    assert "4 is outside the bounds [5, 10] mm" in only(problems, "uq.fixed_inputs.shunt_diameter")
    assert "3.5 is outside the bounds [0.5, 3]" in only(
        problems, "uq.fixed_inputs.shunt_loss_coefficient")
    assert not any("[2, 3]" in p for p in problems)


def test_a_post_model_of_another_model_names_the_role_not_a_fixed_input(default_study):
    config = study(default_study, uq={"post_model": "perfusion"})
    problems = uq_problems(config)
    problem = only(problems, "uq.post_model")
    assert "'perfusion' is an entry of model perfusion" in problem
    assert "model pah with variant post" in problem and "['pah']" in problem
    assert not any("shunt_diameter" in p for p in problems)


def test_a_pre_model_of_the_wrong_variant_is_named(default_study):
    problem = only(uq_problems(study(default_study, uq={"pre_model": "pah"})), "uq.pre_model")
    assert "variant post" in problem and "must have variant pre" in problem
    assert "['pah_pre']" in problem


def test_a_missing_or_disabled_uq_entry_is_named(default_study):
    problem = only(uq_problems(study(default_study, uq={"pre_model": "pah_before"})),
                   "uq.pre_model")
    assert "'pah_before' is not a study entry" in problem and "uq.enabled: false" in problem
    disabled = copy.deepcopy(default_study)
    disabled["models"]["pah_pre"]["enabled"] = False
    problem = only(uq_problems(validate_config(disabled)), "uq.pre_model")
    assert "enabled: false" in problem


def test_a_uq_entry_needs_a_differentiable_scalar_metamodel(default_study):
    config = copy.deepcopy(default_study)
    config["models"]["pah_pre"]["methods"] = ["pce", "gp"]
    problem = only(uq_problems(validate_config(config)), "uq.pre_model")
    assert "no differentiable metamodel" in problem and "['pce', 'gp']" in problem
    assert "'nn'" in problem and "models.pah_pre.methods" in problem
    config["models"]["pah_pre"]["methods"] = ["pce", "nn_paper"]
    config = validate_config(config)
    assert uq_problems(config) == []
    assert uq_method(config, "pah_pre") == "nn_paper"


def test_uq_measurements_must_be_outputs_of_the_pre_intervention_entry(default_study):
    measurements = {"mean_pa_pressure": {"value": 85, "relative_error": 0.025},
                    "cardiac_output": {"value": 4, "relative_error": 0.1}}
    config = study(default_study, uq={"measurements": measurements})
    problem = only(uq_problems(config), "uq.measurements.cardiac_output")
    assert "pah_pre" in problem and "'qp_qs_ratio'" in problem


def test_fixed_inputs_must_be_sampled_and_leave_one_to_estimate(default_study, repo):
    config = study(default_study, uq={"fixed_inputs": {"heart_rate": 80.0, "shunt_diam": 7.0}})
    problems = uq_problems(config)
    assert "not sampled" in only(problems, "uq.fixed_inputs.heart_rate")
    assert "not an input of study entry pah_pre" in only(problems, "uq.fixed_inputs.shunt_diam")
    space = yaml.safe_load((repo / "config" / "models" / "pah.yaml").read_text())
    every = {p["name"]: p["low"] for p in space["inputs"] if p.get("sampled", True)}
    problem = only(uq_problems(study(default_study, uq={"fixed_inputs": every})),
                   "uq.fixed_inputs:")
    assert "estimate nothing" in problem


def test_a_disabled_uq_is_not_checked(default_study):
    config = study(default_study, uq={"enabled": False, "post_model": "perfusion",
                                      "intervention": {"shunt_diameter": 99.0}})
    assert uq_problems(config) == []


# --------------------------------------------------------------------- sensitivity (item 6)


def test_a_bar_output_the_entry_lacks_fails_before_the_sobol_work(default_study):
    config = study(default_study, sensitivity={"bar_outputs": {"pah": "qp_qs", "livr": "x"}})
    problems, warnings = sensitivity_problems(config)
    problem = only(problems, "sensitivity.bar_outputs.pah")
    assert "'qp_qs' is not a scalar output" in problem and "'qp_qs_ratio'" in problem
    assert len(warnings) == 1 and "sensitivity.bar_outputs.livr" in warnings[0]
    assert "ignored" in warnings[0]
    # the signal is no bar-chart output
    config = study(default_study, sensitivity={"bar_outputs": {"perfusion": "concentration"}})
    assert "perfusion" in only(sensitivity_problems(config)[0],
                               "sensitivity.bar_outputs.perfusion")


# ------------------------------------------------------------------------- inverse (item 6)


def test_skipped_inverse_entries_are_warned_about(default_study):
    config = copy.deepcopy(default_study)
    config["models"]["liver"]["methods"] = ["pce"]
    config["models"]["pah"]["enabled"] = False
    config["inverse"]["models"] = ["pah", "perfusion", "liver", "kidney"]
    config = validate_config(config)
    problems, warnings = inverse_section_problems(config)
    assert problems == []
    assert inverse_entries(config) == ["perfusion"]
    assert len(warnings) == 3, warnings
    assert "inverse.models[0]: 'pah' has enabled: false" in warnings[0]
    assert "inverse.models[2]: 'liver' has no metamodel" in warnings[1]
    assert "needs a differentiable metamodel such as nn" in warnings[1]
    assert "['pce']" in warnings[1]
    assert "inverse.models[3]: 'kidney' is not a study entry" in warnings[2]
    assert all("skipped" in w for w in warnings)


def test_an_oversized_test_cases_is_warned_about_with_the_test_set_size(default_study):
    config = copy.deepcopy(default_study)
    config["models"]["pah"]["base_samples"] = 16  # (2 x 10 + 2) x 16 = 352 runs
    # the independent test set as large as the held-out rows: 0.2 x 352 = 70 runs
    config["test_design"] = {"runs": None}
    problems, warnings = inverse_section_problems(study(config, inverse={"test_cases": 100}))
    assert problems == []
    assert len(warnings) == 1, warnings
    assert "inverse.test_cases: 100" in warnings[0] and "study entry pah" in warnings[0]
    assert "at most 70 test samples (70 runs of its test_design" in warnings[0]
    # without one, the test set is the held-out design rows
    config["models"]["pah"]["test_design"] = False
    problems, warnings = inverse_section_problems(study(config, inverse={"test_cases": 100}))
    assert "at most 70 test samples (352 runs x split.test_fraction 0.2" in warnings[0]


# -------------------------------------------------------------- inverse entries (issue 14)


def test_inverse_entries_default_to_every_sampled_input_and_the_papers_figure(default_study,
                                                                             repo):
    config = validate_config(default_study)
    assert config["inverse"]["entries"] == {"perfusion": {"shown": "stenosis_area_reduction"}}
    from metacirc.parameters import load_parameter_space

    space = load_parameter_space(repo / "config" / "models" / "pah.yaml")
    assert estimated_inputs({}, space) == [p.name for p in space.sampled_inputs]
    held = estimated_inputs({"fixed": {"shunt_diameter": 7.6}}, space)
    assert "shunt_diameter" not in held and len(held) == len(space.sampled_inputs) - 1
    assert estimated_inputs({"estimate": ["rv_wall_volume", "pulmonary_vascular_resistance"]},
                            space) == ["pulmonary_vascular_resistance", "rv_wall_volume"]


def test_inverse_entry_settings_are_checked_naming_the_field(default_study):
    entries = {"pah": {"estimate": ["pulmonary_vascular_resistance", "shunt_diameter",
                                    "heart_rat"],
                       "fixed": {"shunt_diameter": 7.6, "shunt_loss_coefficient": 9.0},
                       "shown": "rv_wall_volume"}}
    problems, _ = inverse_section_problems(study(default_study, inverse={"entries": entries}))
    assert "'heart_rat' is not a sampled input" in only(problems,
                                                         "inverse.entries.pah.estimate[2]")
    assert "9 is outside the bounds [0.5, 3]" in only(
        problems, "inverse.entries.pah.fixed.shunt_loss_coefficient")
    assert "either estimated or held" in only(problems, "inverse.entries.pah.fixed:")
    assert "not an estimated input" in only(problems, "inverse.entries.pah.shown")
    assert len(problems) == 4, problems


def test_settings_of_an_entry_without_inverse_check_are_warned_about(default_study):
    config = study(default_study, inverse={"entries": {"liver": {"shown": "x"}}})
    problems, warnings = inverse_section_problems(config)
    assert problems == []
    assert len(warnings) == 1 and "inverse.entries.liver" in warnings[0]
    assert "ignored" in warnings[0]


# ----------------------------------------------------------------------------- together


def test_check_applications_lists_every_problem_at_once(default_study):
    config = study(default_study, uq={"post_model": "perfusion"},
                   sensitivity={"bar_outputs": {"pah": "nothing"}},
                   inverse={"entries": {"pah": {"shown": "nothing"}}})
    with pytest.raises(ConfigError) as raised:
        check_applications(config)
    message = str(raised.value)
    for field in ("uq.post_model", "sensitivity.bar_outputs.pah", "inverse.entries.pah.shown"):
        assert f"config field {field}" in message


def test_the_checks_import_neither_tensorflow_nor_numba(repo):
    """What check_applications loads beyond validate_config (which may load the models)."""
    code = (
        "import sys, yaml\n"
        "from metacirc.study.schema import validate_config\n"
        "config = validate_config(yaml.safe_load(open('config/config.yaml')))\n"
        "before = set(sys.modules)\n"
        "from metacirc.study.checks import check_applications\n"
        "check_applications(config)\n"
        "heavy = [m for m in set(sys.modules) - before\n"
        "         if m.split('.')[0] in ('tensorflow', 'numba', 'keras')]\n"
        "assert not heavy, heavy\n"
        "assert 'tensorflow' not in sys.modules\n"
    )
    env = {**os.environ, "PYTHONPATH": str(repo / "workflow")}
    result = subprocess.run([sys.executable, "-c", code], cwd=repo, capture_output=True,
                            text=True, timeout=120, env=env)
    assert result.returncode == 0, result.stderr[-2000:]


def test_a_bad_uq_value_stops_snakemake_before_any_job(repo, tmp_path, default_study):
    workdir = copy_workflow(repo, tmp_path)
    default_study["uq"]["intervention"] = {"shunt_diameter": 12.0}
    (workdir / "config" / "config.yaml").write_text(yaml.safe_dump(default_study))
    result = subprocess.run([SNAKEMAKE, "-n"], cwd=workdir, capture_output=True, text=True,
                            timeout=300)
    output = result.stdout + result.stderr
    assert result.returncode != 0
    assert "config field uq.intervention.shunt_diameter: 12 is outside the bounds" in output
    assert not (workdir / "results").exists()


@pytest.mark.slow
def test_held_inputs_stay_at_their_values_and_only_estimated_ones_are_scored():
    """Issue 14: an entry's inverse check estimates its ``estimate`` inputs only; the others
    hold each test sample's own value, or their ``fixed`` value."""
    from metacirc.models import load_model
    from metacirc.sampling import saltelli_design
    from metacirc.stages.inverse_problems import inverse_check
    from metacirc.surrogates.registry import build_surrogate

    model = load_model("liver")
    design = saltelli_design(model.space, 4, False, 1)
    data = design.join(model.simulate(design.drop(columns="sample_id")))
    data = data[data["status"] == "ok"].reset_index(drop=True)
    names = [p.name for p in model.space.sampled_inputs]
    outputs = [o.name for o in model.space.scalar_outputs]
    nn = build_surrogate("nn", model.space.sampled_inputs, outputs,
                         {"epochs": 5, "max_steps": 20}, seed=1).fit(data[names], data[outputs])
    train, test = data.iloc[10:], data.iloc[:4]
    solver = {"starts": 2, "iterations": 20, "learning_rate": 0.05, "tolerance": 1e-6,
              "patience": 10}
    estimated = names[:3]
    low = model.space.input(names[3]).low
    check = inverse_check(model, nn, train, test, 4, solver, 0, estimated, {names[3]: low})
    assert list(check.errors["parameter"]) == estimated
    assert check.estimates[names[3]].to_numpy() == pytest.approx(low, rel=1e-6)  # float32
    for name in names[4:]:
        assert check.estimates[name].to_numpy() == pytest.approx(
            check.estimates[f"{name}_reference"].to_numpy(), rel=1e-6), name
    assert list(check.result.estimated) == [n in estimated for n in names]
    every = inverse_check(model, nn, train, test, 4, solver, 0)
    assert list(every.errors["parameter"]) == names
