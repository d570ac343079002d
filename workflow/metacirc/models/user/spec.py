"""The ``simulator:`` block of a user model in a study: its settings and their checks.

:func:`parse_simulator` turns the raw block into a :class:`SimulatorSpec`, raising
:class:`SimulatorSpecError` naming the field and what it allows; :func:`simulator_problems`
adds the checks that look outside the block (the callable imports, the program and the
compiler are on ``PATH``, the requirements file exists) so that a study that cannot run
fails before any job; :func:`simulator_warnings` names what is allowed but likely a
mistake. The placeholders of a ``command`` are listed in :data:`PLACEHOLDERS` and filled
by :func:`fill_placeholders`.

This module is light at import (the standard library and
:mod:`metacirc.models.user.worker`; no numpy, pandas, numba or TensorFlow).
"""

from __future__ import annotations

import shutil
import string
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from metacirc.models.user.worker import is_path_callable, load_callable

#: The table formats of the command route.
FORMATS = ("csv", "parquet")
#: Placeholders a ``command`` (and ``build.command``) may use.
PLACEHOLDERS = ("inputs", "outputs", "build", "python", "workdir")
#: Keys of the ``simulator:`` block.
KEYS = ("callable", "batched", "command", "format", "timeout_s", "chunk_size", "build",
        "environment", "threads", "mem_mb", "runtime_min")
BUILD_KEYS = ("command", "sources")
ENVIRONMENT_KEYS = ("requirements", "python")
#: How many trailing lines of a program's stderr a failure's reason quotes.
STDERR_LINES = 5

#: Debian packages of the usual compilers, for the message when one is missing.
COMPILER_PACKAGES = {
    "cc": "gcc", "gcc": "gcc", "c++": "g++", "g++": "g++", "clang": "clang",
    "gfortran": "gfortran", "make": "make", "cmake": "cmake",
}  # fmt: skip


class SimulatorSpecError(ValueError):
    """A ``simulator:`` block breaks its rules; the message names the field."""


@dataclass(frozen=True)
class BuildSpec:
    """How to compile the program once: ``command`` (placeholders allowed) and the files
    whose change rebuilds it."""

    command: tuple[str, ...]
    sources: tuple[str, ...] = ()


@dataclass(frozen=True)
class EnvironmentSpec:
    """The program's own virtual environment: a pip requirements (or lock) file and the
    interpreter that creates the environment."""

    requirements: str
    python: str = "python3"


@dataclass(frozen=True)
class SimulatorSpec:
    """A parsed ``simulator:`` block.

    Exactly one of ``callable`` and ``command`` is set. ``timeout_s`` (seconds) bounds one
    program call, ``chunk_size`` the rows per call (0: the whole shard in one call).
    ``threads``, ``mem_mb`` (MB) and ``runtime_min`` (minutes), when given, are the
    requests of the entry's simulation shards.
    """

    callable: str | None = None
    batched: bool = True
    command: tuple[str, ...] | None = None
    format: str = "csv"
    timeout_s: float = 600.0
    chunk_size: int = 0
    build: BuildSpec | None = None
    environment: EnvironmentSpec | None = None
    threads: int | None = None
    mem_mb: int | None = None
    runtime_min: int | None = None
    field: str = field(default="simulator", compare=False)

    @property
    def kind(self) -> str:
        """``"callable"`` or ``"command"``."""
        return "callable" if self.callable is not None else "command"


def _int(raw: dict, key: str, where: str, minimum: int) -> int | None:
    value = raw.get(key)
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
        raise SimulatorSpecError(
            f"{where}.{key}: {value!r} is not allowed; give an integer >= {minimum}"
        )
    return value


def _strings(value: Any, where: str, non_empty: bool = True) -> tuple[str, ...]:
    if isinstance(value, str) or not isinstance(value, (list, tuple)):
        raise SimulatorSpecError(
            f"{where}: {value!r} is not allowed; give a list of strings, "
            f"e.g. [\"./model\", \"{{inputs}}\", \"{{outputs}}\"]"
        )
    if non_empty and not value:
        raise SimulatorSpecError(f"{where}: the list is empty; give the program and its arguments")
    for k, item in enumerate(value):
        if not isinstance(item, str) or (k == 0 and not item.strip()):
            raise SimulatorSpecError(f"{where}[{k}]: {item!r} is not allowed; give a string")
        _check_placeholders(item, f"{where}[{k}]")
    return tuple(value)


def _check_placeholders(text: str, where: str) -> None:
    try:
        names = [name for _, name, _, _ in string.Formatter().parse(text) if name]
    except ValueError as error:
        raise SimulatorSpecError(f"{where}: {text!r} is not a valid template ({error}); "
                                 f"write a literal brace as {{{{ or }}}}") from None
    unknown = sorted(set(names) - set(PLACEHOLDERS))
    if unknown:
        raise SimulatorSpecError(
            f"{where}: unknown placeholder(s) {['{' + n + '}' for n in unknown]} in {text!r}; "
            f"allowed are {['{' + n + '}' for n in PLACEHOLDERS]}"
        )


