"""How the workflow fails and resumes: the default profile, clear errors before any job, the
stale lock of a killed run (the kill-and-resume run itself: tests/test_stale_lock.py), bad
simulation inputs, and a conda environment that stands alone."""

from __future__ import annotations

import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import yaml
from metacirc.models import load_model
from metacirc.parameters import ParameterSpaceError
from metacirc.simulation import simulate_design
from metacirc.stale_lock import is_locked, runs_snakemake, snakemake_processes, unlock_if_stale
from metacirc.study.checks import check_shards, check_study_runs_something
from metacirc.study.schema import ConfigError, check_yaml_syntax, validate_config
from workflow_copy import copy_workflow

BIN = Path(sys.executable).parent
SNAKEMAKE = str(BIN / "snakemake")


def _study_copy(repo: Path, target: Path, study: str | None = None) -> Path:
    """A copy of the workflow with the tiny study of ``.test`` (or ``study``), the top-level
    profile link and the Makefile, as a user's checkout has them."""
    workdir = copy_workflow(repo, target)
    shutil.copy(repo / "Makefile", workdir / "Makefile")
    text = study if study is not None else (repo / ".test" / "config" / "config.yaml").read_text()
    (workdir / "config" / "config.yaml").write_text(text)
    return workdir


def _snakemake(args: list[str], cwd: Path, timeout: int = 300) -> subprocess.CompletedProcess:
    return subprocess.run(
        [SNAKEMAKE, *args], cwd=cwd, capture_output=True, text=True, timeout=timeout
    )


# --- the default profile ---------------------------------------------------------------------


def test_plain_snakemake_loads_the_default_profile_and_the_slurm_path_still_works(repo, tmp_path):
    assert (repo / "profiles").is_symlink()
    assert (repo / "profiles" / "default" / "config.yaml").resolve() == (
        repo / "workflow" / "profiles" / "default" / "config.yaml"
    )
    workdir = _study_copy(repo, tmp_path)
    plain = _snakemake(["-n"], workdir)  # no --cores, no --workflow-profile
    assert plain.returncode == 0, plain.stderr[-3000:]
    assert "Using workflow specific profile profiles/default" in plain.stderr
    slurm = _snakemake(["-n", "--workflow-profile", "workflow/profiles/slurm"], workdir)
    assert slurm.returncode == 0, slurm.stderr[-3000:]
    assert "workflow specific profile workflow/profiles/slurm" in slurm.stderr
    assert "profiles/default" not in slurm.stderr


# --- errors before any job -------------------------------------------------------------------


def test_yaml_syntax_error_names_file_line_and_column(tmp_path):
    bad = tmp_path / "study.yaml"
    bad.write_text("seed: 3\nmodels:\n  perfusion: {base_samples: 8\nsplit: [1\n")
    with pytest.raises(ConfigError, match=r"study\.yaml, line 4, column 6: not valid YAML"):
        check_yaml_syntax(bad)
    bad.write_text("seed: 3\nmodels:\n  perfusion:\n\tbase_samples: 8\n")
    with pytest.raises(ConfigError, match=r"line 4, column 1: not valid YAML.*spaces, not tabs"):
        check_yaml_syntax(bad)
    good = tmp_path / "study.json"
    good.write_text('{\n\t"seed": 3\n}\n')  # tab-indented JSON: valid for Snakemake
    check_yaml_syntax(good)
    check_yaml_syntax(tmp_path / "missing.yaml")  # left to Snakemake


