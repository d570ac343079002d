"""The schedule of a finished Snakemake run: when each job ran, which jobs waited for
which, and the critical path, read from the run's log (``.snakemake/log/*.snakemake.log``).

Snakemake logs every job's start (a ``[date]`` line, then ``rule <name>:`` with its
``input:``, ``output:``, ``jobid:`` and ``threads:``) and its end (``Finished jobid: N``),
to the second. A job depends on another when one of its inputs is (or lies inside) one of
the other's outputs. The critical path is the chain of dependent jobs with the largest
summed duration: no number of cores finishes the run sooner. With ``cores`` cores the run
also cannot take less than its thread-seconds over ``cores``; the larger of the two bounds
says whether a run is limited by its chain (priorities help) or by its cores (only less
work helps).

``python -m metacirc.schedule [--log LOG] [--cores 2] [--out DIR]`` writes
``schedule.md`` (bounds and the critical path), ``schedule_jobs.csv`` (one row a job) and
``schedule.png`` (a Gantt chart with the critical path marked) for the newest log.
"""

from __future__ import annotations

import argparse
import re
from dataclasses import dataclass, field
from datetime import datetime
from pathlib import Path

import pandas as pd

from metacirc.io import atomic_path

STAMP = re.compile(r"^\[(\w{3} \w{3} +\d+ \d\d:\d\d:\d\d \d{4})\]$")
START = re.compile(r"^(?:local)?(?:rule|checkpoint) (\w+):$")
FINISHED = re.compile(r"^Finished jobid: (\d+)")
FIELD = re.compile(r"^    (\w+): (.*)$")
TIME_FORMAT = "%a %b %d %H:%M:%S %Y"


@dataclass
class Job:
    """One job of a run: its rule, wildcards, files, threads and its start and end (s from
    the run's first start; ``end`` is None for a job that did not finish)."""

    jobid: int
    rule: str
    wildcards: str = ""
    inputs: list[str] = field(default_factory=list)
    outputs: list[str] = field(default_factory=list)
    threads: int = 1
    start: float = 0.0
    end: float | None = None

    @property
    def duration(self) -> float:
        """Wall seconds from start to end (0 for an unfinished job)."""
        return 0.0 if self.end is None else self.end - self.start

    @property
    def label(self) -> str:
        """``rule[wildcards]``, the job's name in tables and charts."""
        return f"{self.rule}[{self.wildcards}]" if self.wildcards else self.rule


def parse_log(text: str) -> list[Job]:
    """Every job started in a Snakemake log, with its end where the log has one.

    Times are seconds after the first job's start. A job id logged twice (a rerun in the
    same log) keeps its last start."""
    jobs: dict[int, Job] = {}
    stamp: datetime | None = None
    origin: datetime | None = None
    current: Job | None = None
    for line in text.splitlines():
        if m := STAMP.match(line):
            stamp = datetime.strptime(m.group(1), TIME_FORMAT)
            origin = origin or stamp
            current = None
        elif (m := START.match(line)) and stamp is not None and origin is not None:
            current = Job(jobid=-1, rule=m.group(1), start=(stamp - origin).total_seconds())
        elif current is not None and (m := FIELD.match(line)):
            key, value = m.groups()
            if key == "jobid":
                current.jobid = int(value)
                jobs[current.jobid] = current
            elif key in ("input", "output"):
                files = [f.strip() for f in value.split(",") if f.strip()]
                (current.inputs if key == "input" else current.outputs).extend(files)
            elif key == "threads":
                current.threads = int(value)
            elif key == "wildcards":
                current.wildcards = value.strip()
        elif (m := FINISHED.match(line)) and stamp is not None and origin is not None:
            job = jobs.get(int(m.group(1)))
            if job is not None:
                job.end = (stamp - origin).total_seconds()
            current = None
        elif not line.startswith("    "):
            current = None
    return sorted(jobs.values(), key=lambda job: (job.start, job.jobid))


