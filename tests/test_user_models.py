"""User models (a study entry's ``simulator:`` block): the routes, their failures as data,
the parse-time checks, and one tiny study through the workflow.

The toy model (tests/user_models/toy.yaml) is y = a + b*c, z = a*b and the signal
s = (a, b, c); its simulators (toy.py, program.py) misbehave where a > 0.5.
"""

from __future__ import annotations

import dataclasses
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import yaml
from metacirc.models.base import NON_FINITE, OK, SIMULATION_ERROR, STATUSES, TIMEOUT
from metacirc.models.user.build import build_environment, build_simulator
from metacirc.models.user.model import UserModel, build_user_model
from metacirc.models.user.spec import (
    SimulatorSpecError,
    parse_simulator,
    simulator_problems,
    simulator_warnings,
)
from metacirc.parameters import load_parameter_space
from metacirc.simulation import simulate_design
from workflow_copy import copy_workflow

REPO = Path(__file__).resolve().parents[1]
HERE = "tests/user_models"
SPACE = load_parameter_space(REPO / HERE / "toy.yaml")
FIELD = "config field models.toy.simulator"
PROGRAM = ["{python}", f"{HERE}/program.py"]


def _inputs(n: int = 24, first_id: int = 100, seed: int = 0) -> pd.DataFrame:
    rng = np.random.default_rng(seed)
    inputs = pd.DataFrame({"a": rng.uniform(-1, 1, n), "b": rng.uniform(0, 2, n)},
                          index=np.arange(first_id, first_id + n))
    inputs.iloc[0, 0] = 0.9  # at least one misbehaving sample
    inputs.iloc[1, 0] = -0.9  # and one well-behaved
    return inputs


def _model(raw: dict, tmp_path: Path, threads: int = 1) -> UserModel:
    spec = parse_simulator(raw, FIELD)
    return UserModel(SPACE, spec, "toy", tmp_path / "build", None, tmp_path / "work", threads,
                     REPO)


def _run(raw: dict, tmp_path: Path, threads: int = 1, inputs: pd.DataFrame | None = None
         ) -> pd.DataFrame:
    model = _model(raw, tmp_path, threads)
    try:
        return model.simulate(_inputs() if inputs is None else inputs)
    finally:
        model.close()


def _expected(inputs: pd.DataFrame) -> pd.DataFrame:
    a, b, c = inputs["a"], inputs["b"], 1.0
    return pd.DataFrame({"y": a + b * c, "z": a * b, "s_0": a, "s_1": b, "s_2": c},
                        index=inputs.index)


def _high(inputs: pd.DataFrame) -> np.ndarray:
    return (inputs["a"] > 0.5).to_numpy()


def _check_failures(table: pd.DataFrame, inputs: pd.DataFrame, status: str, words: str):
    """Misbehaving samples failed with ``status`` and a reason holding ``words``; the
    others kept exact results."""
    high = _high(inputs)
    assert (table["status"].to_numpy()[high] == status).all(), table["status"].tolist()
    assert all(words in reason for reason in table["reason"].to_numpy()[high]), \
        table["reason"].tolist()
    assert table.loc[high, SPACE.output_columns].isna().all().all()
    ok = table[~high]
    assert (ok["status"] == OK).all(), ok["reason"].tolist()
    pd.testing.assert_frame_equal(ok[SPACE.output_columns], _expected(inputs)[~high])


# ---------------------------------------------------------------------- parsing


def test_new_statuses_are_listed_for_the_filter_and_the_counts():
    assert SIMULATION_ERROR in STATUSES and TIMEOUT in STATUSES
    from metacirc import simulation

    assert simulation.SIMULATION_ERROR == SIMULATION_ERROR


