"""The SLURM profile against a real one-node SLURM cluster on localhost (tests/slurm).

One module fixture starts the cluster (installing Debian's slurm-wlm and munge first when
they are missing) and launches four runs of a tiny study side by side, each in its own copy
of the workflow:

- ``slurm``: through ``--workflow-profile workflow/profiles/slurm``; the simulation shards
  ask for too little memory on their first attempt, so SLURM kills them and the retry
  (with ``attempt`` = 2 asking for more) must succeed;
- ``failing``: the same profile with an option value that passes every config check but
  makes each simulation shard raise;
- ``site``: the design alone, with an account, a partition and a QoS given on the command
  line as the profile documents;
- ``local``: ``snakemake --cores 2``, the reference the SLURM outputs must equal;
- ``user``: a user model (tests/user_models: a program made by a build job, run in its own
  virtual environment built by a local job), whose shards ask for what its entry says.

The module is skipped only where SLURM cannot be installed or started (no root, no apt-get,
a daemon refusing to start), with the reason and the daemons' log tails.
"""

from __future__ import annotations

import contextlib
import os
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import pytest
import yaml
from metacirc.cluster_resources import ResourceTable
from slurm.cluster import LocalSlurm, SlurmUnavailableError, ensure_installed
from workflow_copy import copy_workflow

#: One xdist_group: under pytest-xdist (pyproject.toml) the module's tests run on one worker,
#: so that its module fixtures start one cluster and one set of runs, not one per worker.
pytestmark = [pytest.mark.slow, pytest.mark.slurm, pytest.mark.xdist_group("slurm")]

REPO = Path(__file__).resolve().parents[1]
SNAKEMAKE = str(Path(sys.executable).with_name("snakemake"))

#: The tiny study of every run here, data stages only (no metamodels, no patient UQ: the
#: sections the schema enables by default); .test/config/config.yaml is the same study.
TINY_STUDY = {
    "seed": 3,
    "models": {"perfusion": {"base_samples": 8, "second_order": False}},
    "simulation": {"shards": 2, "batch_size": 50},
    "split": {"training_sizes": [20, 50]},
    "morris": {"enabled": False},
    "surrogates": {"enabled": False},
    "uq": {"enabled": False},
}

#: What every SLURM run adds to the profile: no account (none exists on this cluster), squeue
#: for job status (no slurmdbd, so no sacct; MinJobAge keeps finished jobs in squeue), quick
#: first status checks, at most two jobs at a time.
SLURM_ARGS = [
    "--workflow-profile", "workflow/profiles/slurm",
    "--slurm-no-account",
    "--slurm-status-command", "squeue",
    "--slurm-init-seconds-before-status-checks", "4",
    "--jobs", "2",
    "--latency-wait", "5",
]  # fmt: skip

#: Memory of a simulation shard per attempt: too little for the first (SLURM kills it), plenty
#: for the retry. Rules whose resources grow with ``attempt`` behave the same on a real OOM.
SHARD_MEMORY = {1: 200, 2: 2000}

#: Site settings as a user gives them on the command line (the profile's comments).
SITE_ARGS = [
    "--default-resources", "slurm_account='metacirc-site'", "slurm_partition='metacirc'",
    "--slurm-qos", "high",
]  # fmt: skip

#: A perfusion option that passes the study's checks (the key exists, and the model accepts any
#: integer >= 0) but is too large for the compiled transport code: every sample raises.
FAILING_OPTIONS = {"recirculation_passes": 10**20}

#: The shard requests of the user-model entry (its simulator: block), and its study: the
#: toy program of tests/user_models behind a wrapper made by the build step, run by the
#: interpreter of its own (bare) environment.
USER_SHARD = {"threads": 2, "mem_mb": 900, "runtime_min": 7}
USER_STUDY = {
    **TINY_STUDY,
    "models": {"toy": {
        "space_file": "tests/user_models/toy.yaml",
        "base_samples": 8,
        "second_order": False,
        "simulator": {
            "command": ["{build}/run", "{python}", "tests/user_models/program_csv.py",
                        "{inputs}", "{outputs}"],
            "chunk_size": 8,
            "build": {"command": ["sh", "-c", "printf '#!/bin/sh\\nexec \"$@\"\\n' > "
                                              "{build}/run && chmod +x {build}/run"]},
            "environment": {"requirements": "tests/user_models/requirements.txt",
                            "python": sys.executable},
            **USER_SHARD,
        },
    }},
}

