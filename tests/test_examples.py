"""The two bring-your-own-model examples under examples/: their programs on their own, their
parameter-space files and studies, and (slow) each study at a tiny size through the workflow.

examples/windkessel_c: a C program (compiled here with the system C compiler) run through the
command route. examples/naghavi: ModularCirc's Naghavi model, run by naghavi_run.py in its
own pinned virtual environment (built once here from PyPI by the tiny study, about 40-80 s).
"""

from __future__ import annotations

import shutil
import socket
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import yaml
from metacirc.models.user.build import environment_python, user_paths
from metacirc.models.user.spec import parse_simulator, simulator_problems
from metacirc.parameters import load_parameter_space
from workflow_copy import copy_workflow

REPO = Path(__file__).resolve().parents[1]
WINDKESSEL = REPO / "examples" / "windkessel_c"
NAGHAVI = REPO / "examples" / "naghavi"
SNAKEMAKE = str(Path(sys.executable).with_name("snakemake"))


def _windkessel_space():
    return load_parameter_space(WINDKESSEL / "windkessel.yaml")


def _naghavi_space():
    return load_parameter_space(NAGHAVI / "naghavi.yaml")


def _defaults_table(space, n: int, **columns) -> pd.DataFrame:
    """``n`` rows of ``space``'s defaults (sample_id 0..n-1), some columns replaced."""
    table = pd.DataFrame({"sample_id": np.arange(n)})
    for parameter in space.inputs:
        table[parameter.name] = np.full(n, parameter.default)
    for name, values in columns.items():
        table[name] = values
    return table


@pytest.fixture(scope="module")
def windkessel(tmp_path_factory) -> Path:
    """The example's program, compiled by the study's own build command into a tmp folder."""
    if shutil.which("cc") is None:
        pytest.fail("the C compiler 'cc' is not on PATH (Debian: apt-get install gcc)")
    build = tmp_path_factory.mktemp("build")
    study = yaml.safe_load((WINDKESSEL / "config" / "config.yaml").read_text())
    command = [word.format(build=build)
               for word in study["models"]["windkessel"]["simulator"]["build"]["command"]]
    # paths of an example study are relative to its folder, the study's working directory
    subprocess.run(command, cwd=WINDKESSEL, check=True, capture_output=True, text=True)
    return build / "windkessel"


def _run_windkessel(program: Path, table: pd.DataFrame, folder: Path, *flags: str) -> pd.DataFrame:
    inputs, outputs = folder / "inputs.csv", folder / "outputs.csv"
    table.to_csv(inputs, index=False)
    subprocess.run([str(program), str(inputs), str(outputs), *flags], check=True,
                   capture_output=True, text=True, timeout=120)
    assert not Path(str(outputs) + ".tmp").exists()
    return pd.read_csv(outputs)


def test_windkessel_defaults_are_physiological_and_outputs_follow_the_space_file(
    windkessel, tmp_path
):
    space = _windkessel_space()
    result = _run_windkessel(windkessel, _defaults_table(space, 1), tmp_path)
    assert list(result.columns) == ["sample_id", *space.output_columns, "status", "reason"]
    row = result.iloc[0]
    assert row["status"] == "ok"
    assert 110 < row["systolic_pressure"] < 135 and 65 < row["diastolic_pressure"] < 85
    assert row["diastolic_pressure"] < row["mean_aortic_pressure"] < row["systolic_pressure"]
    assert 60 < row["stroke_volume"] < 85 and 0.4 < row["ejection_fraction"] < 0.65
    assert row["cardiac_output"] == pytest.approx(row["stroke_volume"] * 70 / 1000)


def test_windkessel_mean_pressure_rises_with_peripheral_resistance_and_volume(
    windkessel, tmp_path
):
    space = _windkessel_space()
    resistance = np.linspace(0.6, 1.6, 6)
    table = _defaults_table(space, 6, r_peripheral=resistance)
    result = _run_windkessel(windkessel, table, tmp_path)
    assert (result["status"] == "ok").all()
    assert np.all(np.diff(result["mean_aortic_pressure"]) > 0)
    assert np.all(np.diff(result["stroke_volume"]) < 0)  # afterload lowers the stroke volume
    volume = _run_windkessel(windkessel, _defaults_table(space, 3, stressed_volume=[420, 580, 720]),
                             tmp_path)
    assert np.all(np.diff(volume["mean_aortic_pressure"]) > 0)
    assert np.all(np.diff(volume["stroke_volume"]) > 0)  # Frank-Starling: more preload


def test_windkessel_reads_columns_by_name_and_a_bad_row_keeps_the_others(windkessel, tmp_path):
    space = _windkessel_space()
    table = _defaults_table(space, 4, heart_rate=[70.0, np.nan, 70.0, 70.0],
                            e_min=[0.06, 0.06, 0.06, 5.0])
    shuffled = table[list(reversed(table.columns))].assign(unused=1.0)
    result = _run_windkessel(windkessel, shuffled, tmp_path)
    assert result["sample_id"].tolist() == [0, 1, 2, 3]
    assert result["status"].tolist() == ["ok", "invalid_input", "ok", "invalid_input"]
    assert "heart_rate" in result["reason"][1] and "e_min" in result["reason"][3]
    assert result.loc[1, space.output_columns].isna().all()
    reference = _run_windkessel(windkessel, table.iloc[[0]], tmp_path)
    for column in space.output_columns:  # bit-identical, whatever the column order
        assert result.loc[0, column] == reference.loc[0, column]
        assert result.loc[2, column] == reference.loc[0, column]