@pytest.mark.parametrize(
    ("raw", "words"),
    [
        ({"command": ["x"], "format": "xlsx"},
         "simulator.format: 'xlsx' is not allowed; allowed are csv, parquet"),
        ({}, "give exactly one of 'callable'"),
        ({"callable": "a.py:f", "command": ["x"]}, "both are given"),
        ({"callable": "no_colon"}, "simulator.callable: 'no_colon' is not allowed"),
        ({"command": "run.sh {inputs}"}, "simulator.command: 'run.sh {inputs}' is not allowed"),
        ({"command": ["x", "{input}"]}, "unknown placeholder(s) ['{input}']"),
        ({"command": ["x"], "timeout_s": 0}, "simulator.timeout_s: 0 is not allowed"),
        ({"command": ["x"], "chunk_size": -1}, "simulator.chunk_size: -1 is not allowed"),
        ({"callable": "a.py:f", "timeout_s": 5}, "applies to a command only"),
        ({"command": ["x"], "batched": False}, "applies to a callable only"),
        ({"command": ["x"], "threads": 0}, "simulator.threads: 0 is not allowed"),
        ({"command": ["x"], "bogus": 1}, "unknown field(s) ['bogus']"),
        ({"command": ["x"], "build": {"sources": []}}, "build.command: missing"),
        ({"callable": "a.py:f", "environment": {"requirements": "r.txt"}},
         "a batched callable runs inside the workflow's own Python"),
    ],
)
def test_a_bad_block_is_an_error_naming_its_field(raw, words):
    with pytest.raises(SimulatorSpecError) as error:
        parse_simulator(raw, FIELD)
    assert FIELD in str(error.value) and words in str(error.value), str(error.value)


def test_a_good_block_parses_with_its_defaults():
    spec = parse_simulator({"command": ["{build}/model", "{inputs}", "{outputs}"],
                            "build": {"command": ["cc", "-o", "{build}/model", "m.c"]},
                            "mem_mb": 500}, FIELD)
    assert spec.kind == "command" and spec.format == "csv" and spec.timeout_s == 600
    assert spec.chunk_size == 0 and spec.mem_mb == 500 and spec.threads is None
    assert parse_simulator({"callable": "pkg.mod:f"}).batched is True


def test_a_command_without_inputs_or_outputs_is_warned_of_when_the_study_is_read():
    warnings = simulator_warnings({"command": ["./model", "{inputs}"], "format": "parquet"},
                                  FIELD)
    assert len(warnings) == 1 and FIELD + ".command" in warnings[0]
    assert "does not name {outputs}" in warnings[0] and "outputs.parquet" in warnings[0]
    assert "{inputs} and" not in warnings[0]
    both = simulator_warnings({"command": ["./model"]}, FIELD)[0]
    assert "{inputs} and {outputs}" in both and "inputs.csv and outputs.csv" in both
    assert simulator_warnings({"command": ["./m", "{inputs}", "{outputs}"]}, FIELD) == []
    assert simulator_warnings({"callable": "pkg.mod:f"}, FIELD) == []


@pytest.mark.parametrize(
    ("raw", "words"),
    [
        ({"callable": f"{HERE}/broken.py:f"},
         "simulator.callable: 'tests/user_models/broken.py:f' cannot be loaded: ImportError: "
         "this module needs a package that is not installed"),
        ({"callable": f"{HERE}/toy.py:nope"}, "has no 'nope'"),
        ({"callable": f"{HERE}/missing.py:f"},
         "the file tests/user_models/missing.py does not exist"),
        ({"callable": "no_such_package_xyz.mod:f"}, "No module named 'no_such_package_xyz'"),
        ({"callable": f"{HERE}/toy.py:NOT_CALLABLE"}, "is a int, not a function"),
        ({"callable": f"{HERE}/toy_model.py:NotAModel"},
         "not a subclass of metacirc.models.base.Model"),
        ({"command": ["no_such_program_xyz", "{inputs}"]},
         "simulator.command[0]: the program 'no_such_program_xyz' is neither on PATH nor a file"),
        ({"command": ["{build}/model"]}, "uses {build} but the block has no build: step"),
        ({"command": ["{build}/model"], "build": {"command": ["no_cc_xyz", "m.c"]}},
         "simulator.build.command: the build program 'no_cc_xyz' is not on PATH"),
        ({"command": ["{build}/m"], "build": {"command": ["true"], "sources": ["none.c"]}},
         "simulator.build.sources[0]: the file none.c does not exist"),
        ({"command": ["{python}", "x.py"], "environment": {"requirements": "no/req.txt"}},
         "simulator.environment.requirements: the file no/req.txt does not exist"),
    ],
)
def test_what_cannot_run_is_found_before_any_job(raw, words):
    problems = simulator_problems(raw, FIELD, SPACE, REPO)
    assert len(problems) == 1 and FIELD in problems[0] and words in problems[0], problems


