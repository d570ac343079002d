"""The routes by which a :class:`~metacirc.models.user.model.UserModel` runs its simulator,
each returning an :class:`Outcome` (outputs, ``status`` and ``reason`` per sample):

- :class:`BatchedRoute`, a batched callable: ``f(inputs DataFrame) -> outputs DataFrame``
  (columns ``sample_id`` and every input in; a column per output column, optional
  ``sample_id``, ``status`` and ``reason`` out), called in this process; if it raises on a
  batch, it is called again one sample at a time so that only the samples that raise fail.
  A :class:`~metacirc.models.base.Model` subclass runs by this route too, its
  ``simulate`` being the callable;
- :class:`PerSampleRoute`, a per-sample callable (``batched: false``): ``f(dict input ->
  float) -> dict output -> float (or list of ``size`` floats for a signal)``, run in this
  process with one thread, else in a pool of worker processes (one per thread, see
  :class:`~metacirc.models.user.worker.SampleWorkers`);
- :class:`CommandRoute`, a program (``command:``), run once per shard or per
  ``chunk_size`` rows in its own scratch folder, reading an input table and writing an
  output table (CSV or Parquet).

Failures are data: a sample the simulator fails on (an exception, a missing row or
column, a value that is not a number, a program that is missing, exits non-zero, times out
or writes nothing readable) gets status ``simulation_error``, ``timeout`` or
``non_finite`` and a reason naming the cause; the other samples keep their results.
Results depend on each sample alone: the same whatever the threads or chunks.
:func:`collect_table` checks a simulator's output table against the samples asked for.
"""

from __future__ import annotations

import logging
import math
import os
import shutil
import signal
import subprocess
import sys
import tempfile
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from metacirc.io import atomic_path
from metacirc.models.base import NON_FINITE, OK, SIMULATION_ERROR, TIMEOUT, ok_status
from metacirc.models.user.spec import STDERR_LINES, SimulatorSpec, fill_placeholders
from metacirc.models.user.worker import SampleWorkers, load_callable
from metacirc.parameters import ParameterSpace

log = logging.getLogger(__name__)

#: Columns of a simulator's output table that are not outputs.
RESERVED = ("sample_id", "status", "reason")


@dataclass
class Outcome:
    """What a route returns for ``n`` samples: each output column's ``(n,)`` values and
    each sample's status and reason (outputs of a sample that is not ``ok`` are NaN)."""

    columns: dict[str, np.ndarray]
    status: np.ndarray
    reason: np.ndarray


def _failed(space: ParameterSpace, n: int, status: str, reason: str) -> Outcome:
    return Outcome(
        {c: np.full(n, np.nan) for c in space.output_columns},
        np.full(n, status, dtype=object),
        np.full(n, reason, dtype=object),
    )


def _concat(space: ParameterSpace, parts: list[Outcome]) -> Outcome:
    return Outcome(
        {c: np.concatenate([p.columns[c] for p in parts]) for c in space.output_columns},
        np.concatenate([p.status for p in parts]),
        np.concatenate([p.reason for p in parts]),
    )


class WarnOnce:
    """Log each distinct warning once per model (extra columns, say), not once per batch."""

    def __init__(self) -> None:
        self.seen: set[str] = set()

    def __call__(self, message: str) -> None:
        if message not in self.seen:
            self.seen.add(message)
            log.warning(message)


def _number_or_reason(value: Any, column: str) -> tuple[float, str | None, str | None]:
    """``(value as float, failing status, reason)`` for one output value."""
    if isinstance(value, (bool, np.bool_)) or isinstance(value, (str, bytes)) or value is None:
        if value is None:
            return np.nan, NON_FINITE, f"output {column} is missing (None)"
        return np.nan, SIMULATION_ERROR, f"output {column} is {value!r}, not a number"
    try:
        number = float(value)
    except (TypeError, ValueError):
        return np.nan, SIMULATION_ERROR, f"output {column} is {value!r}, not a number"
    if not np.isfinite(number):
        return number, NON_FINITE, f"output {column} is {number!r}, not finite"
    return number, None, None


