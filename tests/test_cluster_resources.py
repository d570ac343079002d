"""Cluster requests sized from the benchmark files (metacirc.cluster_resources) and the
rules' resources that read them."""

from __future__ import annotations

import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
import yaml
from metacirc.cluster_resources import (
    COMMAND,
    FIXTURE,
    FLOOR,
    MEASURED_REFERENCE_PROBLEMS,
    REFERENCE_SECONDS,
    UNMEASURED,
    Request,
    ResourceTable,
    ResourceTableError,
    build_table,
    growing,
    main,
    reference_extra_minutes,
    render_table,
)
from snakemake.iocontainers import Wildcards
from workflow_copy import copy_workflow

REPO = Path(__file__).resolve().parents[1]
TABLE = REPO / "workflow" / "resources.yaml"
SNAKEMAKE = str(Path(sys.executable).with_name("snakemake"))

#: The heavy rules of issue 10: simulation shards, metamodel fits, Sobol' on the NN, the
#: inverse batches and the patient UQ.
HEAVY_RULES = {
    "simulate_shard", "fit_surrogates", "sensitivity_analysis", "inverse_problems", "patient_uq",
}  # fmt: skip

HEADER = "s\th:m:s\tmax_rss\tmax_vms\tmax_uss\tmax_pss\tio_in\tio_out\tmean_load\tcpu_time\n"


def _benchmark(folder: Path, name: str, *rows: tuple[object, object]) -> None:
    """A Snakemake benchmark TSV at ``folder/name`` with rows of (s, max_rss)."""
    path = folder / name
    path.parent.mkdir(parents=True, exist_ok=True)
    lines = [f"{s}\t0:00:00\t{rss}\t1.0\t1.0\t1.0\t0.0\t0.0\t50.0\t1.0\n" for s, rss in rows]
    path.write_text(HEADER + "".join(lines))


@pytest.fixture
def benchmarks(tmp_path: Path) -> Path:
    """A small benchmark folder: two shards of one model, two fit methods, a short rule."""
    folder = tmp_path / "benchmarks" / "rules"
    _benchmark(folder, "simulate_shard/liver/1-of-2.tsv", (100.0, 400.0))
    _benchmark(folder, "simulate_shard/liver/2-of-2.tsv", (700.0, 300.0))
    _benchmark(folder, "fit_surrogates/pah/nn.tsv", (290.0, 1800.0), (310.0, 2000.0))
    _benchmark(folder, "fit_surrogates/pah/gp.tsv", (30.0, 200.0))
    _benchmark(folder, "merge_shards/liver.tsv", (0.5, "NA"))
    return folder


def test_table_from_benchmarks_applies_the_stated_margins_and_floor(benchmarks: Path):
    table = build_table(benchmarks)["rules"]
    # shards of one model merge into their worst: 700 s, 400 MB
    assert table["simulate_shard"]["measured"] == {"max_rss_mb": 400.0, "s": 700.0}
    # 400 MB x 1.5 + 500 = 1100 MB; 700 s x 3 = 35 min
    assert (table["simulate_shard"]["mem_mb"], table["simulate_shard"]["runtime_min"]) == (1100, 35)
    # the worse of two benchmark rows: 2000 MB x 1.5 + 500 = 3500; 310 s x 3 = 15.5 -> 16 min
    assert (table["fit_surrogates"]["mem_mb"], table["fit_surrogates"]["runtime_min"]) == (3500, 16)
    # gp asks for much less (1000 MB floor, 10 min floor): an entry of its own; nn has none
    assert table["fit_surrogates"]["jobs"] == {
        "pah/gp": {"max_rss_mb": 200.0, "s": 30.0, "mem_mb": FLOOR.mem_mb, "runtime_min": 10}
    }
    # no memory measured (NA): the floor
    assert (table["merge_shards"]["mem_mb"], table["merge_shards"]["runtime_min"]) == (
        FLOOR.mem_mb,
        FLOOR.runtime_min,
    )


def test_table_regenerates_identically_and_reads_back(benchmarks: Path, tmp_path: Path, capsys):
    first, second = tmp_path / "first.yaml", tmp_path / "second.yaml"
    copy = tmp_path / "copy"
    shutil.copytree(benchmarks, copy)
    assert main([str(benchmarks), "-o", str(first)]) == 0
    assert main([str(copy), "-o", str(second)]) == 0  # same files elsewhere: same table
    assert main([str(benchmarks)]) == 0
    assert first.read_text() == second.read_text() == capsys.readouterr().out
    assert first.read_text() == render_table(build_table(benchmarks))
    table = ResourceTable.load(first)
    assert table.request("fit_surrogates", "pah/nn") == Request(3500, 16)
    assert table.request("fit_surrogates", "pah/gp") == Request(1000, 10)
    assert table.request("simulate_shard", "liver") == Request(1100, 35)