def _unknown_keys(raw: dict, allowed: tuple[str, ...], where: str) -> None:
    extra = sorted(set(raw) - set(allowed))
    if extra:
        raise SimulatorSpecError(
            f"{where}: unknown field(s) {extra}; allowed fields are {sorted(allowed)}"
        )


def parse_simulator(raw: dict, field: str = "simulator") -> SimulatorSpec:
    """Parse a raw ``simulator:`` block; ``field`` names it in errors
    (``"config field models.windkessel.simulator"``)."""
    if not isinstance(raw, dict):
        raise SimulatorSpecError(f"{field}: must be a mapping, got {raw!r}")
    _unknown_keys(raw, KEYS, field)
    has_callable, has_command = raw.get("callable") is not None, raw.get("command") is not None
    if has_callable == has_command:
        raise SimulatorSpecError(
            f"{field}: give exactly one of 'callable' (\"file.py:function\" or "
            f"\"package.module:function\") and 'command' (a list of strings)"
            + ("; both are given" if has_callable else "; neither is given")
        )
    callable_ = raw.get("callable")
    if has_callable:
        module, sep, name = str(callable_).rpartition(":")
        if not isinstance(callable_, str) or not sep or not module or not name.isidentifier():
            raise SimulatorSpecError(
                f"{field}.callable: {callable_!r} is not allowed; give "
                f"\"path/to/file.py:function\" or \"package.module:function\""
            )
    batched = raw.get("batched", True)
    if not isinstance(batched, bool):
        raise SimulatorSpecError(f"{field}.batched: {batched!r} is not allowed; give true or false")
    if "batched" in raw and has_command:
        raise SimulatorSpecError(f"{field}.batched: applies to a callable only, not to a command")
    command = _strings(raw["command"], f"{field}.command") if has_command else None
    fmt = raw.get("format", "csv")
    if fmt not in FORMATS:
        raise SimulatorSpecError(
            f"{field}.format: {fmt!r} is not allowed; allowed are {', '.join(FORMATS)}"
        )
    timeout = raw.get("timeout_s", 600)
    if isinstance(timeout, bool) or not isinstance(timeout, (int, float)) or not timeout > 0:
        raise SimulatorSpecError(
            f"{field}.timeout_s: {timeout!r} is not allowed; give a number of seconds > 0"
        )
    chunk_size = _int(raw, "chunk_size", field, 0) or 0
    for key in ("format", "timeout_s", "chunk_size"):
        if key in raw and has_callable:
            raise SimulatorSpecError(f"{field}.{key}: applies to a command only, not to a callable")
    build = None
    if raw.get("build") is not None:
        where = f"{field}.build"
        block = raw["build"]
        if not isinstance(block, dict):
            raise SimulatorSpecError(f"{where}: must be a mapping with command and sources")
        _unknown_keys(block, BUILD_KEYS, where)
        if block.get("command") is None:
            raise SimulatorSpecError(f"{where}.command: missing; give the build command as a list")
        build = BuildSpec(
            _strings(block["command"], f"{where}.command"),
            _strings(block.get("sources") or [], f"{where}.sources", non_empty=False),
        )
    environment = None
    if raw.get("environment") is not None:
        where = f"{field}.environment"
        block = raw["environment"]
        if not isinstance(block, dict):
            raise SimulatorSpecError(f"{where}: must be a mapping with requirements (and python)")
        _unknown_keys(block, ENVIRONMENT_KEYS, where)
        requirements = block.get("requirements")
        if not isinstance(requirements, str) or not requirements.strip():
            raise SimulatorSpecError(
                f"{where}.requirements: {requirements!r} is not allowed; give the path of a "
                f"pip requirements or lock file"
            )
        python = block.get("python", "python3")
        if not isinstance(python, str) or not python.strip():
            raise SimulatorSpecError(f"{where}.python: {python!r} is not allowed; give a command")
        environment = EnvironmentSpec(requirements, python)
        if has_callable and batched:
            raise SimulatorSpecError(
                f"{where}: a batched callable runs inside the workflow's own Python and cannot "
                f"have an environment of its own; set batched: false (each sample runs in a "
                f"worker of that environment) or run it through a command with {{python}}"
            )
    return SimulatorSpec(
        callable=callable_,
        batched=batched,
        command=command,
        format=fmt,
        timeout_s=float(timeout),
        chunk_size=chunk_size,
        build=build,
        environment=environment,
        threads=_int(raw, "threads", field, 1),
        mem_mb=_int(raw, "mem_mb", field, 1),
        runtime_min=_int(raw, "runtime_min", field, 1),
        field=field,
    )


def _on_path_or_file(program: str, workdir: Path) -> bool:
    if "/" in program:
        return (workdir / program).is_file() or Path(program).is_file()
    return shutil.which(program) is not None


