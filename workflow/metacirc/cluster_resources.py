"""Cluster resources of the rules (memory in MB, run time in minutes), sized from the
Snakemake ``benchmark:`` files of the default study.

The table ``workflow/resources.yaml`` is generated from the benchmark folder by one command::

    python -m metacirc.cluster_resources benchmarks/rules -o workflow/resources.yaml

and the benchmark files it was made from are kept, for the tests, under
``tests/fixtures/benchmarks/rules`` (:data:`FIXTURE`): a test regenerates the table from them
and compares, so that the table, the margins below and the files stay in step however often
a machine that ran the study rewrites its own ``benchmarks/rules`` (whose timings are its own).

For every rule folder it holds the measured peak memory (``max_rss``, MB) and wall time
(``s``, seconds), the largest over all of the rule's jobs, and what a job asks for:

- ``mem_mb``: peak x :data:`MEMORY_MARGIN` + :data:`JOB_OVERHEAD_MB`, rounded up to
  :data:`MEMORY_STEP_MB`, at least ``FLOOR.mem_mb``;
- ``runtime_min``: wall time x :data:`RUNTIME_MARGIN`, rounded up to whole minutes, at
  least ``FLOOR.runtime_min``.

A job whose own measurement (its model, or model/method: the benchmark path without the
shard) asks for much less than the rule's largest (by :data:`DISTINCT_FACTOR`) gets an entry
of its own; any other job, measured or not, asks for the rule's largest. A rule with no
measurement at all asks for :data:`UNMEASURED`. The rules' ``resources:`` are
:func:`growing` callables that multiply the request by Snakemake's ``attempt``, so that a
job killed over its memory or time limit is retried with twice, then three times as much.

The numbers are those of the default study at its thread counts; a larger study sets
``simulation.mem_mb``/``runtime_min`` or ``surrogates.mem_mb``/``runtime_min`` (which replace
the table's request for those rules) or uses ``--set-resources``.
"""

from __future__ import annotations

import argparse
import csv
import functools
import math
import re
import sys
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from metacirc.io import atomic_path

#: Peak memory is multiplied by this (inputs of another study entry may be larger).
MEMORY_MARGIN = 1.5
#: MB added for the two Snakemake processes a cluster job runs besides the rule's script
#: (the jobstep executor and the one ``srun`` starts; a Snakemake that has parsed this
#: workflow peaks at about 220 MB). The benchmark measures the script alone.
JOB_OVERHEAD_MB = 500
#: Memory requests are rounded up to a multiple of this, in MB.
MEMORY_STEP_MB = 100
#: Wall time is multiplied by this (slower cluster cores, shared file systems, start-up).
RUNTIME_MARGIN = 3.0
#: A job's own entry is kept only where the rule's largest request is at least this many
#: times its own, in memory or in time.
DISTINCT_FACTOR = 1.5
#: The benchmark path segment of a simulation shard (``3-of-4``): shards share one entry.
SCATTER_ITEM = re.compile(r"\d+-of-\d+")
#: The Snakemake resources the table sizes, and the table's field for each.
RESOURCE_FIELDS = {"mem_mb": "mem_mb", "runtime": "runtime_min"}
#: How the table is made (written into its header).
COMMAND = "python -m metacirc.cluster_resources benchmarks/rules -o workflow/resources.yaml"
#: Where the benchmark files the committed table was made from are kept (the tests' copy).
FIXTURE = "tests/fixtures/benchmarks/rules"


@dataclass(frozen=True)
class Request:
    """What one job asks the scheduler for: memory in MB, wall time in minutes."""

    mem_mb: int
    runtime_min: int

    def as_dict(self) -> dict[str, int]:
        return {"mem_mb": self.mem_mb, "runtime_min": self.runtime_min}


#: The smallest request of a measured job.
FLOOR = Request(mem_mb=1000, runtime_min=10)
#: The request of a rule with no benchmark file at all.
UNMEASURED = Request(mem_mb=4000, runtime_min=60)


@dataclass(frozen=True)
class Measurement:
    """A job's measured peak memory (``max_rss``, MB) and wall time (``s``, seconds)."""

    max_rss_mb: float
    seconds: float

    def worst(self, other: Measurement) -> Measurement:
        """The larger memory and the longer time of the two."""
        return Measurement(max(self.max_rss_mb, other.max_rss_mb), max(self.seconds, other.seconds))

    def request(self) -> Request:
        """The request of a job measured so: margins, rounding and :data:`FLOOR` applied."""
        memory = self.max_rss_mb * MEMORY_MARGIN + JOB_OVERHEAD_MB
        memory_mb = math.ceil(round(memory / MEMORY_STEP_MB, 6)) * MEMORY_STEP_MB
        runtime_min = math.ceil(round(self.seconds * RUNTIME_MARGIN / 60, 6))
        return Request(max(memory_mb, FLOOR.mem_mb), max(runtime_min, FLOOR.runtime_min))

    def as_dict(self) -> dict[str, float]:
        return {"max_rss_mb": round(self.max_rss_mb, 2), "s": round(self.seconds, 2)}