def test_a_missing_c_compiler_names_it_and_its_debian_package(monkeypatch):
    monkeypatch.setenv("PATH", "/nonexistent")
    problems = simulator_problems(
        {"command": ["{build}/m"], "build": {"command": ["cc", "-o", "{build}/m", "m.c"]}},
        FIELD, SPACE, REPO)
    assert problems == [f"{FIELD}.build.command: the C compiler 'cc' is not on PATH; install "
                        f"it (Debian: apt-get install gcc) or name another"]


def test_working_blocks_have_no_problems():
    for raw in ({"callable": f"{HERE}/toy.py:batched"},
                {"callable": f"{HERE}/toy_model.py:ToyModel"},
                {"callable": f"{HERE}/toy.py:one", "batched": False},
                {"callable": "metacirc.models.base:ok_status"},
                {"command": [*PROGRAM, "ok", "{inputs}", "{outputs}"]},
                {"command": ["sh", "-c", "true"]}):
        assert simulator_problems(raw, FIELD, SPACE, REPO) == [], raw


# ---------------------------------------------------------------------- callables


def test_a_per_sample_callable_may_return_numpy_values(tmp_path):
    inputs = _inputs()
    table = _run({"callable": f"{HERE}/toy.py:one_numpy", "batched": False}, tmp_path,
                 inputs=inputs)
    assert (table["status"] == OK).all()
    pd.testing.assert_frame_equal(table[SPACE.output_columns], _expected(inputs))


@pytest.mark.parametrize("target", ["batched", "batched_with_ids", "batched_extra"])
def test_a_batched_callable_gives_the_outputs_of_each_sample(target, tmp_path):
    inputs = _inputs()
    table = _run({"callable": f"{HERE}/toy.py:{target}"}, tmp_path, inputs=inputs)
    assert (table["status"] == OK).all()
    pd.testing.assert_frame_equal(table[SPACE.output_columns], _expected(inputs))
    assert list(table.index) == list(inputs.index)


def test_a_model_subclass_runs_with_the_entry_options(tmp_path):
    settings = _settings(f"{HERE}/toy_model.py:ToyModel", options={"offset": 10.0})
    model = build_user_model(settings, 1, REPO)
    inputs = _inputs()
    table = model.simulate(inputs)
    np.testing.assert_allclose(table["y"], _expected(inputs)["y"] + 10.0)


@pytest.mark.parametrize(
    ("target", "status", "words"),
    [
        ("batched_raises", SIMULATION_ERROR, "ValueError: a is too large for this model"),
        ("batched_drops", SIMULATION_ERROR, "the callable returned no row for this sample"),
        ("batched_strings", SIMULATION_ERROR, "output z is 'oops', not a number"),
        ("batched_nan", NON_FINITE, "output y is nan, not finite"),
        ("batched_status", "not_converged", "no periodic state after 3 cycles"),
    ],
)
def test_a_batched_callable_that_misbehaves_fails_only_those_samples(target, status, words,
                                                                       tmp_path):
    inputs = _inputs()
    table = _run({"callable": f"{HERE}/toy.py:{target}"}, tmp_path, inputs=inputs)
    _check_failures(table, inputs, status, words)


@pytest.mark.parametrize(
    ("target", "words"),
    [
        ("batched_no_z", "the callable's table has no column 'z'"),
        ("batched_not_a_table", "the callable returned a list, not a DataFrame"),
    ],
)
def test_a_batched_callable_with_the_wrong_table_fails_every_sample_naming_why(target, words,
                                                                                 tmp_path):
    table = _run({"callable": f"{HERE}/toy.py:{target}"}, tmp_path)
    assert (table["status"] == SIMULATION_ERROR).all()
    assert all(words in reason for reason in table["reason"]), table["reason"][0]


def test_extra_columns_are_ignored_with_one_warning(tmp_path, caplog):
    model = _model({"callable": f"{HERE}/toy.py:batched_extra"}, tmp_path)
    for _ in range(3):
        model.simulate(_inputs())
    warnings = [r for r in caplog.records if "debug" in r.getMessage()]
    assert len(warnings) == 1 and "ignored" in warnings[0].getMessage()