def collect_table(
    space: ParameterSpace, ids: np.ndarray, table: Any, source: str, warn: Callable[[str], None]
) -> Outcome:
    """Match a simulator's output ``table`` to the samples ``ids`` and check it.

    Rows are matched by a ``sample_id`` column, else by the table's index where its labels
    are sample ids of this call, else by order (same row count only). ``source`` names the
    simulator in reasons (``"the callable"``, ``"the program"``).
    """
    n = len(ids)
    if not isinstance(table, pd.DataFrame):
        return _failed(space, n, SIMULATION_ERROR,
                       f"{source} returned a {type(table).__name__}, not a DataFrame")
    outputs = space.output_columns
    missing = [c for c in outputs if c not in table.columns]
    if missing:
        return _failed(space, n, SIMULATION_ERROR,
                       f"{source}'s table has no column {missing[0]!r}"
                       + (f" (nor {missing[1:4]})" if len(missing) > 1 else "")
                       + f"; output columns are {outputs[:6]}")
    extra = [str(c) for c in table.columns if c not in outputs and c not in RESERVED]
    if extra:
        warn(f"{space.name}: {source}'s table has column(s) {extra} that are no outputs of "
             f"{space.source}; ignored")
    position = _match_rows(ids, table, source)
    if isinstance(position, str):
        return _failed(space, n, SIMULATION_ERROR, position)
    status, reason = ok_status(n)
    found = position >= 0
    status[~found] = SIMULATION_ERROR
    reason[~found] = f"{source} returned no row for this sample"
    columns = {c: np.full(n, np.nan) for c in outputs}
    rows = position[found]
    if "status" in table.columns:
        own = table["status"].to_numpy(dtype=object)[rows]
        own_reason = (table["reason"].to_numpy(dtype=object)[rows] if "reason" in table.columns
                      else np.full(rows.size, "", dtype=object))
        targets = np.flatnonzero(found)
        for k, (value, why) in enumerate(zip(own, own_reason, strict=True)):
            if isinstance(value, str) and value not in ("", OK):
                status[targets[k]] = value
                reason[targets[k]] = "" if _missing(why) else str(why)
    for column in outputs:
        raw = table[column].to_numpy()[rows]
        if raw.dtype.kind in "fiu":
            values = raw.astype(float)
            columns[column][found] = values
            bad = ~np.isfinite(values)
            for k in np.flatnonzero(bad):
                i = np.flatnonzero(found)[k]
                if status[i] == OK:
                    status[i] = NON_FINITE
                    reason[i] = f"output {column} is {float(values[k])!r}, not finite"
            continue
        for k, value in zip(np.flatnonzero(found), raw, strict=True):
            number, bad_status, why = _number_or_reason(value, column)
            columns[column][k] = number
            if bad_status is not None and status[k] == OK:
                status[k], reason[k] = bad_status, why
    failed = status != OK
    for column in outputs:
        columns[column][failed] = np.nan
    return Outcome(columns, status, reason)


def _missing(value: Any) -> bool:
    return value is None or (isinstance(value, float) and np.isnan(value))


def _match_rows(ids: np.ndarray, table: pd.DataFrame, source: str) -> np.ndarray | str:
    """Row of ``table`` for each sample (``-1``: none), or a reason why none can be matched."""
    n = len(ids)
    in_order = table["sample_id"].to_numpy() if "sample_id" in table.columns \
        else table.index.to_numpy()
    if len(table) == n and in_order.dtype.kind in "iu" and np.array_equal(in_order, ids):
        return np.arange(n)  # the usual case: every sample, in order
    if "sample_id" in table.columns:
        keys = pd.to_numeric(table["sample_id"], errors="coerce").to_numpy()
        label = "sample_id column"
    elif len(table) and table.index.is_unique and set(table.index).issubset(set(ids.tolist())):
        keys = table.index.to_numpy()
        label = "index"
    elif len(table) == n:
        return np.arange(n)
    else:
        return (f"{source} returned {len(table)} rows for {n} samples and no sample_id "
                f"column to match them by")
    key_list = keys.tolist()
    seen: dict[Any, int] = {}
    repeated = set()
    for row, key in enumerate(key_list):
        if key in seen:
            repeated.add(key)
        seen[key] = row
    if repeated:
        return (f"{source} returned several rows for sample(s) {sorted(repeated)[:5]} "
                f"(by its {label})")
    return np.array([seen.get(k, -1) for k in ids.tolist()], dtype=int)