def test_windkessel_result_is_periodic_and_step_converged(windkessel, tmp_path):
    space = _windkessel_space()
    table = _defaults_table(space, 1)
    default = _run_windkessel(windkessel, table, tmp_path)
    tighter = _run_windkessel(windkessel, table, tmp_path, "--tol", "1e-10")
    finer = _run_windkessel(windkessel, table, tmp_path, "--step", "1e-4")
    for column in space.output_columns:
        assert tighter.loc[0, column] == pytest.approx(default.loc[0, column], rel=1e-5)
        assert finer.loc[0, column] == pytest.approx(default.loc[0, column], rel=1e-3)


def test_windkessel_without_periodic_state_is_not_converged(windkessel, tmp_path):
    result = _run_windkessel(windkessel, _defaults_table(_windkessel_space(), 2), tmp_path,
                             "--max-beats", "2")
    assert (result["status"] == "not_converged").all()
    assert "not periodic after 2 beats" in result["reason"][0]


def test_windkessel_names_a_missing_input_column(windkessel, tmp_path):
    table = _defaults_table(_windkessel_space(), 1).drop(columns=["c_arterial"])
    inputs = tmp_path / "inputs.csv"
    table.to_csv(inputs, index=False)
    result = subprocess.run([str(windkessel), str(inputs), str(tmp_path / "out.csv")],
                            capture_output=True, text=True)
    assert result.returncode == 2
    assert "no column 'c_arterial'" in result.stderr
    assert not (tmp_path / "out.csv").exists()


@pytest.mark.parametrize("example", ["windkessel_c", "naghavi"])
def test_example_study_files_parse_and_pass_the_simulator_checks(example):
    folder = REPO / "examples" / example
    study = yaml.safe_load((folder / "config" / "config.yaml").read_text())
    assert set(study["models"]) == {example.split("_")[0]}  # its own study: this model only
    (entry_name, entry), = study["models"].items()
    space = load_parameter_space(folder / entry["space_file"])
    field = f"models.{entry_name}.simulator"
    parse_simulator(entry["simulator"], field)
    assert simulator_problems(entry["simulator"], field, space, workdir=folder) == []
    runs = (2 * len(space.sampled_inputs) + 2) * entry["base_samples"]
    train = int(runs * (1 - study["split"]["test_fraction"]))
    assert max(study["split"]["training_sizes"]) <= train


def test_windkessel_study_without_a_c_compiler_fails_naming_it(monkeypatch, tmp_path):
    study = yaml.safe_load((WINDKESSEL / "config" / "config.yaml").read_text())
    monkeypatch.setenv("PATH", str(tmp_path))  # an empty folder: no cc
    problems = simulator_problems(study["models"]["windkessel"]["simulator"],
                                  "models.windkessel.simulator", _windkessel_space(),
                                  workdir=WINDKESSEL)
    assert len(problems) == 1
    assert "models.windkessel.simulator.build.command" in problems[0]
    assert "'cc' is not on PATH" in problems[0]


def test_naghavi_space_has_the_case_study_parameters_and_outputs():
    space = _naghavi_space()
    assert len(space.sampled_inputs) == 16
    assert space.output_columns == ["lv_pressure_min", "lv_pressure_max", "lv_pressure_mean",
                                    "lv_pressure_range"]
    for parameter in space.inputs:
        share = 0.333 if parameter.name.endswith("k_pas") else 0.5
        assert parameter.low == pytest.approx(share * parameter.default)
        assert parameter.high == pytest.approx(1.5 * parameter.default)
    sys.path.insert(0, str(NAGHAVI))
    try:
        import naghavi_run
    finally:
        sys.path.remove(str(NAGHAVI))
    assert set(naghavi_run.INPUTS) == set(space.input_names)
    assert list(naghavi_run.OUTPUTS) == space.output_columns


def test_naghavi_requirements_pin_every_package_exactly():
    lines = [line for line in (NAGHAVI / "requirements.txt").read_text().splitlines()
             if line.strip() and not line.startswith("#")]
    assert all("==" in line for line in lines), lines
    pins = dict(line.split("==") for line in lines)
    assert pins["ModularCirc"] == "0.3.0"
    assert int(pins["numpy"].split(".")[0]) < 2


def _pypi_reachable() -> bool:
    try:
        socket.create_connection(("pypi.org", 443), timeout=5).close()
        return True
    except OSError:
        return False


