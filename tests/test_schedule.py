"""The run schedule read from a Snakemake log: jobs, dependencies, critical path, bounds."""

from __future__ import annotations

from pathlib import Path

import pytest
from metacirc import schedule

LOG = """\
Building DAG of jobs...
Provided cores: 2
[Fri Dec 18 10:00:00 2026]
localrule sample_design:
    input: config/models/pah.yaml
    output: results/pah/design.parquet, results/pah/design.json
    jobid: 3
    wildcards: model=pah
Shell command: None
[Fri Dec 18 10:00:02 2026]
Finished jobid: 3 (Rule: sample_design)
[Fri Dec 18 10:00:02 2026]
rule simulate_shard:
    input: results/pah/design.parquet
    output: results/pah/shards
    jobid: 5
    wildcards: model=pah
    threads: 2
[Fri Dec 18 10:00:02 2026]
rule fit_surrogates:
    input: results/pah/design.json
    output: results/pah/surrogates/nn/model.json
    jobid: 7
    wildcards: model=pah, method=nn
[Fri Dec 18 10:00:12 2026]
Finished jobid: 7 (Rule: fit_surrogates)
[Fri Dec 18 10:00:32 2026]
Finished jobid: 5 (Rule: simulate_shard)
[Fri Dec 18 10:00:32 2026]
rule merge_shards:
    input: results/pah/shards/0.parquet
    output: results/pah/simulations.parquet
    jobid: 8
    wildcards: model=pah
[Fri Dec 18 10:00:40 2026]
Finished jobid: 8 (Rule: merge_shards)
[Fri Dec 18 10:00:40 2026]
rule all:
    input: results/pah/simulations.parquet, results/pah/surrogates/nn/model.json
    jobid: 0
"""


def test_jobs_times_and_threads_are_read_from_the_log():
    jobs = {job.jobid: job for job in schedule.parse_log(LOG)}
    assert set(jobs) == {0, 3, 5, 7, 8}
    assert (jobs[5].start, jobs[5].end, jobs[5].threads) == (2.0, 32.0, 2)
    assert jobs[7].wildcards == "model=pah, method=nn"
    assert jobs[0].end is None and jobs[0].duration == 0.0


def test_dependencies_follow_files_and_files_inside_output_folders():
    needs = schedule.dependencies(schedule.parse_log(LOG))
    assert needs[5] == {3} and needs[7] == {3}
    assert needs[8] == {5}  # reads a file inside the shard folder of job 5
    assert needs[0] == {7, 8}


def test_critical_path_is_the_longest_chain_and_bounds_follow():
    jobs = schedule.parse_log(LOG)
    assert [job.jobid for job in schedule.critical_path(jobs)] == [3, 5, 8]
    limits = schedule.bounds(jobs, cores=2)
    assert limits["critical_path_s"] == 2 + 30 + 8
    assert limits["wall_s"] == 40
    assert limits["thread_seconds"] == 2 + 2 * 30 + 10 + 8
    assert limits["core_bound_s"] == limits["thread_seconds"] / 2
    assert "limited by its chain" in schedule.markdown_summary(jobs, cores=2)


def test_cli_writes_the_summary_table_and_chart(tmp_path: Path):
    log = tmp_path / "run.snakemake.log"
    log.write_text(LOG)
    schedule.main(["--log", str(log), "--cores", "2", "--out", str(tmp_path / "out")])
    table = (tmp_path / "out" / "schedule_jobs.csv").read_text().splitlines()
    assert len(table) == 1 + 5
    assert (tmp_path / "out" / "schedule.png").read_bytes()[:4] == b"\x89PNG"
    assert "merge_shards[model=pah]" in (tmp_path / "out" / "schedule.md").read_text()


def test_cli_rejects_bad_cores_and_a_missing_log(tmp_path: Path):
    with pytest.raises(SystemExit):
        schedule.main(["--log", str(tmp_path / "x.log"), "--cores", "0"])
    with pytest.raises(FileNotFoundError, match="no Snakemake log"):
        schedule.newest_log(tmp_path)


def test_the_newest_log_that_names_a_job_is_read(tmp_path: Path):
    (tmp_path / "2026-12-18T100000.000000.snakemake.log").write_text(LOG)
    (tmp_path / "2026-12-18T110000.000000.snakemake.log").write_text("Building DAG of jobs...\n")
    assert schedule.newest_log(tmp_path).name.startswith("2026-12-18T100000")
