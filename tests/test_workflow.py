"""The Snakemake workflow itself: dry run and lint on the default config, and a tiny real run."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

SNAKEMAKE = str(Path(sys.executable).with_name("snakemake"))


def _copy_workflow(repo: Path, target: Path) -> Path:
    target.mkdir(parents=True, exist_ok=True)
    for part in ("Snakefile", "config", "workflow", "envs"):
        source = repo / part
        if source.is_dir():
            shutil.copytree(source, target / part, ignore=shutil.ignore_patterns("__pycache__"))
        else:
            shutil.copy(source, target / part)
    return target


def _run(args: list[str], cwd: Path) -> subprocess.CompletedProcess:
    result = subprocess.run(
        [SNAKEMAKE, *args], cwd=cwd, capture_output=True, text=True, timeout=1800
    )
    assert result.returncode == 0, result.stdout[-4000:] + result.stderr[-4000:]
    return result


def test_dry_run_of_the_default_study_is_clean(repo):
    result = _run(["-n", "--quiet", "rules"], repo)
    assert "simulate_shard" in result.stdout + result.stderr


def test_lint_is_clean(repo):
    result = subprocess.run(
        [SNAKEMAKE, "--lint"], cwd=repo, capture_output=True, text=True, timeout=300
    )
    assert result.returncode == 0, result.stdout + result.stderr
    assert "Congratulations" in result.stdout + result.stderr


def test_bad_config_fails_before_any_job(repo, tmp_path):
    workdir = _copy_workflow(repo, tmp_path)
    (workdir / "config" / "config.yaml").write_text("models: {perfusion: {base_samples: 100}}\n")
    result = subprocess.run(
        [SNAKEMAKE, "-n"], cwd=workdir, capture_output=True, text=True, timeout=300
    )
    assert result.returncode != 0
    assert "base_samples" in result.stdout + result.stderr
    assert not (workdir / "results").exists()


@pytest.mark.slow
def test_tiny_study_runs_end_to_end_and_shard_count_does_not_change_the_data(repo, tmp_path):
    tiny = {
        "seed": 3,
        "models": {"perfusion": {"base_samples": 16, "second_order": False}},
        "simulation": {"shards": 2, "batch_size": 50},
        "split": {"training_sizes": [20, 50]},
        "morris": {"enabled": False},
    }
    datasets = []
    for name, extra in (("two_shards", []), ("three_shards", ["--set-scatter", "simulate=3"])):
        workdir = _copy_workflow(repo, tmp_path / name)
        (workdir / "config" / "config.yaml").write_text(yaml.safe_dump(tiny))
        _run(["--cores", "2", *extra], workdir)
        results = workdir / "results" / "perfusion"
        for path in (
            "design.json",
            "simulations.parquet",
            "filter/removed.csv",
            "filter/removed.png",
            "split/split.parquet",
            "split/train.parquet",
            "split/test.parquet",
            "split/training_sizes.json",
        ):
            assert (results / path).stat().st_size > 0, path
        assert (workdir / "logs" / "simulate_shard" / "perfusion").is_dir()
        datasets.append((results / "dataset.parquet").read_bytes())
    shard_dir = tmp_path / "three_shards/results/perfusion/shards"
    shards = sorted(p.name for p in shard_dir.glob("*-of-*.parquet") if ".design" not in p.name)
    assert shards == ["1-of-3.parquet", "2-of-3.parquet", "3-of-3.parquet"]
    assert datasets[0] == datasets[1]