def test_committed_table_is_the_one_its_benchmark_files_give():
    """The committed table against the committed benchmark files it was made from (never
    this checkout's benchmarks/rules: a run of the study here writes this machine's own
    timings there, which no other machine's table equals)."""
    folder = REPO / FIXTURE
    regenerated = render_table(build_table(folder))
    assert TABLE.read_text() == regenerated, (
        f"workflow/resources.yaml is not the table of {FIXTURE}: after a full run, "
        f"{COMMAND} and copy benchmarks/rules to {FIXTURE}"
    )


def test_the_table_is_the_same_whatever_a_run_here_left_in_benchmarks_rules(tmp_path: Path):
    """A checkout where the study ran (a results/, logs/ and benchmarks/rules/ of its own)
    checks the same committed table against the same files."""
    checkout = tmp_path / "checkout"
    shutil.copytree(REPO / "tests", checkout / "tests", ignore=shutil.ignore_patterns(
        "__pycache__", ".pytest_cache"))
    (checkout / "workflow").mkdir()
    shutil.copy(TABLE, checkout / "workflow" / "resources.yaml")
    shutil.copy(REPO / "pyproject.toml", checkout / "pyproject.toml")
    _benchmark(checkout / "benchmarks" / "rules", "simulate_shard/liver/1-of-4.tsv", (1.0, 50.0))
    _benchmark(checkout / "benchmarks" / "rules", "fit_surrogates/pah/nn.tsv", (9999.0, 99.0))
    (checkout / "results" / "liver").mkdir(parents=True)
    (checkout / "results" / "liver" / "dataset.parquet").write_bytes(b"not a dataset")
    result = subprocess.run(
        [sys.executable, "-m", "pytest", "-q", "-n", "0", "-p", "no:cacheprovider",
         "tests/test_cluster_resources.py::test_committed_table_is_the_one_its_benchmark_files_give"],
        cwd=checkout, capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert result.returncode == 0, result.stdout[-3000:] + result.stderr[-3000:]
    assert "1 passed" in result.stdout


def _measured_calls() -> dict[str, list[str]]:
    """``rule -> rules named by its measured(...) calls``, from workflow/rules/*.smk: calls
    in the rule's block, and module-level ``NAME = measured("rule", ...)`` that it calls or
    hands on (e.g. to ``user_shard_request``)."""
    calls: dict[str, list[str]] = {}
    for smk in sorted((REPO / "workflow" / "rules").glob("*.smk")):
        text = smk.read_text()
        named = dict(re.findall(r'^(\w+) = measured\("(\w+)"', text, flags=re.MULTILINE))
        for block in re.split(r"^rule ", text, flags=re.MULTILINE)[1:]:
            rule = block.split(":", 1)[0]
            calls[rule] = re.findall(r'measured\("(\w+)"', block) + [
                named[name] for name in re.findall(r"\b(\w+)\b", block) if name in named
            ]
    return calls


def test_table_covers_every_heavy_rule_and_every_rule_reading_it():
    table = ResourceTable.load(TABLE)
    calls = _measured_calls()
    assert HEAVY_RULES <= set(table.rules), sorted(HEAVY_RULES - set(table.rules))
    for rule in HEAVY_RULES:
        assert calls[rule] == [rule, rule], (rule, calls[rule])  # mem_mb and runtime, its own
    for rule, named in calls.items():
        assert set(named) <= {rule}, (rule, named)
        if named:
            assert rule in table.rules, rule


def test_requests_grow_with_the_attempt(benchmarks: Path, tmp_path: Path):
    path = tmp_path / "table.yaml"
    path.write_text(render_table(build_table(benchmarks)))
    table = ResourceTable.load(path)
    nn = Wildcards(fromdict={"entry": "pah", "method": "nn"})
    shard = Wildcards(fromdict={"entry": "liver", "scatteritem": "2-of-2"})
    memory = growing(table, "fit_surrogates", "mem_mb")
    runtime = growing(table, "simulate_shard", "runtime")
    assert [memory(nn, attempt) for attempt in (1, 2, 3)] == [3500, 7000, 10500]
    assert [runtime(shard, attempt) for attempt in (1, 2, 3)] == [35, 70, 105]
    # a value the study sets replaces the table's, and grows the same way
    study = growing(table, "simulate_shard", "mem_mb", study_value=8000)
    assert [study(shard, attempt) for attempt in (1, 2)] == [8000, 16000]


def test_unmeasured_jobs_and_rules_fall_back_to_stated_requests(benchmarks: Path, tmp_path: Path):
    path = tmp_path / "table.yaml"
    path.write_text(render_table(build_table(benchmarks)))
    table = ResourceTable.load(path)
    # a model that was never measured asks for its rule's largest request
    other = Wildcards(fromdict={"model": "perfusion", "method": "lstm"})
    assert growing(table, "fit_surrogates", "mem_mb")(other, 1) == 3500
    # a rule that was never measured asks for the stated default
    assert table.request("cost_tables") == UNMEASURED
    no_wildcards = Wildcards(fromdict={})
    assert growing(table, "patient_uq", "runtime")(no_wildcards, 2) == 2 * UNMEASURED.runtime_min
    assert yaml.safe_load(path.read_text())["unmeasured"] == UNMEASURED.as_dict()


def test_bad_benchmarks_and_tables_are_named(tmp_path: Path, capsys):
    folder = tmp_path / "rules"
    bad = folder / "simulate_shard" / "liver" / "1-of-2.tsv"
    bad.parent.mkdir(parents=True)
    bad.write_text("seconds\tmax_rss\n1.0\t2.0\n")
    assert main([str(folder), "-o", str(tmp_path / "out.yaml")]) == 2
    error = capsys.readouterr().err
    assert str(bad) in error and "no column s" in error
    assert not (tmp_path / "out.yaml").exists()  # nothing written on an error
    with pytest.raises(ResourceTableError, match="does not exist"):
        build_table(tmp_path / "missing")
    table = tmp_path / "table.yaml"
    table.write_text(yaml.safe_dump({"unmeasured": UNMEASURED.as_dict(),
                                     "rules": {"fit_surrogates": {"mem_mb": "lots"}}}))
    with pytest.raises(ResourceTableError, match=r"field rules\.fit_surrogates: needs mem_mb"):
        ResourceTable.load(table)
    with pytest.raises(ValueError, match="resource 'disk_mb'"):
        growing(ResourceTable.load(TABLE), "simulate_shard", "disk_mb")


def test_local_runs_have_no_resource_limit_and_the_slurm_profile_retries():
    default = yaml.safe_load((REPO / "workflow/profiles/default/config.yaml").read_text())
    slurm = yaml.safe_load((REPO / "workflow/profiles/slurm/config.yaml").read_text())
    # locally, mem_mb and runtime constrain the scheduler only under a `resources:` limit
    assert "resources" not in default and "default-resources" not in default
    assert slurm["retries"] >= 1  # a killed job is resubmitted, with attempt raised


def _dry_run_resources(workdir: Path, *args: str) -> dict[tuple[str, str], dict[str, int]]:
    """``(rule, wildcards) -> {mem_mb, runtime}`` of every job of a SLURM-profile dry run."""
    result = subprocess.run(
        [SNAKEMAKE, "-n", "--workflow-profile", "workflow/profiles/slurm", *args],
        cwd=workdir, capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert result.returncode == 0, result.stdout[-3000:] + result.stderr[-3000:]
    jobs = {}
    for block in re.split(r"^(?:local)?rule ", result.stdout, flags=re.MULTILINE)[1:]:
        rule = block.split(":", 1)[0]
        wildcards = re.search(r"^\s+wildcards: (.*)$", block, re.MULTILINE)
        found = dict(re.findall(r"\b(mem_mb|runtime)=(\d+)", block))
        key = (rule, wildcards.group(1) if wildcards else "")
        jobs[key] = {name: int(value) for name, value in found.items()}
    return jobs


def test_dry_run_shows_the_table_requests_and_a_study_override(tmp_path: Path):
    workdir = copy_workflow(REPO, tmp_path / "study")
    study = yaml.safe_load((REPO / ".test" / "config" / "config.yaml").read_text())
    study["simulation"]["mem_mb"] = 8000  # the study sizes its shards itself
    (workdir / "config" / "config.yaml").write_text(yaml.safe_dump(study))
    table = ResourceTable.load(TABLE)
    jobs = _dry_run_resources(workdir)
    shard = jobs[("simulate_shard", "entry=perfusion, scatteritem=1-of-2")]
    assert shard == {"mem_mb": 8000, "runtime": table.request("simulate_shard").runtime_min}
    for rule in ("sample_design", "filter_physiological", "split_dataset"):
        request = table.request(rule, "perfusion")
        assert jobs[(rule, "entry=perfusion")] == {
            "mem_mb": request.mem_mb,
            "runtime": request.runtime_min,
        }, rule


def test_a_copy_of_a_rule_asks_for_what_that_rule_asks_for_until_measured():
    """The test set's and the waves' shards run the script of simulate_shard on other files
    (``use rule``): before a study measures them, they ask for simulate_shard's request."""
    from metacirc.cluster_resources import COPIES

    table = ResourceTable.load(TABLE)
    for copy, original in COPIES.items():
        assert copy not in table.rules
        assert table.request(copy, "perfusion") == table.request(original, "perfusion")
    assert table.request("no_such_rule") == table.unmeasured


def test_the_patient_uq_asks_for_the_time_of_reference_problems_past_the_measured_ones():
    """The table's request holds the default study's 64 0D reference problems; every
    further one adds its time, so that ``reference_problems: all`` is not killed on SLURM."""
    assert reference_extra_minutes(64, 2048) == 0
    assert reference_extra_minutes(10, 2048) == 0
    assert reference_extra_minutes("all", 64) == 0
    extra = 2048 - MEASURED_REFERENCE_PROBLEMS
    assert reference_extra_minutes("all", 2048) == -(-extra * REFERENCE_SECONDS // 60)
    assert reference_extra_minutes("all", 2048) > 50  # about an hour more, not 10 minutes
    assert reference_extra_minutes(5000, 2048) == reference_extra_minutes("all", 2048)
