"""The worker processes of a per-sample callable (``batched: false``): both sides of their
protocol, in one file.

A worker is a fresh interpreter that runs this file as a script, in the study's folder
``WORKDIR``::

    PYTHON -c "import runpy, sys; runpy.run_path(sys.argv[1], run_name='__main__')" \\
        .../metacirc/models/user/worker.py TARGET WORKDIR

``PYTHON`` is the workflow's interpreter or that of the entry's own virtual environment,
which has no metacirc, numpy or pandas: this file needs nothing but the standard library
and the user's own module. ``TARGET`` is the block's ``callable``
(``"path/to/file.py:function"``, relative to ``WORKDIR``, or ``"package.module:function"``).
The parent (:class:`SampleWorkers`, one :class:`_Worker` per process) and the child
(:func:`_worker_main`) exchange pickles over the child's stdin and stdout, in this order:

1. child to parent, once: ``("ready", pid)`` when the callable has loaded, or
   ``("import_error", "Type: message")``, after which the child exits with code 1;
2. parent to child: a request, a list of at most :data:`MAX_CHUNK` samples
   ``(sample_id, inputs)``, ``inputs`` a dict of input name to float;
3. child to parent: the replies, a list in the request's order of
   ``(sample_id, "ok", outputs)`` (``outputs`` the callable's dict) or
   ``(sample_id, "error", "Type: message")`` (the callable raised, or its result does not
   pickle: that sample fails, the others of the request do not);
4. 2 and 3 repeat until the parent closes the child's stdin; the child then exits with 0.

What the callable prints goes to the child's stderr (the rule log), never into the
channel. A child that dies on a request (the parent reads no reply) fails only that
request's samples: the parent tries them again one by one on new workers.
"""

from __future__ import annotations

import importlib
import importlib.util
import logging
import os
import pickle
import signal
import subprocess
import sys
import threading
import weakref
import zlib
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

log = logging.getLogger(__name__)

#: This file: the script every worker runs.
WORKER_SCRIPT = Path(__file__)
#: Samples per request to a worker: small enough to spread the load, big enough that the
#: round trip costs little per sample.
MAX_CHUNK = 64


# ------------------------------------------------------- the callable (both sides)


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


# ------------------------------------------------------------------ the child


def _worker_main(target: str, workdir: str) -> int:
    """The child: load ``target`` from ``workdir``, then answer requests on stdin until
    it closes (see the protocol above); returns the exit code."""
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


# ------------------------------------------------------------------ the parent


class _Worker:
    """One worker process of :class:`SampleWorkers` and its pipes."""

    def __init__(self, python: str, target: str, workdir: Path) -> None:
        bootstrap = "import runpy, sys; runpy.run_path(sys.argv[1], run_name='__main__')"
        env = dict(os.environ)
        # one thread per worker: the workers are the parallelism
        for variable in ("OMP_NUM_THREADS", "NUMBA_NUM_THREADS", "OPENBLAS_NUM_THREADS",
                         "MKL_NUM_THREADS"):
            env.setdefault(variable, "1")
        self.process = subprocess.Popen(
            [python, "-c", bootstrap, str(WORKER_SCRIPT), target, str(workdir)],
            stdin=subprocess.PIPE, stdout=subprocess.PIPE, cwd=workdir, env=env,
        )
        self.error: str | None = None
        try:
            kind, payload = pickle.load(self.process.stdout)
        except (EOFError, pickle.UnpicklingError):
            self.process.wait()
            kind, payload = "import_error", (f"the worker ({python}) exited with code "
                                             f"{self.process.returncode} before it was ready")
        if kind != "ready":
            self.error = f"the callable {target!r} cannot be loaded in a worker: {payload}"

    def ask(self, request: list) -> list | None:
        """The replies to ``request``, or ``None`` when the worker died on it."""
        try:
            pickle.dump(request, self.process.stdin, protocol=pickle.HIGHEST_PROTOCOL)
            self.process.stdin.flush()
            return pickle.load(self.process.stdout)
        except (EOFError, BrokenPipeError, pickle.UnpicklingError, OSError):
            return None

    def died(self) -> str:
        """How the dead worker ended (its signal or exit code), once it has exited."""
        code = self.process.wait()
        if code < 0:
            return f"killed by signal {signal.Signals(-code).name}"
        return f"exit code {code}"

    def close(self) -> None:
        """End the worker: close its stdin (it exits with 0), kill it after 10 s."""
        if self.process.poll() is None:
            try:
                self.process.stdin.close()
                self.process.wait(timeout=10)
            except (OSError, subprocess.TimeoutExpired):
                self.process.kill()
                self.process.wait()


class SampleWorkers:
    """A pool of worker processes for a per-sample callable, started once and reused.

    The workers are fresh interpreters (``python worker.py``), not forks: a forked
    process inherits numba's and TensorFlow's threads in whatever state they are, and
    ``spawn`` would run the Snakemake script again in every worker. A worker that dies on a
    request (a segfault, ``os._exit``) fails only the samples of that request: they are
    tried again one by one on a new worker, and a sample that kills it again gets status
    ``simulation_error`` naming the signal or exit code.
    """

    def __init__(self, target: str, workdir: Path, count: int, python: str) -> None:
        self.target, self.workdir, self.count, self.python = target, workdir, count, python
        self.idle: list[_Worker] = []
        self.lock = threading.Lock()
        self._finalizer = weakref.finalize(self, SampleWorkers._close_all, self.idle)

    def _take(self) -> _Worker:
        with self.lock:
            if self.idle:
                return self.idle.pop()
        return _Worker(self.python, self.target, self.workdir)

    def _give(self, worker: _Worker) -> None:
        with self.lock:
            self.idle.append(worker)

    def _serve(self, chunk: list) -> list:
        worker = self._take()
        if worker.error is not None:
            worker.close()
            return [(sample_id, "error", worker.error) for sample_id, _ in chunk]
        replies = worker.ask(chunk)
        if replies is not None:
            self._give(worker)
            return replies
        why = worker.died()
        if len(chunk) == 1:
            log.warning("a worker died on sample %s (%s)", chunk[0][0], why)
            return [(chunk[0][0], "error", f"the worker process died on this sample ({why})")]
        log.warning("a worker died on samples %s..%s (%s); trying them one by one",
                    chunk[0][0], chunk[-1][0], why)
        return [reply for one in chunk for reply in self._serve([one])]

    def run(self, requests: list) -> list:
        """Replies to ``requests`` (``(sample_id, inputs)``), in their order."""
        if not requests:
            return []
        size = max(1, min(MAX_CHUNK, -(-len(requests) // (4 * self.count))))
        chunks = [requests[k : k + size] for k in range(0, len(requests), size)]
        with ThreadPoolExecutor(max_workers=min(self.count, len(chunks))) as pool:
            return [reply for replies in pool.map(self._serve, chunks) for reply in replies]

    @staticmethod
    def _close_all(workers: list[_Worker]) -> None:
        for worker in workers:
            worker.close()
        workers.clear()

    def close(self) -> None:
        """End every worker of the pool (also done when the pool is collected, or at exit)."""
        self._finalizer()


if __name__ == "__main__":  # run by runpy (python -c ... worker.py TARGET WORKDIR)
    sys.exit(_worker_main(sys.argv[-2], sys.argv[-1]))