def test_yaml_syntax_error_in_the_study_config_is_a_few_lines_not_a_traceback(repo, tmp_path):
    bad = "seed: 3\nmodels:\n  perfusion: {base_samples: 8\nsplit: [1\n"
    workdir = _study_copy(repo, tmp_path, bad)
    result = _snakemake(["-n"], workdir)
    output = result.stdout + result.stderr
    assert result.returncode != 0
    assert "config/config.yaml, line 4, column 6: not valid YAML" in output, output[-2000:]
    assert "Traceback" not in output and len(output.splitlines()) < 10, output
    assert not (workdir / "results").exists()
    # a --configfile is read by Snakemake itself (no line there); the checker gives it
    (workdir / "config" / "config.yaml").write_text("seed: 3\n")
    (workdir / "extra.yaml").write_text(bad)
    result = _snakemake(["-n", "--configfile", "extra.yaml"], workdir)
    assert result.returncode != 0 and "Traceback" not in result.stdout + result.stderr
    check = subprocess.run(
        [sys.executable, "-m", "metacirc.study", "extra.yaml", "config/config.yaml"],
        cwd=workdir, capture_output=True, text=True, timeout=60,
    )
    assert check.returncode == 1
    assert "extra.yaml, line 4, column 6: not valid YAML" in check.stderr
    assert "config/config.yaml: valid study config" in check.stdout


def test_no_shards_and_an_empty_study_are_errors_and_empty_shards_a_warning():
    study = validate_config({"models": {"perfusion": {"base_samples": 8, "second_order": False}},
                             "simulation": {"shards": 2}})
    assert check_shards(study, 2) == []
    with pytest.raises(ConfigError, match=r"--set-scatter simulate=0 .*simulate nothing"):
        check_shards(study, 0)
    (warning,) = check_shards(study, 100)  # 88 runs: (9 + 2) x 8
    assert "100 shards for the 88 runs of study entry perfusion" in warning
    assert "12 of its shard jobs will be empty" in warning
    study["models"]["perfusion"]["enabled"] = False
    study["morris"]["enabled"] = False
    with pytest.raises(ConfigError, match=r"config field models: every entry has enabled: false"):
        check_study_runs_something(study)
    study["morris"]["enabled"] = True  # Morris screening alone is a study
    check_study_runs_something(study)


def test_shard_and_empty_study_errors_stop_snakemake_at_parse_time(repo, tmp_path):
    workdir = _study_copy(repo, tmp_path)
    none = _snakemake(["-n", "--set-scatter", "simulate=0"], workdir)
    assert none.returncode != 0
    assert "--set-scatter simulate=0 (config field simulation.shards is 2)" in none.stdout
    many = _snakemake(["-n", "--set-scatter", "simulate=100"], workdir)
    assert many.returncode == 0, many.stderr[-2000:]
    assert "12 of its shard jobs will be empty" in many.stdout + many.stderr
    (workdir / "config" / "config.yaml").write_text(
        "models: {perfusion: {enabled: false}}\nmorris: {enabled: false}\n"
    )
    empty = _snakemake(["-n"], workdir)
    assert empty.returncode != 0
    assert "every entry has enabled: false (['perfusion'])" in empty.stdout
    assert not (workdir / "results").exists()


# --- bad simulation inputs -------------------------------------------------------------------


def test_a_string_input_names_its_column_and_a_nan_is_not_a_number():
    model = load_model("perfusion")
    first = model.sampled_inputs[0]
    with pytest.raises(ParameterSpaceError,
                       match=rf"input column '{first.name}' holds 'abc' in row 1, which is not"):
        model.simulate(pd.DataFrame({first.name: [first.default, "abc"]}))
    result = model.simulate(pd.DataFrame({first.name: [np.nan, first.high + 1.0]}))
    assert list(result["status"]) == ["invalid_input", "invalid_input"]
    nan_reason, high_reason = result["reason"]
    assert nan_reason.startswith(f"input {first.name}=nan is not a number; allowed are [")
    assert "np.float64" not in nan_reason + high_reason and "bounds" not in nan_reason
    assert high_reason.startswith(f"input {first.name}={first.high + 1.0!r} outside its bounds")


def test_a_string_in_a_design_fails_the_shard_before_any_batch_naming_its_sample():
    model = load_model("perfusion")
    name = model.sampled_inputs[1].name
    design = pd.DataFrame({"sample_id": [10, 11, 12],
                           name: [model.sampled_inputs[1].default] * 2 + ["1,5"]})
    with pytest.raises(ParameterSpaceError, match=rf"'{name}' holds '1,5' in sample_id 12"):
        simulate_design(model, design, batch_size=1)