def _input_table(space: ParameterSpace, ids: np.ndarray, values: dict[str, np.ndarray]
                 ) -> pd.DataFrame:
    table = pd.DataFrame({"sample_id": ids, **{p.name: values[p.name] for p in space.inputs}})
    return table.set_axis(ids)


def _stderr_tail(path: Path, lines: int = STDERR_LINES) -> str:
    try:
        text = path.read_text(errors="replace")
    except OSError:
        return ""
    return " | ".join(line.strip() for line in text.strip().splitlines()[-lines:])


# ------------------------------------------------------------------ routes


class BatchedRoute:
    """A batched callable (or a Model subclass's ``simulate``) in this process."""

    def __init__(self, space: ParameterSpace, function: Callable[[pd.DataFrame], Any],
                 with_ids: bool, source: str, warn: Callable[[str], None]) -> None:
        self.space, self.function, self.with_ids = space, function, with_ids
        self.source, self.warn = source, warn

    def _call(self, ids: np.ndarray, values: dict[str, np.ndarray]) -> Outcome:
        table = _input_table(self.space, ids, values)
        if not self.with_ids:
            table = table.drop(columns="sample_id")
        return collect_table(self.space, ids, self.function(table), self.source, self.warn)

    def run(self, ids: np.ndarray, values: dict[str, np.ndarray]) -> Outcome:
        try:
            return self._call(ids, values)
        except Exception as batch_error:
            if len(ids) == 1:
                return _failed(self.space, 1, SIMULATION_ERROR,
                               f"{type(batch_error).__name__}: {batch_error}")
            log.warning("%s: %s raised %r on a batch of %d samples; retrying one by one",
                        self.space.name, self.source, batch_error, len(ids))
        parts = []
        for k in range(len(ids)):
            one = {name: v[k : k + 1] for name, v in values.items()}
            try:
                parts.append(self._call(ids[k : k + 1], one))
            except Exception as error:
                parts.append(_failed(self.space, 1, SIMULATION_ERROR,
                                     f"{type(error).__name__}: {error}"))
        return _concat(self.space, parts)

    def close(self) -> None:
        """Nothing to stop: the callable runs in this process."""


_PLAIN_NUMBERS = (float, int, np.float64, np.float32, np.int64, np.int32)


class _SampleReader:
    """Turns per-sample results (dicts) into a row of output values, checking each value.

    The per-output lookups are settled once, so that checking a result costs a few
    microseconds (the per-sample route's overhead budget is 1 ms a run)."""

    def __init__(self, space: ParameterSpace, warn: Callable[[str], None]) -> None:
        self.space, self.warn = space, warn
        self.plan = [(o.name, o.size, o.columns) for o in space.outputs]
        self.known = {o.name for o in space.outputs} | set(RESERVED)
        self.width = len(space.output_columns)

    def _extra(self, outputs: dict) -> None:
        extra = sorted(str(k) for k in set(outputs) - self.known)
        self.warn(f"{self.space.name}: the callable returned key(s) {extra} that are no "
                  f"outputs of {self.space.source}; ignored")

    def row(self, outputs: Any) -> tuple[list[float] | None, str, str]:
        """``(values in output-column order, status, reason)``; values ``None`` on failure."""
        if not isinstance(outputs, dict):
            return None, SIMULATION_ERROR, (f"the callable returned a "
                                            f"{type(outputs).__name__}, not a dict of outputs")
        if not self.known.issuperset(outputs):
            self._extra(outputs)
        if "status" in outputs:
            own_status = outputs["status"]
            if isinstance(own_status, str) and own_status not in ("", OK):
                return None, own_status, str(outputs.get("reason", "") or "")
        values: list[float] = []
        for name, size, columns in self.plan:
            try:
                value = outputs[name]
            except KeyError:
                return None, SIMULATION_ERROR, f"the callable returned no output {name!r}"
            if size == 1:
                items = (value,)
            else:
                if isinstance(value, np.ndarray):
                    items = value.ravel().tolist()
                elif isinstance(value, (list, tuple)):
                    items = value
                else:
                    return None, SIMULATION_ERROR, (f"output {name} is {value!r}, not a "
                                                    f"signal of {size} values")
                if len(items) != size:
                    return None, SIMULATION_ERROR, (f"output {name} has {len(items)} values; "
                                                    f"its size is {size}")
            for column, item in zip(columns, items, strict=True):
                if type(item) in _PLAIN_NUMBERS and math.isfinite(item):
                    values.append(float(item))
                    continue
                number, bad_status, why = _number_or_reason(item, column)
                if bad_status is not None:
                    return None, bad_status, why
                values.append(number)
        return values, OK, ""

    def outcome(self, replies: list[tuple[Any, str, Any]]) -> Outcome:
        n = len(replies)
        block = np.full((n, self.width), np.nan)
        status, reason = ok_status(n)
        for k, (_, kind, payload) in enumerate(replies):
            if kind == "error":
                status[k], reason[k] = SIMULATION_ERROR, payload
                continue
            values, status[k], reason[k] = self.row(payload)
            if values is not None:
                block[k] = values
        columns = {c: block[:, j] for j, c in enumerate(self.space.output_columns)}
        return Outcome(columns, status, reason)