SUBMITTED = re.compile(
    r"Job \d+ has been submitted with SLURM jobid (\d+) \(log: (\S+?)\)\.?$", re.MULTILINE
)
#: A run not ended by then is stopped (a hang). Under pytest-xdist (pyproject.toml) the other
#: worker runs other tests on the same 2 cores, and the runs take up to twice as long as alone:
#: 480 s stopped the slurm run mid-way in a full run on a 2-core machine with other load.
RUN_TIMEOUT_S = 1200


def _copy_workflow(target: Path) -> Path:
    return copy_workflow(REPO, target)


@dataclass
class Run:
    """One snakemake run in its own workflow copy."""

    name: str
    workdir: Path
    process: subprocess.Popen
    started: float
    returncode: int | None = None
    output: str = ""
    seconds: float = 0.0
    timed_out: bool = False

    def poll(self) -> bool:
        """Whether the run has ended; past ``RUN_TIMEOUT_S`` it is stopped first: SIGTERM to
        its own process group, SIGKILL a minute later (a Snakemake that has lost its cluster
        waits for its jobs for ever), so that no run outlives the module's cluster."""
        if self.returncode is not None:
            return True
        if self.process.poll() is None and time.monotonic() - self.started > RUN_TIMEOUT_S:
            self.timed_out = True
            for stop in (signal.SIGTERM, signal.SIGKILL):
                with contextlib.suppress(ProcessLookupError):
                    os.killpg(self.process.pid, stop)
                try:
                    self.process.wait(timeout=60)
                    break
                except subprocess.TimeoutExpired:
                    continue
        if self.process.poll() is None:
            return False
        self.returncode = self.process.returncode
        self.seconds = time.monotonic() - self.started
        self.output = (self.workdir / "snakemake.out").read_text()
        return True

    def submitted(self) -> list[tuple[str, str, str]]:
        """``(slurm jobid, rule, wildcards)`` of every sbatch submission, in order."""
        jobs = []
        for jobid, log in SUBMITTED.findall(self.output):
            parts = Path(log).parts
            jobs.append((jobid, parts[-3].removeprefix("rule_"), parts[-2]))
        return jobs

    def describe(self) -> str:
        stopped = f", stopped after {RUN_TIMEOUT_S} s" if self.timed_out else ""
        return f"{self.name} run (exit {self.returncode}{stopped}):\n{self.output[-6000:]}"


def _launch(name: str, workdir: Path, study: dict, args: list[str], env: dict,
            folders: tuple[str, ...] = ()) -> Run:
    _copy_workflow(workdir)
    for folder in folders:  # what a study needs beyond the workflow (a user model's files)
        shutil.copytree(REPO / folder, workdir / folder,
                        ignore=shutil.ignore_patterns("__pycache__"))
    (workdir / "config" / "config.yaml").write_text(yaml.safe_dump(study))
    with (workdir / "snakemake.out").open("w") as out:
        process = subprocess.Popen(
            [SNAKEMAKE, *args],
            cwd=workdir,
            env=env,
            stdout=out,
            stderr=subprocess.STDOUT,
            start_new_session=True,
        )
    return Run(name, workdir, process, time.monotonic())


@pytest.fixture(scope="module")
def cluster() -> Iterator[LocalSlurm]:
    """A running one-node SLURM cluster; skips the module where none can be had."""
    root = Path(tempfile.mkdtemp(prefix="metacirc-slurm-"))
    local = LocalSlurm(root)
    try:
        installed_s = ensure_installed()
        started = time.monotonic()
        local.start()
    except SlurmUnavailableError as error:
        local.stop()
        shutil.rmtree(root, ignore_errors=True)
        pytest.skip(f"no SLURM cluster on this machine: {error}")
    print(
        f"\nSLURM: apt install {installed_s:.0f} s, daemons up in "
        f"{time.monotonic() - started:.1f} s ({local.cpus} CPUs, {local.memory_mb} MB)"
    )
    try:
        yield local
    finally:
        local.stop()
        shutil.rmtree(root, ignore_errors=True)