@pytest.mark.parametrize("threads", [1, 2])
@pytest.mark.parametrize(
    ("target", "status", "words"),
    [
        ("one_raises", SIMULATION_ERROR, "ValueError: a="),
        ("one_no_z", SIMULATION_ERROR, "the callable returned no output 'z'"),
        ("one_string", SIMULATION_ERROR, "output y is 'oops', not a number"),
        ("one_nan", NON_FINITE, "output z is nan, not finite"),
        ("one_short_signal", SIMULATION_ERROR, "output s has 2 values; its size is 3"),
        ("one_status", "not_converged", "no periodic state after 3 cycles"),
    ],
)
def test_a_per_sample_callable_that_misbehaves_fails_only_those_samples(target, status, words,
                                                                          threads, tmp_path):
    inputs = _inputs()
    table = _run({"callable": f"{HERE}/toy.py:{target}", "batched": False}, tmp_path, threads,
                 inputs)
    _check_failures(table, inputs, status, words)


def test_the_per_sample_route_is_the_same_in_process_and_in_a_pool(tmp_path):
    inputs = _inputs(200)
    batched = _run({"callable": f"{HERE}/toy.py:batched"}, tmp_path, inputs=inputs)
    raw = {"callable": f"{HERE}/toy.py:one_prints", "batched": False}
    alone = _run(raw, tmp_path, 1, inputs)
    pooled = _run(raw, tmp_path, 3, inputs)  # its prints must not break the channel
    pd.testing.assert_frame_equal(alone, batched)
    pd.testing.assert_frame_equal(pooled, batched)


def test_a_worker_that_dies_fails_only_the_samples_that_kill_it(tmp_path):
    inputs = _inputs(12)
    inputs["a"] = np.where(inputs["a"] > 0.5, 0.0, inputs["a"])
    inputs.iloc[[0, 7], 0] = 0.9  # two samples kill their worker
    table = _run({"callable": f"{HERE}/toy.py:one_crashes", "batched": False}, tmp_path, 2,
                 inputs)
    _check_failures(table, inputs, SIMULATION_ERROR,
                    "the worker process died on this sample (exit code 3)")


def test_a_callable_that_does_not_import_in_a_worker_fails_every_sample(tmp_path):
    table = _run({"callable": f"{HERE}/broken.py:f", "batched": False}, tmp_path, 2)
    assert (table["status"] == SIMULATION_ERROR).all()
    assert "this module needs a package that is not installed" in table["reason"].iloc[0]


def test_inputs_outside_bounds_never_reach_the_simulator(tmp_path):
    inputs = _inputs(4)
    inputs.iloc[2, 1] = 5.0  # b above its bound 2
    table = _run({"callable": f"{HERE}/toy.py:batched_raises"}, tmp_path, inputs=inputs)
    assert table["status"].iloc[2] == "invalid_input" and "b=5.0" in table["reason"].iloc[2]


# ---------------------------------------------------------------------- programs


def _program(mode: str, **more) -> dict:
    return {"command": [*PROGRAM, mode, "{inputs}", "{outputs}"], **more}


@pytest.mark.parametrize("fmt", ["csv", "parquet"])
def test_a_program_gives_the_outputs_of_each_sample_and_leaves_no_scratch(fmt, tmp_path):
    inputs = _inputs(10)
    table = _run(_program("shuffled", format=fmt), tmp_path, inputs=inputs)
    assert (table["status"] == OK).all(), table["reason"].tolist()
    pd.testing.assert_frame_equal(table[SPACE.output_columns], _expected(inputs))
    assert list((tmp_path / "work").iterdir()) == []