def dependencies(jobs: list[Job]) -> dict[int, set[int]]:
    """For each job id, the ids of the jobs whose outputs it reads (a file, or a file
    inside an output directory)."""
    producer = {path.rstrip("/"): job.jobid for job in jobs for path in job.outputs}
    needs: dict[int, set[int]] = {}
    for job in jobs:
        wanted = set()
        for path in job.inputs:
            path = path.rstrip("/")
            candidates = [path] + [str(parent) for parent in Path(path).parents]
            wanted |= {producer[c] for c in candidates if c in producer}
        wanted.discard(job.jobid)
        needs[job.jobid] = wanted
    return needs


def critical_path(jobs: list[Job]) -> list[Job]:
    """The chain of dependent jobs with the largest summed duration, first job first."""
    needs = dependencies(jobs)
    by_id = {job.jobid: job for job in jobs}
    finish: dict[int, float] = {}
    before: dict[int, int | None] = {}

    def longest(jobid: int) -> float:
        if jobid not in finish:
            parents = [p for p in needs[jobid] if p in by_id]
            best = max(parents, key=longest, default=None)
            before[jobid] = best
            finish[jobid] = (longest(best) if best is not None else 0.0) + by_id[jobid].duration
        return finish[jobid]

    last = max(by_id, key=longest)
    chain = []
    node: int | None = last
    while node is not None:
        chain.append(by_id[node])
        node = before[node]
    return chain[::-1]


def bounds(jobs: list[Job], cores: int) -> dict[str, float]:
    """The run's wall time (first start to last end, s), its summed job time, its
    thread-seconds, the critical path's length and the core bound (thread-seconds over
    ``cores``)."""
    finished = [job for job in jobs if job.end is not None]
    wall = max((job.end for job in finished), default=0.0) - min(
        (job.start for job in jobs), default=0.0
    )
    thread_seconds = sum(min(job.threads, cores) * job.duration for job in finished)
    return {
        "wall_s": wall,
        "job_time_s": sum(job.duration for job in finished),
        "thread_seconds": thread_seconds,
        "critical_path_s": sum(job.duration for job in critical_path(jobs)) if jobs else 0.0,
        "core_bound_s": thread_seconds / cores,
    }


def job_table(jobs: list[Job]) -> pd.DataFrame:
    """One row a job: id, rule, wildcards, threads, start, end, duration (s) and whether it
    is on the critical path."""
    on_path = {job.jobid for job in critical_path(jobs)} if jobs else set()
    rows = [
        {"jobid": j.jobid, "rule": j.rule, "wildcards": j.wildcards, "threads": j.threads,
         "start_s": j.start, "end_s": j.end, "duration_s": j.duration,
         "critical": j.jobid in on_path}
        for j in jobs
    ]  # fmt: skip
    return pd.DataFrame(rows)


def markdown_summary(jobs: list[Job], cores: int) -> str:
    """The bounds and the critical path as a Markdown page."""
    limits = bounds(jobs, cores)
    limited_by = "chain" if limits["critical_path_s"] >= limits["core_bound_s"] else "cores"
    lines = [
        "# Schedule of the run",
        "",
        f"- wall time: {limits['wall_s']:.0f} s ({len(jobs)} jobs on {cores} cores)",
        f"- summed job time: {limits['job_time_s']:.0f} s; thread-seconds "
        f"{limits['thread_seconds']:.0f} s",
        f"- core bound (thread-seconds / {cores}): {limits['core_bound_s']:.0f} s",
        f"- critical path: {limits['critical_path_s']:.0f} s",
        f"- the run is limited by its {limited_by}; cores idle for "
        f"{max(0.0, cores * limits['wall_s'] - limits['thread_seconds']):.0f} core-seconds",
        "",
        "## Critical path",
        "",
        "| job | start (s) | duration (s) |",
        "|---|---:|---:|",
    ]
    lines += [f"| {job.label} | {job.start:.0f} | {job.duration:.0f} |"
              for job in critical_path(jobs)]  # fmt: skip
    by_rule = job_table(jobs).groupby("rule")["duration_s"].agg(["count", "sum"])
    lines += ["", "## Job time by rule", "", "| rule | jobs | job time (s) |", "|---|---:|---:|"]
    lines += [f"| {rule} | {int(row['count'])} | {row['sum']:.0f} |"
              for rule, row in by_rule.sort_values("sum", ascending=False).iterrows()]  # fmt: skip
    return "\n".join(lines) + "\n"