@pytest.fixture(scope="module")
def runs(cluster: LocalSlurm, tmp_path_factory: pytest.TempPathFactory) -> dict[str, Run]:
    """The runs of the module docstring, launched together and waited for."""
    base = tmp_path_factory.mktemp("slurm_runs")
    memory = f"{SHARD_MEMORY[1]} if attempt == 1 else {SHARD_MEMORY[2]}"
    failing = {
        **TINY_STUDY,
        "models": {"perfusion": {**TINY_STUDY["models"]["perfusion"], "options": FAILING_OPTIONS}},
    }
    launched = [
        _launch(
            "slurm",
            base / "slurm",
            TINY_STUDY,
            [*SLURM_ARGS, "--set-resources", f"simulate_shard:mem_mb={memory}"],
            cluster.env,
        ),
        _launch("failing", base / "failing", failing, [*SLURM_ARGS, "--retries", "0"], cluster.env),
        _launch(
            "site",
            base / "site",
            TINY_STUDY,
            [*SLURM_ARGS, *SITE_ARGS, "--verbose", "results/perfusion/design.parquet"],
            cluster.env,
        ),
        _launch("local", base / "local", TINY_STUDY, ["--cores", "2"], dict(os.environ)),
        _launch("user", base / "user", USER_STUDY, SLURM_ARGS, cluster.env,
                ("tests/user_models",)),
    ]
    while not all([run.poll() for run in launched]):
        time.sleep(1)
    print("\n" + ", ".join(f"{run.name} run {run.seconds:.0f} s" for run in launched))
    return {run.name: run for run in launched}


def test_tiny_study_runs_through_sbatch(runs: dict[str, Run], cluster: LocalSlurm):
    run = runs["slurm"]
    assert run.returncode == 0, run.describe()
    jobs = run.submitted()
    rules = {rule for _, rule, _ in jobs}
    heavy = {"sample_design", "simulate_shard", "filter_physiological", "split_dataset"}
    assert heavy <= rules, (rules, run.describe())
    assert "all" not in rules
    names = set()
    for jobid, rule, wildcards in jobs:
        job = cluster.job(jobid)  # the scheduler's own record of the job
        assert job["WorkDir"] == str(run.workdir)
        assert job["Comment"] == f"rule_{rule}_wildcards_{wildcards}"
        names.add(job["JobName"])
        if rule != "simulate_shard":
            assert job["JobState"] == "COMPLETED", (jobid, rule, job)
            # the request of workflow/resources.yaml (attempt 1) is what SLURM holds
            table = ResourceTable.load(REPO / "workflow" / "resources.yaml")
            request = table.request(rule, wildcards)  # wildcards: the model, for these rules
            assert job["MinMemoryNode"] == f"{request.mem_mb}M", (rule, job)
            hours, minutes = divmod(request.runtime_min, 60)
            assert job["TimeLimit"] == f"{hours:02d}:{minutes:02d}:00", (rule, job)
    assert len(names) == 1  # one Snakemake run, one SLURM job name (the run's id)


def test_shard_killed_over_memory_is_retried_with_more_and_succeeds(
    runs: dict[str, Run], cluster: LocalSlurm
):
    run = runs["slurm"]
    assert run.returncode == 0, run.describe()
    attempts: dict[str, list[str]] = {}
    for jobid, rule, wildcards in run.submitted():
        if rule == "simulate_shard":
            attempts.setdefault(wildcards, []).append(jobid)
    assert sorted(attempts) == ["perfusion_1-of-2", "perfusion_2-of-2"], run.describe()
    for wildcards, jobids in attempts.items():
        assert len(jobids) == 2, (wildcards, jobids)
        first, retry = (cluster.job(jobid) for jobid in jobids)
        assert first["JobState"] in ("FAILED", "OUT_OF_MEMORY"), first
        assert first["MinMemoryNode"] == f"{SHARD_MEMORY[1]}M"
        assert retry["JobState"] == "COMPLETED", retry
        assert retry["MinMemoryNode"] == f"{SHARD_MEMORY[2]}M"
        slurm_log = run.workdir / ".snakemake" / "slurm_logs" / "rule_simulate_shard"
        kept = slurm_log / wildcards / f"{jobids[0]}.log"  # failed jobs keep their SLURM log
        assert "exceeded memory limit" in kept.read_text()