def test_a_script_named_relative_to_the_study_folder_runs_from_the_scratch_folder(tmp_path):
    # an example study names its script bare ("naghavi_run.py"), relative to its folder
    study = tmp_path / "study"
    study.mkdir()
    shutil.copy(REPO / "tests" / "user_models" / "program.py", study / "program.py")
    raw = {"command": [sys.executable, "program.py", "shuffled", "{inputs}", "{outputs}"]}
    spec = parse_simulator(raw, FIELD)
    model = UserModel(SPACE, spec, "toy", tmp_path / "build", None, tmp_path / "work", 1, study)
    inputs = _inputs(6)
    table = model.simulate(inputs)
    assert (table["status"] == OK).all(), table["reason"].tolist()
    pd.testing.assert_frame_equal(table[SPACE.output_columns], _expected(inputs))


def test_chunks_in_parallel_give_the_same_table_as_one_call(tmp_path):
    inputs = _inputs(10)
    one_call = _run(_program("ok"), tmp_path / "one", 1, inputs)
    chunked = _run(_program("ok", chunk_size=3), tmp_path / "chunked", 3, inputs)
    pd.testing.assert_frame_equal(one_call, chunked)


def test_a_failing_call_fails_only_its_chunk_and_is_kept_for_inspection(tmp_path):
    inputs = _inputs(9)
    inputs["a"] = -0.5
    inputs.iloc[4, 0] = 0.9  # in the second chunk of three
    table = _run(_program("crashable", chunk_size=3), tmp_path, 2, inputs)
    failed = table["status"] != OK
    assert failed.tolist() == [False] * 3 + [True] * 3 + [False] * 3
    reason = table["reason"].iloc[4]
    assert "the program exited with code 3" in reason and "error: a > 0.5 in this chunk" in reason
    [kept] = (tmp_path / "work").iterdir()
    assert kept.name.startswith("samples-103-105-")
    assert sorted(p.name for p in kept.iterdir()) == ["inputs.csv", "stderr.txt", "stdout.txt"]


@pytest.mark.parametrize(
    ("raw", "status", "words"),
    [
        (_program("fail"), SIMULATION_ERROR,
         "the program exited with code 2; last stderr lines: program.py fail: starting | "
         "error: the solver diverged at t=0.3 s"),
        (_program("hang", timeout_s=0.5), TIMEOUT, "did not finish within 0.5 s"),
        (_program("nothing"), SIMULATION_ERROR, "wrote no output table (outputs.csv)"),
        (_program("garbage"), SIMULATION_ERROR, "cannot be read as csv"),
        (_program("garbage", format="parquet"), SIMULATION_ERROR, "cannot be read as parquet"),
        ({"command": ["no_such_program_xyz", "{inputs}"]}, SIMULATION_ERROR,
         "the program 'no_such_program_xyz' was not found"),
        ({"command": [f"{HERE}/toy.yaml"]}, SIMULATION_ERROR, "is not executable"),
        ({"command": ["sh", "-c", "kill -9 $$"]}, SIMULATION_ERROR,
         "the program was killed by signal SIGKILL"),
    ],
)
def test_a_program_that_fails_fails_every_sample_of_its_call_naming_why(raw, status, words,
                                                                        tmp_path, caplog):
    table = _run(raw, tmp_path)
    assert (table["status"] == status).all(), table["reason"].tolist()
    assert all(words in reason for reason in table["reason"]), table["reason"].iloc[0]
    assert table[SPACE.output_columns].isna().all().all()
    assert any(words.split(";")[0] in r.getMessage() for r in caplog.records)  # in the log


def test_a_program_missing_rows_fails_those_samples(tmp_path):
    inputs = _inputs(6)
    table = _run(_program("half"), tmp_path, inputs=inputs)
    odd = (inputs.index % 2 == 1)
    assert (table["status"].to_numpy()[odd] == SIMULATION_ERROR).all()
    assert (table["status"].to_numpy()[~odd] == OK).all()
    assert table["reason"].iloc[1] == "the program returned no row for this sample"


def test_a_timed_out_program_leaves_no_process_behind(tmp_path):
    marker = tmp_path / "child_alive"
    script = f"(sleep 2; touch {marker}) & sleep 30"
    table = _run({"command": ["sh", "-c", script], "timeout_s": 0.5}, tmp_path)
    assert (table["status"] == TIMEOUT).all()
    import time

    time.sleep(2.5)
    assert not marker.exists()  # the whole process group was killed


# ---------------------------------------------------------------------- builds, shards


