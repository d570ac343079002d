"""The ``simulator:`` block of a user model in a study: its settings, their checks, its builds.

A study entry with a ``simulator:`` block runs a model of the user's own (see
``metacirc.models.user``): a Python callable (``"path/to/file.py:function"`` or
``"package.module:function"``, batched or per sample, or a :class:`~metacirc.models.base.Model`
subclass), or an external program (``command:`` with ``{inputs}``/``{outputs}``
placeholders). :func:`parse_simulator` turns the raw block into a :class:`SimulatorSpec`,
raising :class:`SimulatorSpecError` naming the field and what it allows;
:func:`simulator_problems` adds the checks that look outside the block (the callable
imports, the program and the compiler are on ``PATH``, the requirements file exists) so
that a study that cannot run fails before any job. :func:`build_simulator` and
:func:`build_environment` are the logic of the rules that compile the program once and
build its virtual environment once.

This module is light at import (no numpy, pandas, numba or TensorFlow).
"""

from __future__ import annotations

import importlib
import importlib.util
import os
import shutil
import string
import subprocess
import sys
import zlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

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


def is_path_callable(target: str) -> bool:
    """Whether ``"module:function"``'s module part is a file path (``x/y.py``), not a
    dotted module name."""
    module = target.rpartition(":")[0]
    return module.endswith(".py") or "/" in module or os.sep in module


def load_callable(target: str, workdir: str | Path = ".") -> Any:
    """The object named by ``"path/to/file.py:name"`` (a path relative to ``workdir``) or
    ``"package.module:name"``. The file's folder goes on ``sys.path`` so that it can import
    its neighbours. Raises ``ImportError``/``AttributeError`` saying which part is wrong."""
    module_part, _, name = target.rpartition(":")
    if is_path_callable(target):
        path = (Path(workdir) / module_part).resolve()
        if not path.is_file():
            raise ImportError(f"the file {module_part} does not exist (looked in {path.parent})")
        module_name = f"metacirc_user_{path.stem}_{zlib.crc32(str(path).encode()):08x}"
        module = sys.modules.get(module_name)
        if module is None:
            if str(path.parent) not in sys.path:
                sys.path.insert(0, str(path.parent))
            spec = importlib.util.spec_from_file_location(module_name, path)
            if spec is None or spec.loader is None:
                raise ImportError(f"cannot load {module_part} as a Python module")
            module = importlib.util.module_from_spec(spec)
            sys.modules[module_name] = module
            try:
                spec.loader.exec_module(module)
            except BaseException:
                del sys.modules[module_name]
                raise
    else:
        module = importlib.import_module(module_part)
    try:
        return getattr(module, name)
    except AttributeError:
        public = sorted(n for n in vars(module) if not n.startswith("_"))
        raise AttributeError(
            f"{module_part} has no {name!r}; it defines {public[:20]}"
        ) from None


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


# ------------------------------------------------------------------------ builds


def fill_placeholders(words: tuple[str, ...] | list[str], values: dict[str, str]) -> list[str]:
    """``words`` with every ``{name}`` replaced by ``values[name]``."""
    return [word.format(**values) for word in words]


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


# ------------------------------------------------------------------ what the rules need
# (workflow/rules/user_models.smk and simulate.smk; ``config`` is the validated study)


def simulator_block(config: dict[str, Any], entry: str) -> dict[str, Any]:
    """The raw ``simulator:`` block of study entry ``entry`` (``{}`` for a built-in model)."""
    return (config["models"].get(entry) or {}).get("simulator") or {}


def entry_folder(entry: str) -> str:
    """The folder of a user entry's build, environment and scratch calls."""
    return f"results/{entry}/simulator"


def shard_needs(config: dict[str, Any], entry: str) -> list[str]:
    """What a simulation shard of ``entry`` needs first: the markers of its build and of
    its environment where its block has them (nothing for a built-in model)."""
    block = simulator_block(config, entry)
    needs = []
    if block.get("build"):
        needs.append(f"{entry_folder(entry)}/build/.built")
    if block.get("environment"):
        needs.append(f"{entry_folder(entry)}/env/.built")
    return needs


def build_needs(config: dict[str, Any], entry: str, space_file: str) -> list[str]:
    """Inputs of the entry's build: its sources, its space file, and its environment (a
    build command may run ``{python}``)."""
    block = simulator_block(config, entry)
    needs = [*(block.get("build") or {}).get("sources", []), space_file]
    if block.get("environment"):
        needs.append(f"{entry_folder(entry)}/env/.built")
    return needs


def environment_needs(config: dict[str, Any], entry: str) -> list[str]:
    """Input of the entry's environment: its requirements file."""
    return [(simulator_block(config, entry).get("environment") or {})["requirements"]]


def rule_block(config: dict[str, Any], entry: str) -> dict[str, Any]:
    """Rule params of the build rules: the entry's key and its raw block."""
    return {"entry": entry, "simulator": simulator_block(config, entry)}


def shard_threads(config: dict[str, Any], entry: str) -> int:
    """Threads of a simulation shard: the entry's ``simulator.threads``, else
    ``simulation.threads``."""
    return simulator_block(config, entry).get("threads") or config["simulation"]["threads"]


def shard_request(config: dict[str, Any], entry: str, key: str, attempt: int = 1) -> int | None:
    """The entry's own ``simulator.mem_mb`` (MB) or ``simulator.runtime_min`` (minutes) for
    its shards times ``attempt`` (a retry asks for more), or ``None`` where it gives none."""
    own = simulator_block(config, entry).get(key)
    return None if own is None else own * attempt


# ------------------------------------------------------------------ per-sample worker
# A worker of the per-sample route runs this file as a script (``python simulator.py
# TARGET WORKDIR``), so that it needs nothing but the standard library and the user's own
# module: it may run in the entry's own virtual environment. It answers pickled requests
# (a list of ``(sample_id, inputs dict)``) on stdin with pickled replies (a list of
# ``(sample_id, "ok", outputs dict)`` or ``(sample_id, "error", message)``) on stdout; what
# the callable prints goes to stderr (the rule log).


def _worker_main(target: str, workdir: str) -> int:
    import pickle

    channel_in = os.fdopen(os.dup(0), "rb")
    channel_out = os.fdopen(os.dup(1), "wb")
    os.dup2(2, 1)  # the callable's prints go to the log, not into the channel
    sys.stdout = sys.stderr
    try:
        function = load_callable(target, workdir)
    except BaseException as error:  # the user's module failed to import
        pickle.dump(("import_error", f"{type(error).__name__}: {error}"), channel_out)
        channel_out.flush()
        return 1
    pickle.dump(("ready", os.getpid()), channel_out)
    channel_out.flush()
    while True:
        try:
            request = pickle.load(channel_in)
        except EOFError:
            return 0
        replies = []
        for sample_id, inputs in request:
            try:
                outputs = function(inputs)
                pickle.dumps(outputs)  # an unpicklable result fails this sample only
                replies.append((sample_id, "ok", outputs))
            except Exception as error:
                replies.append((sample_id, "error", f"{type(error).__name__}: {error}"))
        pickle.dump(replies, channel_out, protocol=pickle.HIGHEST_PROTOCOL)
        channel_out.flush()


if __name__ == "__main__":  # run by runpy (python -c ... simulator.py TARGET WORKDIR)
    sys.exit(_worker_main(sys.argv[-2], sys.argv[-1]))
