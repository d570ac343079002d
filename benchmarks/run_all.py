"""Run every benchmark (`benchmarks/bench_*.py`); each writes benchmarks/results/<name>.json.

Usage: ``python benchmarks/run_all.py [name ...]`` (names without ``bench_``; default: all).
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
#: exit status of a benchmark that needs what is not here (a finished study)
SKIPPED = 77


def main(names: list[str]) -> int:
    scripts = sorted(HERE.glob("bench_*.py"))
    if names:
        scripts = [s for s in scripts if s.stem.removeprefix("bench_") in names]
    failed, skipped = [], []
    for script in scripts:
        print(f"== {script.name}", flush=True)
        status = subprocess.run([sys.executable, str(script)], check=False).returncode
        if status == SKIPPED:  # e.g. bench_posterior before any study has run
            skipped.append(script.name)
        elif status != 0:
            failed.append(script.name)
    if skipped:
        print(f"skipped (see their messages): {skipped}", file=sys.stderr)
    if failed:
        print(f"failed: {failed}", file=sys.stderr)
    return 1 if failed else 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
