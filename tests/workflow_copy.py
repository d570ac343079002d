"""Copy the workflow into a scratch folder, so a test runs Snakemake on a study of its own;
and small helpers of the tests that start and kill such runs."""

from __future__ import annotations

import os
import shutil
import time
from pathlib import Path

PARTS = ("Snakefile", "config", "workflow", "envs", "profiles")


def copy_workflow(repo: Path, target: Path) -> Path:
    """Copy the Snakefile, config, workflow, envs and profiles of ``repo`` into ``target``.

    A link (``profiles`` -> ``workflow/profiles``) is copied as the same link, so that a
    copy, like a checkout, loads the default profile by itself.
    """
    target.mkdir(parents=True, exist_ok=True)
    for part in PARTS:
        source = repo / part
        if source.is_symlink():
            (target / part).symlink_to(os.readlink(source))
        elif source.is_dir():
            shutil.copytree(source, target / part, ignore=shutil.ignore_patterns("__pycache__"))
        else:
            shutil.copy(source, target / part)
    return target


def wait_for(condition, timeout: float, what: str) -> None:
    """Poll ``condition()`` every 50 ms until it holds; fail after ``timeout`` seconds."""
    deadline = time.monotonic() + timeout
    while not condition():
        assert time.monotonic() < deadline, f"timed out waiting for {what}"
        time.sleep(0.05)


def session_alive(session: int) -> bool:
    """Whether any process of the process group (session) ``session`` still runs."""
    try:
        os.killpg(session, 0)
    except ProcessLookupError:
        return False
    return True
