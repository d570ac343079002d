"""The stale lock (metacirc.stale_lock) of a study run, with and without ``--directory``: the
directory checked is the one in the run's arguments, its lock is removed by ``snakemake ARGS
--unlock`` run from the repository root, and a run killed with SIGKILL mid-job (the default
study in the checkout's root, or ``--directory .test``) resumes with the README's command,
``make run`` (``make run ARGS="--directory .test"``), to the data of a run never killed."""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest
import yaml
from metacirc.stale_lock import is_locked, main, unlock_if_stale, working_directory
from workflow_copy import copy_workflow, session_alive, wait_for

REPO = Path(__file__).resolve().parents[1]
BIN = Path(sys.executable).parent
SNAKEMAKE = str(BIN / "snakemake")


def _checkout(repo: Path, target: Path) -> Path:
    """A copy of the workflow as a user's checkout has it: the Makefile, the ``.test`` study
    (without what a run of it left) and ``.venv`` (a link to this environment)."""
    workdir = copy_workflow(repo, target)
    shutil.copy(repo / "Makefile", workdir / "Makefile")
    shutil.copytree(repo / ".test", workdir / ".test",
                    ignore=shutil.ignore_patterns(".snakemake", "results", "logs", "benchmarks"))
    (workdir / ".venv").symlink_to(BIN.parent)
    return workdir


def _fake_lock(directory: Path) -> None:
    """The lock files a Snakemake run killed with SIGKILL leaves in ``directory``."""
    locks = directory / ".snakemake" / "locks"
    locks.mkdir(parents=True)
    (locks / "0.input.lock").write_text(str(directory / "config" / "config.yaml") + "\n")
    (locks / "0.output.lock").write_text(str(directory / "results" / "a") + "\n")


def test_the_directory_checked_is_the_one_in_the_arguments(tmp_path):
    assert working_directory([], tmp_path) == tmp_path.resolve()
    assert working_directory(["--cores", "4"], tmp_path) == tmp_path.resolve()
    study = (tmp_path / ".test").resolve()
    for arguments in (["--directory", ".test"], ["--cores", "4", "--directory", ".test"],
                      ["--directory=.test", "--cores", "2"], ["-d", ".test"], ["-d.test"],
                      ["--directory", str(study), "results/perfusion/design.parquet"]):
        assert working_directory(arguments, tmp_path) == study, arguments


def test_a_stale_lock_in_the_study_directory_is_removed_from_the_repository_root(
    repo, tmp_path, monkeypatch, capsys
):
    workdir = _checkout(repo, tmp_path / "checkout")
    study = workdir / ".test"
    _fake_lock(study)
    monkeypatch.chdir(workdir)  # as make does: the repository root, a relative snakemake
    # the root is not locked: a plain run has nothing to remove, and leaves .test locked
    assert main([".venv/bin/snakemake"]) == 0 and is_locked(study)
    assert main([".venv/bin/snakemake", "--cores", "1", "--directory", ".test"]) == 0
    assert f"removed the lock that a killed Snakemake run left in {study.resolve()}" in (
        capsys.readouterr().err
    )
    assert not is_locked(study) and not is_locked(workdir)
    assert unlock_if_stale(".venv/bin/snakemake", ["--directory", ".test"]) == (True, None)


def test_a_failed_unlock_says_which_command_failed(repo, tmp_path):
    workdir = _checkout(repo, tmp_path / "checkout")
    _fake_lock(workdir / "elsewhere")
    # a --snakefile that is not there: Snakemake cannot unlock, and the lock stays
    arguments = ["--directory", "elsewhere", "--snakefile", "missing.smk"]
    may_run, message = unlock_if_stale(SNAKEMAKE, arguments, launch=workdir)
    assert not may_run and is_locked(workdir / "elsewhere")
    assert "`snakemake --directory elsewhere --snakefile missing.smk --unlock` failed" in message


# --- a run killed with SIGKILL, resumed with make run ----------------------------------------
#
# The one kill-and-resume scenario of the suite, for both ways the README runs a study with
# make: the checkout's own study (`make run`, here with the tiny study of .test as its
# config) and a study directory (`make run ARGS="--directory .test"`).

#: The study of .test with an adaptive design of the same 88 runs: 40, then two waves of 24.
ADAPTIVE = {**yaml.safe_load((REPO / ".test" / "config" / "config.yaml").read_text())}
ADAPTIVE["models"] = {"perfusion": {"design": {"scheme": "adaptive", "initial": 40, "batch": 24,
                                               "budget": 88, "candidates": 256}}}