class ResourceTableError(ValueError):
    """A benchmark file or the resource table is unreadable; the message names the file."""


def _number(text: str) -> float | None:
    """A benchmark cell as a number; ``None`` for Snakemake's ``NA`` or an empty cell."""
    try:
        return float(text)
    except ValueError:
        return None


def read_benchmark(path: Path) -> Measurement:
    """The peak ``max_rss`` (MB) and longest ``s`` (seconds) over the rows of one
    Snakemake benchmark TSV (several rows where the benchmark repeated the job).

    A memory of ``NA`` (a job too short to sample) counts as 0 MB, so the floor applies.
    """
    with path.open(newline="") as handle:
        rows = list(csv.DictReader(handle, delimiter="\t"))
    if not rows:
        raise ResourceTableError(f"benchmark file {path}: no measurement rows")
    missing = [column for column in ("s", "max_rss") if column not in rows[0]]
    if missing:
        raise ResourceTableError(
            f"benchmark file {path}: no column {', '.join(missing)}; a Snakemake benchmark "
            f"TSV has s, h:m:s, max_rss, ..."
        )
    seconds = [_number(row["s"]) for row in rows]
    if any(value is None for value in seconds):
        raise ResourceTableError(f"benchmark file {path}: column s must be a number of seconds")
    memory = [value for row in rows if (value := _number(row["max_rss"])) is not None]
    return Measurement(max(memory, default=0.0), max(seconds))


def job_key(parts: list[str] | tuple[str, ...]) -> str:
    """The table key of a job: its wildcard values joined by ``/``, shards left out."""
    return "/".join(part for part in parts if not SCATTER_ITEM.fullmatch(part))


def measure_rules(folder: Path) -> dict[str, dict[str, Measurement]]:
    """``rule -> job key -> worst measurement`` over the benchmark files under ``folder``
    (``<rule>/<model>.tsv``, ``<rule>/<model>/<method>.tsv``, ...; shards of one model merge)."""
    if not folder.is_dir():
        raise ResourceTableError(f"benchmark folder {folder} does not exist")
    measured: dict[str, dict[str, Measurement]] = {}
    for path in sorted(folder.glob("*/**/*.tsv")):
        rule, *parts = path.relative_to(folder).with_suffix("").parts
        key = job_key(parts)
        jobs = measured.setdefault(rule, {})
        measurement = read_benchmark(path)
        jobs[key] = jobs[key].worst(measurement) if key in jobs else measurement
    if not measured:
        raise ResourceTableError(f"benchmark folder {folder}: no <rule>/.../*.tsv files")
    return measured


def _distinct(own: Request, rule: Request) -> bool:
    return (
        rule.mem_mb >= DISTINCT_FACTOR * own.mem_mb
        or rule.runtime_min >= DISTINCT_FACTOR * own.runtime_min
    )


def build_table(folder: Path) -> dict[str, Any]:
    """The resource table (as written to YAML) of the benchmark files under ``folder``."""
    rules: dict[str, Any] = {}
    for rule, jobs in sorted(measure_rules(folder).items()):
        worst = functools.reduce(Measurement.worst, jobs.values())
        request = worst.request()
        entry: dict[str, Any] = {"measured": worst.as_dict()}
        entry.update(request.as_dict())
        own = {
            key: {**measurement.as_dict(), **measurement.request().as_dict()}
            for key, measurement in sorted(jobs.items())
            if _distinct(measurement.request(), request)
        }
        if own:
            entry["jobs"] = own
        rules[rule] = entry
    return {
        "unmeasured": UNMEASURED.as_dict(),
        "rules": rules,
    }


def render_table(table: dict[str, Any]) -> str:
    """The table as YAML text, with a header saying what it is and how it is made."""
    header = (
        "# Cluster requests per rule (mem_mb in MB, runtime_min in minutes, for attempt 1;\n"
        "# a retry asks for attempt x as much), from the Snakemake benchmark files of the\n"
        "# default study. Generated, do not edit; the margins are in\n"
        "# workflow/metacirc/cluster_resources.py. Regenerate after a full run with:\n"
        f"#   {COMMAND}\n"
        f"# then replace {FIXTURE} by benchmarks/rules (the tests check against it)\n"
        f"# memory: max_rss x {MEMORY_MARGIN} + {JOB_OVERHEAD_MB} MB, rounded up to "
        f"{MEMORY_STEP_MB} MB, at least {FLOOR.mem_mb} MB\n"
        f"# runtime: s x {RUNTIME_MARGIN}, rounded up to minutes, "
        f"at least {FLOOR.runtime_min} min\n"
        f"# jobs: the jobs (model, model/method) asking for {DISTINCT_FACTOR} x less "
        "than their rule\n"
        "# unmeasured: the request of a rule with no benchmark file\n"
    )
    return header + yaml.safe_dump(table, sort_keys=False, default_flow_style=None, width=100)