def test_a_build_runs_its_command_once_and_a_missing_compiler_is_named(tmp_path):
    import logging

    log = logging.getLogger("test")
    spec = parse_simulator({"command": ["{build}/run"], "build": {
        "command": ["sh", "-c", "printf '#!/bin/sh\\necho built' > $0/run && chmod +x $0/run",
                    "{build}"]}}, FIELD)
    build = tmp_path / "build"
    build_simulator(spec, build, build / ".built", log)
    assert (build / ".built").is_file() and (build / "run").is_file()
    missing = parse_simulator({"command": ["{build}/run"],
                               "build": {"command": ["no_cc_xyz", "m.c"]}}, FIELD)
    with pytest.raises(RuntimeError, match=r"build\.command: 'no_cc_xyz' is not on PATH"):
        build_simulator(missing, build, build / ".built2", log)
    failing = parse_simulator({"command": ["{build}/run"],
                               "build": {"command": ["sh", "-c", "echo nope >&2; exit 4"]}},
                              FIELD)
    with pytest.raises(RuntimeError, match="build failed with exit code 4"):
        build_simulator(failing, build, build / ".built3", log)


def test_an_environment_failure_names_its_field(tmp_path):
    import logging

    requirements = tmp_path / "requirements.txt"
    requirements.write_text("")
    spec = parse_simulator({"command": ["{python}", "x.py"], "environment": {
        "requirements": str(requirements), "python": "no_python_xyz"}}, FIELD)
    with pytest.raises(RuntimeError, match=r"environment: create venv: the program "
                                           r"'no_python_xyz' is not on PATH"):
        build_environment(spec, tmp_path / "env", tmp_path / "env" / ".built",
                          logging.getLogger("test"))


def test_a_per_sample_callable_runs_in_its_own_environment(tmp_path):
    import logging

    spec = parse_simulator({"callable": f"{HERE}/toy_stdlib.py:one", "batched": False,
                            "environment": {"requirements": f"{HERE}/requirements.txt",
                                            "python": sys.executable}}, FIELD)
    env = tmp_path / "env"
    build_environment(spec, env, env / ".built", logging.getLogger("test"))
    python = env / "bin" / "python"
    assert subprocess.run([python, "-c", "import numpy"], capture_output=True).returncode != 0
    model = UserModel(SPACE, spec, "toy", tmp_path / "build", str(python), tmp_path / "work", 1,
                      REPO)
    inputs = _inputs(6)
    table = model.simulate(inputs)  # one thread, yet in a worker: the workflow has no venv
    model.close()
    assert (table["status"] == OK).all(), table["reason"].tolist()
    pd.testing.assert_frame_equal(table[SPACE.output_columns], _expected(inputs))


def _settings(target: str, batched: bool = True, options: dict | None = None):
    from metacirc.study.entries import ModelSettings

    fields = {f.name for f in dataclasses.fields(ModelSettings)}
    if "simulator" not in fields:
        pytest.skip("metacirc.study.entries.ModelSettings has no simulator field yet (H1)")
    return ModelSettings(name="toy", variant=None, space_file=f"{HERE}/toy.yaml",
                         options=options or {},
                         simulator={"callable": target, "batched": batched})


def test_a_shard_of_a_user_model_is_the_same_whatever_the_batch_size_or_threads(tmp_path):
    design = _inputs(30, first_id=0).reset_index(names="sample_id")
    settings = _settings(f"{HERE}/toy.py:one_raises", batched=False)
    tables = []
    for threads, batch_size in ((1, 64), (2, 7)):
        model = build_user_model(settings, threads, REPO)
        tables.append(simulate_design(model, design, batch_size))
        model.close()
    pd.testing.assert_frame_equal(tables[0], tables[1])
    assert set(tables[0]["status"]) == {OK, SIMULATION_ERROR}
    assert list(tables[0]["sample_id"]) == list(range(30))


# ---------------------------------------------------------------------- the workflow

SNAKEMAKE = str(Path(sys.executable).with_name("snakemake"))