#: The run's snakemake arguments, the study directory (relative to the checkout), its config
#: (None: the .test study's own) and the jobs whose log tells that the kill comes mid-job (an
#: adaptive run is killed in its second wave's shards, after a wave proposed from the first).
KILLED_RUNS = {
    "root": ([], ".", None, "simulate_shard/perfusion"),
    "directory": (["--directory", ".test"], ".test", None, "simulate_shard/perfusion"),
    "adaptive": ([], ".", ADAPTIVE, "simulate_wave_shard/perfusion/1"),
}

#: What a resumed run must have made byte for byte as a run that was never killed.
SAME_DATA = ("results/perfusion/design.parquet", "results/perfusion/dataset.parquet",
             "results/perfusion/split/split.parquet")


def _study_config(config: dict | None) -> str:
    return (REPO / ".test" / "config" / "config.yaml").read_text() if config is None \
        else yaml.safe_dump(config)


@pytest.fixture(scope="module")
def never_killed(tmp_path_factory: pytest.TempPathFactory):
    """The study of a config run once to its end with plain ``snakemake`` (once per config
    in the module): the reference data."""
    made: dict[str, Path] = {}

    def reference(config: dict | None) -> Path:
        text = _study_config(config)
        if text not in made:
            workdir = _checkout(REPO, tmp_path_factory.mktemp("never_killed"))
            (workdir / "config" / "config.yaml").write_text(text)
            result = subprocess.run([SNAKEMAKE], cwd=workdir, capture_output=True, text=True,
                                    timeout=900)
            assert result.returncode == 0, result.stdout[-3000:] + result.stderr[-3000:]
            made[text] = workdir
        return made[text]

    return reference


@pytest.mark.slow
@pytest.mark.xdist_group("kill_and_resume")  # one worker: one never_killed run for both cases
@pytest.mark.parametrize("where", sorted(KILLED_RUNS))
def test_a_run_killed_mid_job_resumes_with_make_run_and_gives_the_same_data(
    where, tmp_path, never_killed
):
    arguments, folder, config, started = KILLED_RUNS[where]
    workdir = _checkout(REPO, tmp_path / "checkout")
    study = (workdir / folder).resolve()
    if folder == ".":
        (workdir / "config" / "config.yaml").write_text(_study_config(config))
    make = ["make", "run", *([f"ARGS={' '.join(arguments)}"] if arguments else []),
            "-o", ".venv/.installed"]
    shard_logs = study / "logs" / started
    with (tmp_path / "first.log").open("w") as log:
        first = subprocess.Popen([".venv/bin/snakemake", *arguments], cwd=workdir,
                                 stdout=log, stderr=subprocess.STDOUT, start_new_session=True)
    try:
        wait_for(lambda: first.poll() is not None or (shard_logs.is_dir()
                                                        and any(shard_logs.iterdir())),
                  600, "a simulation shard to start")  # after the test set's, under load
        assert first.poll() is None, (tmp_path / "first.log").read_text()[-3000:]
        refused = subprocess.run(make, cwd=workdir, capture_output=True, text=True, timeout=60)
        assert refused.returncode != 0 and "still at work" in refused.stderr, refused.stderr
        assert f"{study} is locked" in refused.stderr
        assert f"pid {first.pid}:" in refused.stderr
        os.kill(first.pid, signal.SIGKILL)
        first.wait()
        assert is_locked(study) and any((study / ".snakemake" / "incomplete").iterdir())
        # the jobs of the killed run finish by themselves (they are in its session)
        wait_for(lambda: not session_alive(first.pid), 120, "the killed run's jobs to end")
    finally:
        if session_alive(first.pid):
            os.killpg(first.pid, signal.SIGKILL)
    rerun = subprocess.run(make, cwd=workdir, capture_output=True, text=True, timeout=600)
    assert rerun.returncode == 0, rerun.stdout[-3000:] + rerun.stderr[-3000:]
    assert f"removed the lock that a killed Snakemake run left in {study}" in rerun.stderr
    assert not is_locked(study)
    assert not any((study / ".snakemake" / "incomplete").glob("*"))
    if study != workdir.resolve():  # everything in the study's directory
        assert not (workdir / "results").exists()
    assert (study / "results" / "report.html").stat().st_size > 0
    counts = pd.read_csv(study / "results" / "perfusion" / "status_counts.csv")
    assert counts["count"].sum() == 88
    planned = subprocess.run([SNAKEMAKE, "-n", *arguments], cwd=workdir,
                             capture_output=True, text=True, timeout=300)
    assert "Nothing to be done" in planned.stdout, planned.stdout[-3000:]
    reference = never_killed(config)
    for path in SAME_DATA:  # the same data as a run that was never killed
        assert (study / path).read_bytes() == (reference / path).read_bytes(), path