@pytest.mark.slow
@pytest.mark.xdist_group("naghavi")  # one worker: one tiny study and environment for both
def test_naghavi_runner_simulates_in_its_own_environment(naghavi_study, tmp_path):
    naghavi_python = environment_python(user_paths("naghavi", naghavi_study)["env"])
    space = _naghavi_space()
    table = _defaults_table(space, 3, lv_e_act=[3.0, 4.5, np.nan])
    table = table[list(reversed(table.columns))]
    table.to_csv(tmp_path / "inputs.csv", index=False)
    subprocess.run(
        [str(naghavi_python), str(NAGHAVI / "naghavi_run.py"), str(tmp_path / "inputs.csv"),
         str(tmp_path / "outputs.csv")], check=True, cwd=tmp_path, timeout=600,
    )
    result = pd.read_csv(tmp_path / "outputs.csv")
    assert list(result.columns) == ["sample_id", *space.output_columns, "status", "reason"]
    assert result["status"].tolist() == ["ok", "ok", "invalid_input"]
    assert "lv_e_act" in result["reason"][2]
    ok = result.iloc[:2]
    assert (ok["lv_pressure_min"] < 15).all() and (ok["lv_pressure_max"] > 100).all()
    assert np.allclose(ok["lv_pressure_range"], ok["lv_pressure_max"] - ok["lv_pressure_min"])
    assert (ok["lv_pressure_min"] < ok["lv_pressure_mean"]).all()
    assert ok["lv_pressure_max"][1] > ok["lv_pressure_max"][0]  # more contractility


# ------------------------------------------------------------------ through the workflow

#: Tiny study sections shared by both examples: one shard pair, one nn fit, fast settings.
TINY = {
    "simulation": {"shards": 2, "batch_size": 64},
    "surrogates": {"methods": ["nn"], "settings": {"nn": {"epochs": 20, "max_steps": 100}}},
    "sensitivity": {"enabled": False},
    "inverse": {"enabled": False},
    "uq": {"enabled": False},
    "morris": {"enabled": False},
}


def _tiny_study(example: str, base_samples: int, sizes: list[int], **entry) -> dict:
    study = yaml.safe_load((REPO / "examples" / example / "config" / "config.yaml").read_text())
    name = example.split("_")[0]
    models = {**study["models"], name: {**study["models"][name], "base_samples": base_samples,
                                        "second_order": False, "methods": ["nn"], **entry}}
    return {**study, **TINY, "models": models, "split": {"training_sizes": sizes}}


def _run_study(tmp_path: Path, example: str, study: dict) -> Path:
    """Run ``study`` in a workflow copy as the example's one command does: the example's
    folder is the study's working directory (``snakemake --directory examples/<example>``,
    which reads its config/config.yaml). Returns the example's folder in the copy."""
    workdir = copy_workflow(REPO, tmp_path / "work")
    folder = workdir / "examples" / example
    shutil.copytree(REPO / "examples" / example, folder,
                    ignore=shutil.ignore_patterns("__pycache__", "results", "logs",
                                                  "benchmarks", ".snakemake"))
    (folder / "config" / "config.yaml").write_text(yaml.safe_dump(study))
    result = subprocess.run([SNAKEMAKE, "--cores", "2", "--directory", f"examples/{example}"],
                            cwd=workdir, capture_output=True, text=True, timeout=1800)
    assert result.returncode == 0, result.stdout[-4000:] + result.stderr[-4000:]
    assert not (workdir / "results").exists()  # everything under the example's folder
    return folder


@pytest.mark.slow
def test_windkessel_study_runs_at_a_tiny_size(tmp_path):
    workdir = _run_study(tmp_path, "windkessel_c", _tiny_study("windkessel_c", 8, [30]))
    results = workdir / "results" / "windkessel"
    dataset = pd.read_parquet(results / "dataset.parquet")
    assert len(dataset) == (7 + 2) * 8
    assert (dataset["status"] == "ok").all()
    assert (results / "simulator" / "build" / "windkessel").is_file()
    assert (results / "assessment" / "metrics.csv").stat().st_size > 0


@pytest.fixture(scope="module")
def naghavi_study(tmp_path_factory) -> Path:
    """The Naghavi example's folder after a tiny study of it (N = 2, 36 runs, one nn fit):
    rule build_environment built its pinned environment from requirements.txt, which the
    runner's own test then uses (one environment, 40-80 s, for both tests)."""
    study = _tiny_study("naghavi", 2, [20])
    study["models"]["naghavi"]["simulator"]["chunk_size"] = 0
    try:
        return _run_study(tmp_path_factory.mktemp("naghavi"), "naghavi", study)
    except AssertionError:
        if not _pypi_reachable():
            pytest.skip("PyPI is unreachable: cannot build the Naghavi example's environment")
        raise


@pytest.mark.slow
@pytest.mark.xdist_group("naghavi")
def test_naghavi_study_runs_at_a_tiny_size(naghavi_study):
    results = naghavi_study / "results" / "naghavi"
    dataset = pd.read_parquet(results / "dataset.parquet")
    assert len(dataset) == (16 + 2) * 2
    assert (dataset["status"] == "ok").mean() > 0.8
    assert (results / "assessment" / "metrics.csv").stat().st_size > 0