def plot_schedule(jobs: list[Job], path: Path, cores: int) -> None:
    """A Gantt chart of the run: one bar a job, on the lane of the core it could have run
    on (lanes assigned greedily by start), the critical path in red."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    on_path = {job.jobid for job in critical_path(jobs)}
    lanes: list[float] = []
    rows = []
    for job in sorted(jobs, key=lambda j: j.start):
        free = [k for k, end in enumerate(lanes) if end <= job.start]
        lane = free[0] if free else len(lanes)
        if lane == len(lanes):
            lanes.append(0.0)
        lanes[lane] = job.start + job.duration
        rows.append((lane, job))
    figure, axes = plt.subplots(figsize=(11, 1.2 + 0.5 * max(len(lanes), 1)))
    for lane, job in rows:
        colour = "#c0392b" if job.jobid in on_path else "#7f8c8d"
        axes.barh(lane, max(job.duration, 0.5), left=job.start, height=0.8, color=colour,
                  edgecolor="white", linewidth=0.5)  # fmt: skip
        if job.duration > 0.04 * max(lanes, default=1.0):
            axes.text(job.start + 1, lane, job.rule, va="center", fontsize=6, color="white",
                      clip_on=True)  # fmt: skip
    axes.set_yticks(range(len(lanes)), [f"lane {k + 1}" for k in range(len(lanes))])
    axes.set_xlabel("time since the first job started (s)")
    axes.set_title(f"Jobs of the run on {cores} cores (red: the critical path)")
    axes.invert_yaxis()
    figure.tight_layout()
    with atomic_path(path) as tmp:
        figure.savefig(tmp, format="png", dpi=150)
    plt.close(figure)


def newest_log(directory: Path = Path(".snakemake/log")) -> Path:
    """The newest Snakemake log of a working directory that names a job (a ``--report``
    or dry run logs none), else the newest log."""
    logs = sorted(directory.glob("*.snakemake.log"))
    if not logs:
        raise FileNotFoundError(f"no Snakemake log in {directory}: run the workflow first")
    return next((log for log in reversed(logs) if parse_log(log.read_text())), logs[-1])


def main(argv: list[str] | None = None) -> None:
    """Write the schedule files of a run's log (see the module's docstring)."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--log", type=Path, help="a Snakemake log (default: the newest)")
    parser.add_argument("--cores", type=int, default=2, help="the cores of the run")
    parser.add_argument("--out", type=Path, default=Path("benchmarks/rules"),
                        help="folder for schedule.md, schedule_jobs.csv, schedule.png")  # fmt: skip
    args = parser.parse_args(argv)
    if args.cores < 1:
        parser.error(f"--cores: {args.cores}; allowed values are integers >= 1")
    jobs = parse_log((args.log or newest_log()).read_text())
    if not jobs:
        raise SystemExit("the log names no job")
    args.out.mkdir(parents=True, exist_ok=True)
    with atomic_path(args.out / "schedule.md") as tmp:
        tmp.write_text(markdown_summary(jobs, args.cores))
    with atomic_path(args.out / "schedule_jobs.csv") as tmp:
        job_table(jobs).to_csv(tmp, index=False)
    plot_schedule(jobs, args.out / "schedule.png", args.cores)
    print((args.out / "schedule.md").read_text())


if __name__ == "__main__":
    main()