# --- the stale lock --------------------------------------------------------------------------


def test_command_lines_of_snakemake_and_its_jobs_are_recognised():
    python = "/opt/venv/bin/python"
    assert runs_snakemake([python, "/opt/venv/bin/snakemake", "--cores", "2"])
    assert runs_snakemake(["/opt/venv/bin/snakemake"])
    assert runs_snakemake([python, "-m", "snakemake", "-n"])
    assert runs_snakemake([python, "/w/.snakemake/scripts/tmpab12.simulate_shard.py"])
    assert runs_snakemake(["/bin/bash", "-c", f"set -euo pipefail; {python} "
                           "/w/.snakemake/scripts/tmpab12.fit_surrogates.py"])
    assert not runs_snakemake(["vim", "Snakefile"])
    assert not runs_snakemake(["tail", "-f", "/w/.snakemake/log/x.snakemake.log"])


def test_a_lock_is_kept_while_a_job_of_the_run_still_works_in_the_directory(tmp_path):
    assert unlock_if_stale(SNAKEMAKE, launch=tmp_path) == (True, None)  # not locked: nothing to do
    (tmp_path / ".snakemake" / "locks").mkdir(parents=True)
    (tmp_path / ".snakemake" / "locks" / "0.output.lock").write_text("results/a\n")
    scripts = tmp_path / ".snakemake" / "scripts"
    scripts.mkdir()
    (scripts / "tmpjob.simulate_shard.py").write_text("import time\ntime.sleep(60)\n")
    job = subprocess.Popen([sys.executable, str(scripts / "tmpjob.simulate_shard.py")],
                           cwd=tmp_path)
    try:
        deadline = time.monotonic() + 10
        while job.pid not in snakemake_processes(tmp_path) and time.monotonic() < deadline:
            time.sleep(0.05)
        assert job.pid in snakemake_processes(tmp_path)
        may_run, message = unlock_if_stale(SNAKEMAKE, launch=tmp_path)
        assert not may_run and f"pid {job.pid}" in message and "still at work" in message
        assert is_locked(tmp_path)
    finally:
        job.kill()
        job.wait()
    assert job.pid not in snakemake_processes(tmp_path)


# A run killed mid-way and resumed with make run: tests/test_stale_lock.py (the one
# kill-and-resume scenario, in the checkout's root and with --directory .test).


# --- the conda environment -------------------------------------------------------------------


def _pins(lines: list[str]) -> list[str]:
    return sorted(line.strip() for line in lines if line.strip() and not line.startswith("#"))


def test_conda_environment_is_self_contained_with_the_pins_make_installs(repo):
    env = yaml.safe_load((repo / "envs" / "metacirc.yaml").read_text())
    pip = [entry for entry in env["dependencies"] if isinstance(entry, dict)]
    assert len(pip) == 1 and set(pip[0]) == {"pip"}
    listed = pip[0]["pip"]
    assert not [p for p in listed if p.startswith("-") or "/" in p or p.startswith(".")]
    lock = repo / "envs" / "requirements.lock.txt"
    assert "requirements.lock.txt" in (repo / "Makefile").read_text()  # what make installs
    assert _pins(listed) == _pins(lock.read_text().splitlines())
    python = next(e for e in env["dependencies"] if isinstance(e, str) and e.startswith("python="))
    assert python == f"python={sys.version_info.major}.{sys.version_info.minor}"


def test_every_script_job_finds_the_package_of_its_own_checkout(repo, tmp_path):
    workdir = _study_copy(repo, tmp_path)
    result = _snakemake(["--cores", "1", "--until", "sample_design", "--skip-script-cleanup"],
                        workdir)
    assert result.returncode == 0, result.stderr[-3000:]
    (script,) = (workdir / ".snakemake" / "scripts").glob("*.sample_design.py")
    preamble = script.read_text().split("snakemake preamble end")[0]
    assert repr(str(workdir / "workflow")) in preamble  # on the job's path without install