def test_slurm_outputs_equal_a_local_run_byte_for_byte(runs: dict[str, Run]):
    slurm, local = runs["slurm"], runs["local"]
    assert slurm.returncode == 0, slurm.describe()
    assert local.returncode == 0, local.describe()
    results = Path("results") / "perfusion"
    files = [results / "dataset.parquet"]
    files += sorted(p.relative_to(local.workdir) for p in (local.workdir / results).glob("split/*"))
    assert len(files) >= 4  # dataset, split, train, test (+ training_sizes.json)
    for path in files:
        assert (slurm.workdir / path).read_bytes() == (local.workdir / path).read_bytes(), path


def test_failing_shard_is_reported_with_its_log_and_leaves_no_output(
    runs: dict[str, Run], cluster: LocalSlurm
):
    run = runs["failing"]
    assert run.returncode != 0, run.describe()
    assert "Error in rule simulate_shard" in run.output, run.describe()
    shards = [(jobid, wc) for jobid, rule, wc in run.submitted() if rule == "simulate_shard"]
    assert len(shards) == 2, run.describe()
    for jobid, wildcards in shards:
        assert cluster.job(jobid)["JobState"] == "FAILED"
        shard = wildcards.removeprefix("perfusion_")
        rule_log = f"logs/simulate_shard/perfusion/{shard}.log"
        assert rule_log in run.output  # the failure names the job's log ...
        assert "samples raised" in (run.workdir / rule_log).read_text()  # ... which says why
        slurm_log = f".snakemake/slurm_logs/rule_simulate_shard/{wildcards}/{jobid}.log"
        assert slurm_log in run.output and (run.workdir / slurm_log).exists()
    shard_dir = run.workdir / "results" / "perfusion" / "shards"
    left = sorted(p.name for p in shard_dir.iterdir())
    assert left == ["1-of-2.design.parquet", "2-of-2.design.parquet"], left  # no partial file
    assert not (run.workdir / "results" / "perfusion" / "simulations.parquet").exists()


def test_site_settings_on_the_command_line_reach_sbatch(runs: dict[str, Run], cluster: LocalSlurm):
    run = runs["site"]
    assert run.returncode == 0, run.describe()
    [(jobid, rule, _)] = run.submitted()
    assert rule == "sample_design"
    job = cluster.job(jobid)
    assert (job["Account"], job["Partition"]) == ("metacirc-site", "metacirc"), job
    # without accounting storage SLURM records no QoS; the submission itself must carry it
    [call] = [line for line in run.output.splitlines() if "sbatch call:" in line]
    assert " -A metacirc-site " in call and " -p metacirc " in call and " --qos=high " in call


def test_a_user_model_builds_once_and_its_shards_ask_for_what_its_entry_says(
    runs: dict[str, Run], cluster: LocalSlurm
):
    import pandas as pd

    run = runs["user"]
    assert run.returncode == 0, run.describe()
    jobs = run.submitted()
    rules = [rule for _, rule, _ in jobs]
    assert rules.count("build_simulator") == 1, run.describe()
    assert "build_environment" not in rules  # a local job: pip may need the internet
    assert (run.workdir / "results/toy/simulator/env/.built").is_file()
    shards = [jobid for jobid, rule, _ in jobs if rule == "simulate_shard"]
    assert len(shards) == 2, run.describe()
    for jobid in shards:
        job = cluster.job(jobid)
        assert job["JobState"] == "COMPLETED", job
        assert job["MinMemoryNode"] == f"{USER_SHARD['mem_mb']}M", job
        assert job["TimeLimit"] == f"00:{USER_SHARD['runtime_min']:02d}:00", job
        assert job["CPUs/Task"] == str(USER_SHARD["threads"]), job
    dataset = pd.read_parquet(run.workdir / "results/toy/dataset.parquet")
    assert (dataset["status"] == "ok").all()
    assert ((dataset["y"] - dataset["a"] - dataset["b"]).abs() < 1e-12).all()