@pytest.mark.slow
def test_a_study_of_a_user_callable_runs_through_the_data_stages_and_an_nn(tmp_path):
    workdir = copy_workflow(REPO, tmp_path / "study")
    (workdir / "tests").mkdir()
    subprocess.run(["cp", "-r", str(REPO / HERE), str(workdir / "tests")], check=True)
    study = {
        "seed": 4,
        "models": {"toy": {
            "space_file": f"{HERE}/toy.yaml",
            "base_samples": 32,
            "second_order": False,
            "methods": ["nn"],
            "simulator": {"callable": f"{HERE}/toy.py:one_raises", "batched": False,
                          "threads": 2},
        }, "toy_waves": {  # the same model, its runs chosen in waves (issue 20, item 6)
            "space_file": f"{HERE}/toy.yaml",
            "methods": ["nn"],
            "design": {"scheme": "adaptive", "initial": 16, "batch": 8, "budget": 32,
                       "candidates": 64},
            "test_design": {"runs": 32},
            "simulator": {"callable": f"{HERE}/toy.py:one_raises", "batched": False},
        }},
        # runs against accuracy on the user model, its runs in the stage's own job
        "efficiency": {"enabled": True, "models": ["toy_waves"], "sizes": [16, 32],
                       "seeds": 1, "schemes": ["sobol", "adaptive"], "initial": 16,
                       "batch": 8, "candidates": 64},
        "simulation": {"shards": 2, "batch_size": 16},
        "split": {"training_sizes": [40]},
        "surrogates": {"methods": ["nn"], "settings": {"nn": {"epochs": 5, "max_steps": 30}}},
        "sensitivity": {"enabled": False},
        "inverse": {"enabled": False},
        "uq": {"enabled": False},
        "morris": {"enabled": False},
    }
    (workdir / "config" / "config.yaml").write_text(yaml.safe_dump(study))
    targets = ["results/toy/dataset.parquet", "results/toy/split/split.parquet",
               "results/toy/surrogates/nn", "results/toy_waves/dataset.parquet",
               "results/toy_waves/design/efficiency.csv"]
    result = subprocess.run([SNAKEMAKE, "--cores", "2", *targets], cwd=workdir,
                            capture_output=True, text=True, timeout=1200)
    assert result.returncode == 0, result.stdout[-4000:] + result.stderr[-4000:]
    dataset = pd.read_parquet(workdir / "results/toy/dataset.parquet")
    from metacirc.sampling import design_size

    assert len(dataset) == design_size(len(SPACE.sampled_inputs), 32, False)
    high = dataset["a"] > 0.5
    assert (dataset.loc[high, "status"] == SIMULATION_ERROR).all()
    assert (dataset.loc[~high, "status"] == OK).all()
    np.testing.assert_allclose(dataset.loc[~high, "y"],
                               dataset.loc[~high, "a"] + dataset.loc[~high, "b"])
    counts = pd.read_csv(workdir / "results/toy/status_counts.csv")
    assert set(counts["status"]) == {OK, SIMULATION_ERROR}
    assert any((workdir / "results/toy/surrogates/nn").iterdir())
    # the adaptive entry: wave 0 (16 Sobol' runs), then two waves of 8 proposed from the
    # runs so far; its budget counts the failed runs, which stay with their status
    waves = pd.read_parquet(workdir / "results/toy_waves/dataset.parquet")
    assert list(waves["sample_id"]) == list(range(32))
    assert list(waves["wave"]) == [0] * 16 + [1] * 8 + [2] * 8
    high = waves["a"] > 0.5
    assert high.any() and (waves.loc[high, "status"] == SIMULATION_ERROR).all()
    assert (waves.loc[~high, "status"] == OK).all()
    table = pd.read_csv(workdir / "results/toy_waves/design/waves.csv")
    assert list(table["wave"]) == [0, 1, 2]
    # the efficiency stage ran the user model itself: every scheme and size, each
    # training on the runs that did not fail (fewer than it spent)
    efficiency = pd.read_csv(workdir / "results/toy_waves/design/efficiency.csv")
    assert sorted(zip(efficiency["scheme"], efficiency["runs"], strict=True)) == [
        ("adaptive", 16), ("adaptive", 32), ("sobol", 16), ("sobol", 32)]
    assert (efficiency["pool_median"] < efficiency["runs"]).all()
    assert (efficiency["pool_median"] > 0).all()
    assert efficiency["lowest_q2_median"].notna().all()