class PerSampleRoute:
    """A per-sample callable: in this process (one thread, no environment of its own) or in
    :class:`SampleWorkers`."""

    def __init__(self, space: ParameterSpace, target: str, workdir: Path, threads: int,
                 python: str | None, warn: Callable[[str], None]) -> None:
        self.space, self.target, self.workdir, self.warn = space, target, workdir, warn
        self.in_process = threads <= 1 and python is None
        self.reader = _SampleReader(space, warn)
        self.function = load_callable(target, workdir) if self.in_process else None
        self.workers = None if self.in_process else SampleWorkers(
            target, workdir, max(1, threads), python or sys.executable
        )

    def run(self, ids: np.ndarray, values: dict[str, np.ndarray]) -> Outcome:
        names = [p.name for p in self.space.inputs]
        matrix = np.column_stack([values[name] for name in names]).tolist()
        requests = [(int(i), dict(zip(names, row, strict=True)))
                    for i, row in zip(ids.tolist(), matrix, strict=True)]
        if self.in_process:
            replies = []
            for sample_id, inputs in requests:
                try:
                    replies.append((sample_id, "ok", self.function(inputs)))
                except Exception as error:
                    replies.append((sample_id, "error", f"{type(error).__name__}: {error}"))
        else:
            replies = self.workers.run(requests)
        return self.reader.outcome(replies)

    def close(self) -> None:
        if self.workers is not None:
            self.workers.close()