def simulator_problems(
    raw: dict, field: str = "simulator", space: Any = None, workdir: str | Path = "."
) -> list[str]:
    """Every problem of a ``simulator:`` block found without running it, each naming its
    field: the block's own rules, a callable that does not import or is not callable, a
    program or compiler not on ``PATH``, a missing requirements or source file. ``space``
    (a :class:`~metacirc.parameters.ParameterSpace`, optional) is the entry's space."""
    try:
        spec = parse_simulator(raw, field)
    except SimulatorSpecError as error:
        return [str(error)]
    workdir = Path(workdir)
    problems = []
    if spec.callable is not None:
        module_part = spec.callable.rpartition(":")[0]
        if spec.environment is not None:
            # its module imports in the environment only: check the file, not the import
            if is_path_callable(spec.callable) and not (workdir / module_part).is_file():
                problems.append(f"{field}.callable: the file {module_part} does not exist")
        else:
            try:
                target = load_callable(spec.callable, workdir)
            except Exception as error:  # any import-time failure of the user's module
                problems.append(
                    f"{field}.callable: {spec.callable!r} cannot be loaded: "
                    f"{type(error).__name__}: {error}"
                )
            else:
                problems += _callable_problems(target, spec, field, space)
    if spec.command is not None:
        program = spec.command[0]
        if "{build}" in program:
            if spec.build is None:
                problems.append(
                    f"{field}.command[0]: {program!r} uses {{build}} but the block has no "
                    f"build: step that would make it"
                )
        elif "{python}" not in program and "{workdir}" not in program:
            if not _on_path_or_file(program, workdir):
                problems.append(
                    f"{field}.command[0]: the program {program!r} is neither on PATH nor a file "
                    f"(paths are relative to the working directory {workdir.resolve()})"
                )
    if spec.build is not None:
        compiler = spec.build.command[0]
        if "{" not in compiler and not _on_path_or_file(compiler, workdir):
            package = COMPILER_PACKAGES.get(Path(compiler).name)
            hint = f"install it (Debian: apt-get install {package}) or name another" if package \
                else "install it or name another"
            what = "the C compiler" if Path(compiler).name in ("cc", "gcc", "clang") \
                else "the build program"
            problems.append(f"{field}.build.command: {what} {compiler!r} is not on PATH; {hint}")
        for k, source in enumerate(spec.build.sources):
            if not (workdir / source).is_file():
                problems.append(f"{field}.build.sources[{k}]: the file {source} does not exist")
    if spec.environment is not None:
        requirements = spec.environment.requirements
        if not (workdir / requirements).is_file():
            problems.append(
                f"{field}.environment.requirements: the file {requirements} does not exist"
            )
        if shutil.which(spec.environment.python) is None and not Path(
            spec.environment.python
        ).is_file():
            problems.append(
                f"{field}.environment.python: the interpreter {spec.environment.python!r} is "
                f"not on PATH"
            )
    return problems


def simulator_warnings(raw: dict, field: str = "simulator") -> list[str]:
    """What in a valid ``simulator:`` block is allowed but likely a mistake, each naming its
    field: a ``command`` that names neither ``{inputs}`` nor ``{outputs}`` (the program then
    has to find ``inputs.<format>`` in its working folder and write ``outputs.<format>``
    there; if it does not, every sample fails at run time)."""
    try:
        spec = parse_simulator(raw, field)
    except SimulatorSpecError:
        return []  # reported by simulator_problems
    if spec.command is None:
        return []
    text = " ".join(spec.command)
    missing = [name for name in ("inputs", "outputs") if "{" + name + "}" not in text]
    if not missing:
        return []
    names = " and ".join("{" + name + "}" for name in missing)
    files = " and ".join(f"{name}.{spec.format}" for name in missing)
    return [f"{field}.command: {list(spec.command)} does not name {names}; the program must "
            f"then use {files} in its working folder (its current directory), or every "
            f"sample fails at run time"]


def _callable_problems(target: Any, spec: SimulatorSpec, field: str, space: Any) -> list[str]:
    if isinstance(target, type):
        from metacirc.models.base import Model  # numpy and pandas, no numba

        if not issubclass(target, Model):
            return [f"{field}.callable: {spec.callable!r} is a class but not a subclass of "
                    f"metacirc.models.base.Model; give a function or a Model subclass"]
        own_name = getattr(target, "name", None)
        if space is not None and own_name is not None and own_name != space.name:
            return [f"{field}.callable: the Model subclass is named {own_name!r} but the "
                    f"parameter-space file is for {space.name!r}"]
        return []
    if not callable(target):
        return [f"{field}.callable: {spec.callable!r} is a {type(target).__name__}, not a "
                f"function"]
    return []


def fill_placeholders(words: tuple[str, ...] | list[str], values: dict[str, str]) -> list[str]:
    """``words`` with every ``{name}`` replaced by ``values[name]``."""
    return [word.format(**values) for word in words]
