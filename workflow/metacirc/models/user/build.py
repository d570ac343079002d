"""The builds of a user model, each made once per study entry before its first shard: the
program compiled by the block's ``build:`` step (:func:`build_simulator`) and the
simulator's own virtual environment (:func:`build_environment`); the logic of the rules
build_simulator and build_environment (workflow/rules/user_models.smk). :func:`user_paths`
names the entry's folders, for these rules and for the model alike.

This module is light at import (the standard library and :mod:`metacirc.models.user.spec`).
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path
from typing import Any

from metacirc.models.user.spec import (
    COMPILER_PACKAGES,
    STDERR_LINES,
    SimulatorSpec,
    fill_placeholders,
)


def user_paths(entry: str, workdir: str | Path = ".") -> dict[str, Path]:
    """The folders of a user entry: ``build``, ``env`` and ``work`` under
    ``results/<entry>/simulator``."""
    root = Path(workdir) / "results" / entry / "simulator"
    return {"build": root / "build", "env": root / "env", "work": root / "work"}


def environment_python(env_dir: str | Path) -> Path:
    """The interpreter of the virtual environment in ``env_dir``."""
    return Path(env_dir) / "bin" / "python"


def _run_logged(command: list[str], what: str, field: str, log: Any, cwd: str | Path = ".") -> None:
    """Run ``command``; on failure raise a ``RuntimeError`` naming ``field``, the exit code
    and the last lines of its output (all of which go to ``log``)."""
    log.info("%s: %s", what, " ".join(command))
    try:
        result = subprocess.run(command, cwd=cwd, capture_output=True, text=True, check=False)
    except FileNotFoundError:
        raise RuntimeError(
            f"{field}: {what}: the program {command[0]!r} is not on PATH; install it or name "
            f"another"
        ) from None
    for line in (result.stdout + result.stderr).splitlines():
        log.info("  %s", line)
    if result.returncode != 0:
        tail = "\n".join((result.stdout + result.stderr).splitlines()[-STDERR_LINES * 4:])
        raise RuntimeError(
            f"{field}: {what} failed with exit code {result.returncode}: "
            f"{' '.join(command)}\n{tail}"
        )


def build_simulator(spec: SimulatorSpec, build_dir: str | Path, marker: str | Path, log: Any,
                    env_python: str | None = None) -> None:
    """Run the block's ``build.command`` once (``{build}`` is ``build_dir``), then touch
    ``marker``. A missing compiler is an error naming it and the field."""
    if spec.build is None:
        raise ValueError(f"{spec.field}: has no build: step")
    build_dir = Path(build_dir)
    build_dir.mkdir(parents=True, exist_ok=True)
    values = {"build": str(build_dir), "python": env_python or sys.executable,
              "workdir": str(build_dir), "inputs": "", "outputs": ""}
    compiler = spec.build.command[0].format(**values)
    if shutil.which(compiler) is None and not Path(compiler).is_file():
        package = COMPILER_PACKAGES.get(Path(compiler).name)
        hint = f" (Debian: apt-get install {package})" if package else ""
        raise RuntimeError(
            f"{spec.field}.build.command: {compiler!r} is not on PATH; install it{hint} or "
            f"name another"
        )
    _run_logged(fill_placeholders(spec.build.command, values), "build", f"{spec.field}.build",
                log)
    _mark_built(marker)


def _mark_built(marker: str | Path) -> None:
    """Write the rule's marker file under a temporary name, then rename it into place."""
    marker = Path(marker)
    partial = marker.with_name(f".{marker.name}.partial")
    partial.write_text("built\n")
    os.replace(partial, marker)


def build_environment(spec: SimulatorSpec, env_dir: str | Path, marker: str | Path,
                      log: Any) -> None:
    """Create a virtual environment in ``env_dir`` with ``environment.python`` and install
    ``environment.requirements`` into it (``pip install -r``), then touch ``marker``. A
    half-built environment from an earlier failure is removed first."""
    if spec.environment is None:
        raise ValueError(f"{spec.field}: has no environment: block")
    env_dir = Path(env_dir)
    if env_dir.exists():
        shutil.rmtree(env_dir)
    where = f"{spec.field}.environment"
    _run_logged([spec.environment.python, "-m", "venv", str(env_dir)], "create venv", where, log)
    python = str(environment_python(env_dir))
    _run_logged([python, "-m", "pip", "install", "--disable-pip-version-check", "-r",
                 spec.environment.requirements], "pip install", where, log)
    _mark_built(marker)