class CommandRoute:
    """An external program, run once per shard (or per ``chunk_size`` rows) in its own
    scratch folder; ``threads`` calls may run at once."""

    def __init__(self, space: ParameterSpace, spec: SimulatorSpec, entry: str, build_dir: Path,
                 python: str, work_root: Path, workdir: Path, threads: int,
                 warn: Callable[[str], None]) -> None:
        self.space, self.spec, self.entry, self.warn = space, spec, entry, warn
        self.build_dir, self.python = build_dir.resolve(), python
        self.work_root, self.workdir, self.threads = work_root.resolve(), workdir.resolve(), threads

    def _command(self, work: Path, inputs: Path, outputs: Path) -> list[str]:
        values = {"inputs": str(inputs), "outputs": str(outputs), "build": str(self.build_dir),
                  "python": self.python, "workdir": str(work)}
        words = fill_placeholders(self.spec.command, values)
        # the program runs in its scratch folder: a word that names an existing file of the
        # working directory (a script, a data file) is given as an absolute path; the program
        # itself only when it is a path (a bare name such as `python3` is looked up on PATH)
        resolved = []
        for position, (template, word) in enumerate(zip(self.spec.command, words, strict=True)):
            candidate = self.workdir / word
            path_like = "/" in word or position > 0
            if "{" not in template and not Path(word).is_absolute() and path_like \
                    and candidate.exists():
                word = str(candidate)
            resolved.append(word)
        return resolved

    def _environment(self) -> dict[str, str]:
        env = dict(os.environ)
        if self.spec.environment is not None:
            venv = Path(self.python).parent.parent
            env["VIRTUAL_ENV"] = str(venv)
            env["PATH"] = f"{venv / 'bin'}{os.pathsep}{env.get('PATH', '')}"
        return env

    def _write_inputs(self, table: pd.DataFrame, path: Path) -> None:
        with atomic_path(path) as tmp:
            if self.spec.format == "parquet":
                table.to_parquet(tmp, index=False, engine="pyarrow")
            else:
                table.to_csv(tmp, index=False, float_format="%.17g")

    def _read_outputs(self, path: Path) -> pd.DataFrame:
        if self.spec.format == "parquet":
            return pd.read_parquet(path, engine="pyarrow")
        return pd.read_csv(path)

    def _call(self, ids: np.ndarray, values: dict[str, np.ndarray]) -> Outcome:
        n = len(ids)
        # a fresh folder of its own: jobs of one entry (a shard, the inverse check's
        # re-simulation) may run at once on the same sample numbers
        self.work_root.mkdir(parents=True, exist_ok=True)
        work = Path(tempfile.mkdtemp(prefix=f"samples-{ids[0]}-{ids[-1]}-", dir=self.work_root))
        suffix = self.spec.format
        inputs, outputs = work / f"inputs.{suffix}", work / f"outputs.{suffix}"
        self._write_inputs(_input_table(self.space, ids, values), inputs)
        command = self._command(work, inputs, outputs)
        stdout, stderr = work / "stdout.txt", work / "stderr.txt"
        label = f"{self.entry}: samples {ids[0]}..{ids[-1]}"

        def fail(status: str, why: str) -> Outcome:
            tail = _stderr_tail(stderr)
            reason = why + (f"; last stderr lines: {tail}" if tail else "")
            log.error("%s: %s (command %s; kept %s)", label, reason, command, work)
            return _failed(self.space, n, status, reason)

        try:
            with stdout.open("wb") as out, stderr.open("wb") as err:
                process = subprocess.Popen(command, cwd=work, stdout=out, stderr=err,
                                           stdin=subprocess.DEVNULL, env=self._environment(),
                                           start_new_session=True)
        except FileNotFoundError:
            return fail(SIMULATION_ERROR, f"the program {command[0]!r} was not found")
        except PermissionError:
            return fail(SIMULATION_ERROR, f"the program {command[0]!r} is not executable")
        except OSError as error:
            return fail(SIMULATION_ERROR, f"the program {command[0]!r} cannot start: {error}")
        try:
            code = process.wait(timeout=self.spec.timeout_s)
        except subprocess.TimeoutExpired:
            _kill_group(process)
            return fail(TIMEOUT, f"the program did not finish within {self.spec.timeout_s:g} s "
                                 f"(simulator.timeout_s) and was killed")
        if code != 0:
            how = (f"was killed by signal {signal.Signals(-code).name}" if code < 0
                   else f"exited with code {code}")
            return fail(SIMULATION_ERROR, f"the program {how}")
        _kill_group(process)  # children it left behind
        if not outputs.is_file():
            return fail(SIMULATION_ERROR, f"the program exited with code 0 but wrote no "
                                          f"output table ({outputs.name})")
        try:
            table = self._read_outputs(outputs)
        except Exception as error:
            return fail(SIMULATION_ERROR, f"the program's output table {outputs.name} cannot "
                                          f"be read as {suffix}: {type(error).__name__}: {error}")
        outcome = collect_table(self.space, ids, table, "the program", self.warn)
        if (outcome.status == OK).any() or n == 0:
            shutil.rmtree(work, ignore_errors=True)
        else:
            log.error("%s: no sample ok (first reason: %s); kept %s", label, outcome.reason[0],
                      work)
        return outcome

    def run(self, ids: np.ndarray, values: dict[str, np.ndarray]) -> Outcome:
        size = self.spec.chunk_size or len(ids)
        starts = list(range(0, len(ids), size))
        chunks = [(ids[k : k + size], {name: v[k : k + size] for name, v in values.items()})
                  for k in starts]
        if self.threads > 1 and len(chunks) > 1:
            with ThreadPoolExecutor(max_workers=min(self.threads, len(chunks))) as pool:
                parts = list(pool.map(lambda chunk: self._call(*chunk), chunks))
        else:
            parts = [self._call(*chunk) for chunk in chunks]
        return _concat(self.space, parts)

    def close(self) -> None:
        """Nothing to stop: every program has finished when :meth:`run` returns."""


def _kill_group(process: subprocess.Popen) -> None:
    try:
        os.killpg(process.pid, signal.SIGKILL)
    except (ProcessLookupError, PermissionError):
        pass
    process.wait()