#: Rules that are copies of another (``use rule ... as ... with:``, the same script on
#: other files: the independent test set's and the adaptive waves' shards) and ask for what
#: that rule asks for until they are measured themselves.
COPIES = {
    "simulate_test_shard": "simulate_shard",
    "simulate_wave_shard": "simulate_shard",
    "filter_test_design": "filter_physiological",
}


@dataclass(frozen=True)
class ResourceTable:
    """The requests of :func:`build_table`, read back: per rule, per job key, and the
    request of a rule that was never measured."""

    rules: dict[str, Request]
    jobs: dict[str, dict[str, Request]]
    unmeasured: Request

    @classmethod
    def load(cls, path: str | Path) -> ResourceTable:
        """Read a table written by :func:`render_table`; errors name the file and field."""
        path = Path(path)
        if not path.is_file():
            raise ResourceTableError(
                f"resource table {path} does not exist; make it with {COMMAND}"
            )
        document = yaml.safe_load(path.read_text()) or {}

        def request(entry: Any, field: str) -> Request:
            try:
                values = [entry[name] for name in ("mem_mb", "runtime_min")]
            except (KeyError, TypeError):
                values = []
            if len(values) != 2 or not all(isinstance(v, int) and v >= 1 for v in values):
                raise ResourceTableError(
                    f"resource table {path}, field {field}: needs mem_mb and runtime_min, "
                    f"positive integers (MB, minutes); regenerate it with {COMMAND}"
                )
            return Request(*values)

        rules = document.get("rules") or {}
        return cls(
            rules={rule: request(entry, f"rules.{rule}") for rule, entry in rules.items()},
            jobs={
                rule: {
                    key: request(own, f"rules.{rule}.jobs.{key}")
                    for key, own in (entry.get("jobs") or {}).items()
                }
                for rule, entry in rules.items()
            },
            unmeasured=request(document.get("unmeasured"), "unmeasured"),
        )

    def request(self, rule: str, key: str = "") -> Request:
        """The request of the job ``key`` of ``rule``: its own entry, else the rule's, else
        (a rule not measured yet that is a copy of another, :data:`COPIES`) that rule's,
        else :attr:`unmeasured`."""
        if rule not in self.rules and COPIES.get(rule) in self.rules:
            rule = COPIES[rule]
        if rule not in self.rules:
            return self.unmeasured
        return self.jobs[rule].get(key, self.rules[rule])


#: Wall seconds per 0D reference problem of the patient UQ (``uq.reference_problems``) asked
#: for beyond the default study's :data:`MEASURED_REFERENCE_PROBLEMS`, which the table's
#: measurement covers: 0.88 s measured per problem (``benchmarks/bench_uq_reference.py``),
#: twice that as a margin.
REFERENCE_SECONDS = 1.8
#: The reference problems of the default study, whose time the table's request holds.
MEASURED_REFERENCE_PROBLEMS = 64


def reference_extra_minutes(reference_problems: int | str, samples: int) -> int:
    """Minutes a ``patient_uq`` job needs on top of its measured request for the 0D
    reference problems past the default study's 64 (``reference_problems``: a number, or
    ``"all"`` for every one of the ``samples`` problems); 0 up to 64."""
    count = samples if reference_problems == "all" else min(int(reference_problems), samples)
    extra = max(0, count - MEASURED_REFERENCE_PROBLEMS)
    return math.ceil(extra * REFERENCE_SECONDS / 60)


def growing(
    table: ResourceTable, rule: str, resource: str, study_value: int | None = None
) -> Callable[[Mapping[str, str], int], int]:
    """A Snakemake ``resources:`` callable ``(wildcards, attempt) -> amount`` for
    ``resource`` (``mem_mb`` in MB or ``runtime`` in minutes) of ``rule``.

    The amount is the table's request for the job (keyed by its wildcards), or
    ``study_value`` where the study sets one, times ``attempt`` (1 on the first try).
    """
    if resource not in RESOURCE_FIELDS:
        raise ValueError(f"resource {resource!r}: the table sizes {sorted(RESOURCE_FIELDS)}")
    field = RESOURCE_FIELDS[resource]

    def amount(wildcards: Mapping[str, str], attempt: int) -> int:
        if study_value is not None:
            return study_value * attempt
        key = job_key([str(value) for _, value in wildcards.items()])
        return getattr(table.request(rule, key), field) * attempt

    return amount


def main(argv: list[str] | None = None) -> int:
    """Command line: write the table of a benchmark folder to a file or to stdout."""
    parser = argparse.ArgumentParser(
        prog="python -m metacirc.cluster_resources",
        description="Cluster requests per rule from Snakemake benchmark files.",
    )
    parser.add_argument("benchmarks", type=Path, help="the benchmark folder, e.g. benchmarks/rules")
    parser.add_argument("-o", "--output", type=Path, help="the table to write (default: stdout)")
    args = parser.parse_args(argv)
    try:
        text = render_table(build_table(args.benchmarks))
    except ResourceTableError as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    if args.output is None:
        sys.stdout.write(text)
    else:
        with atomic_path(args.output) as tmp:
            tmp.write_text(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
