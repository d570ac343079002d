"""Remove the lock a killed Snakemake run leaves behind, but only when it is stale.

Snakemake locks its working directory (``.snakemake/locks/`` there) while it runs and removes
the lock when it ends. A run killed with SIGKILL (``kill -9``, the out-of-memory killer, a
lost terminal session) cannot, and the next run stops with "Directory cannot be locked". The
lock is stale only if no Snakemake process is still at work in the directory: neither a
running ``snakemake`` nor a job it started (job scripts run from ``.snakemake/scripts/`` and
outlive a killed Snakemake until they finish). ``make run`` calls this module first, from
the repository root, with the snakemake program and the arguments of the run::

    python -m metacirc.stale_lock .venv/bin/snakemake [ARGS...]
    python -m metacirc.stale_lock .venv/bin/snakemake --cores 4 --directory .test

The directory checked is the run's working directory: the ``--directory`` (``-d``) among the
arguments, relative to the current directory, else the current directory itself. A stale
lock is removed with ``snakemake ARGS... --unlock``, run from the current directory (where the
Snakefile is), so ``--directory``, ``--snakefile`` and ``--configfile`` mean what they mean
to the run. It exits 0 when the directory is not locked or the stale lock was removed, and
1, naming the processes, when Snakemake is still at work there. Processes are read from
``/proc`` (Linux); where there is none, it refuses to guess.
"""

from __future__ import annotations

import os
import subprocess
import sys
from collections.abc import Sequence
from pathlib import Path

LOCKS = Path(".snakemake") / "locks"
JOB_SCRIPTS = "/.snakemake/scripts/"
PROC = Path("/proc")


def is_locked(directory: Path) -> bool:
    """Whether Snakemake's lock files are present in the working ``directory``."""
    locks = directory / LOCKS
    return locks.is_dir() and any(locks.iterdir())


def _command_line(pid: int) -> list[str]:
    raw = (PROC / str(pid) / "cmdline").read_bytes()
    return [arg for arg in raw.decode(errors="replace").split("\0") if arg]


def _parent(pid: int) -> int:
    stat = (PROC / str(pid) / "stat").read_text()
    return int(stat.rsplit(")", 1)[1].split()[1])  # the field after "(command) state"


def _ancestors() -> set[int]:
    """This process and its ancestors (``make``, its shell), which never count as busy."""
    pids, pid = set(), os.getpid()
    while pid > 1 and pid not in pids:
        pids.add(pid)
        try:
            pid = _parent(pid)
        except (OSError, ValueError, IndexError):
            break
    return pids


def runs_snakemake(command_line: list[str]) -> bool:
    """Whether a command line is Snakemake itself or a job script Snakemake started."""
    program = command_line[:3]  # snakemake, python snakemake, python -m snakemake
    return any(Path(arg).name == "snakemake" for arg in program) or any(
        JOB_SCRIPTS in arg for arg in command_line
    )


def snakemake_processes(directory: Path) -> dict[int, str]:
    """Snakemake processes and jobs at work in ``directory``: pid -> command line.

    A process is at work in a directory when that is its current directory (Snakemake
    changes into its ``--directory``). Raises ``OSError`` where ``/proc`` is missing.
    """
    if not PROC.is_dir():
        raise OSError("no /proc on this system: cannot list the running processes")
    directory = directory.resolve()
    skip = _ancestors()
    found = {}
    for entry in PROC.iterdir():
        if not entry.name.isdigit() or int(entry.name) in skip:
            continue
        try:
            if Path(os.readlink(entry / "cwd")) != directory:
                continue
            command_line = _command_line(int(entry.name))
        except OSError:  # gone meanwhile, or another user's process
            continue
        if runs_snakemake(command_line):
            found[int(entry.name)] = " ".join(command_line)
    return found


def working_directory(arguments: Sequence[str], launch: Path) -> Path:
    """The directory a Snakemake run started in ``launch`` with ``arguments`` works (and
    locks) in: its ``--directory``/``-d`` (relative to ``launch``), else ``launch``.

    The arguments are read by Snakemake's own parser, so ``--directory=X``, ``-dX`` and
    abbreviations count; arguments it cannot parse leave ``launch`` (Snakemake itself then
    stops on them).
    """
    from snakemake.cli import get_argument_parser  # only here: it takes a second to import

    try:
        parsed, _ = get_argument_parser().parse_known_args(list(arguments))
    except SystemExit:  # argparse has printed the problem
        return launch.resolve()
    directory = getattr(parsed, "directory", None)
    return (launch / directory).resolve() if directory else launch.resolve()


def _program(snakemake: str) -> str:
    """``snakemake`` as a path that works from any directory (a relative path is taken
    from the current directory; links are kept, so a virtual environment's stays itself)."""
    return os.path.abspath(snakemake) if os.sep in snakemake else snakemake


def unlock_if_stale(
    snakemake: str, arguments: Sequence[str] = (), launch: Path | str = "."
) -> tuple[bool, str | None]:
    """Remove the stale lock of the run ``snakemake ARGUMENTS`` started in ``launch``;
    return whether the run may start, and a message for the user (``None`` when its
    working directory, :func:`working_directory`, was not locked).

    Nothing is removed while a Snakemake process or job is at work there. The lock is
    removed with ``snakemake ARGUMENTS --unlock`` run in ``launch``.
    """
    launch = Path(launch)
    directory = working_directory(arguments, launch)
    if not is_locked(directory):
        return True, None
    unlock_command = " ".join(["snakemake", *arguments, "--unlock"])
    try:
        busy = snakemake_processes(directory)
    except OSError as error:
        return False, (
            f"{directory} is locked, and whether Snakemake still runs there cannot be told "
            f"({error}); if none does, run `{unlock_command}`, then rerun"
        )
    if busy:
        listed = "\n  ".join(f"pid {pid}: {command[:160]}" for pid, command in sorted(busy.items()))
        return False, (
            f"{directory} is locked by a Snakemake run that is still at work there:\n  "
            f"{listed}\nwait for it to end (or stop it), then rerun"
        )
    unlock = subprocess.run([_program(snakemake), *arguments, "--unlock"], cwd=launch,
                            capture_output=True, text=True)
    if unlock.returncode != 0:
        output = (unlock.stdout + unlock.stderr)[-2000:]
        return False, f"`{unlock_command}` failed (run in {launch.resolve()}):\n{output}"
    return True, f"removed the lock that a killed Snakemake run left in {directory}"


def main(argv: list[str]) -> int:
    """``python -m metacirc.stale_lock SNAKEMAKE [ARGS...]``, in the directory the run
    starts in: exit status 0 (the run may start) or 1."""
    if not argv:
        print("usage: python -m metacirc.stale_lock SNAKEMAKE [SNAKEMAKE ARGUMENTS...]",
              file=sys.stderr)
        return 2
    may_run, message = unlock_if_stale(argv[0], argv[1:])
    if message:
        print(message, file=sys.stderr)
    return 0 if may_run else 1


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
