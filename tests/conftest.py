"""Shared fixtures: the repository root, and small parameter-space files written on the fly;
and how the suite runs on several cores (pytest-xdist, pyproject.toml's addopts).

Under xdist every worker is one test at a time on one core, so the numerical libraries that
a test does not set itself get one thread each, before anything imports them: BLAS/OpenMP
(NumPy's OpenBLAS, OpenTURNS, scikit-learn) and TensorFlow's default thread pools. A variable
already set in the environment is kept. Without this each of the two workers would start
two BLAS and two TensorFlow threads on a 2-core machine, and OpenBLAS's threads spin while
they wait. Nothing asserted depends on these: the workflow's jobs set their own thread caps
(metacirc.surrogates.threads, tensorflow_setup) from the job's threads, and the network
surrogates configure TensorFlow's pools before their first op.

numba's threads are left alone: tests/test_pah.py, test_perfusion.py and test_solver.py
check that results do not depend on the threads by comparing numba's default (every core)
against one thread, which a global cap at 1 would turn into one thread against one thread.

Byte code: where PYTHONDONTWRITEBYTECODE is set (it is on the machine where this was
measured) and make has installed without byte-compiling, every Python process of the suite
(each snakemake run, each job, each worker) compiled every module it imported again:
TensorFlow alone took 14 s of CPU per import against 4.5 s from cached byte code, and one
end-to-end study test 251 s of CPU against 97 s. The suite lets Python cache byte code again
(``__pycache__``, checked against each source's time stamp and size, so that an edited file
is compiled anew), for itself and every process it starts.
"""

from __future__ import annotations

import os
import sys

if os.environ.pop("PYTHONDONTWRITEBYTECODE", None):
    sys.dont_write_bytecode = False

for _variable in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS",
                  "TF_NUM_INTRAOP_THREADS", "TF_NUM_INTEROP_THREADS"):
    os.environ.setdefault(_variable, "1")
# TensorFlow's C++ start-up notes (oneDNN) are what metacirc.surrogates.tensorflow_setup
# silences too; set here as well for the test modules that import TensorFlow before it, whose
# notes a worker of xdist would print into the run's output.
os.environ.setdefault("TF_CPP_MIN_LOG_LEVEL", "2")

from pathlib import Path  # noqa: E402

import pytest  # noqa: E402
import yaml  # noqa: E402

REPO = Path(__file__).resolve().parents[1]


#: The longest single tests, longest first (``--durations`` of a full run on 2 cores,
#: 2026-12-18), started first under xdist. Only an order: a test not named here keeps its
#: place among the other slow tests, a name that no longer exists is ignored.
LONGEST_FIRST = (
    "test_workflow.py::test_tiny_study_runs_every_stage_and_the_metamodels_do_not_depend_on_cores",
    "test_workflow.py::test_tiny_study_runs_end_to_end_and_shards_or_threads_do_not_change_the_data",
    "test_examples.py::test_naghavi_study_runs_at_a_tiny_size",
    "test_uncertainty.py::test_ensemble_fit_does_not_depend_on_threads",
    "test_examples.py::test_windkessel_study_runs_at_a_tiny_size",
    "test_workflow.py::test_morris_runs_and_a_filter_change_does_not_rerun_the_simulations",
    "test_options.py::test_changing_the_batch_size_reruns_no_simulation",
    "test_liver.py::test_outputs_agree_with_a_tight_radau_reference",
)


def _start_rank(item: pytest.Item) -> tuple[int, int]:
    name = f"{item.path.name}::{item.name}"
    if name in LONGEST_FIRST:
        return (0, LONGEST_FIRST.index(name))
    return (1 if item.get_closest_marker("slow") else 2, 0)


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """Under xdist, the longest tests first: those of :data:`LONGEST_FIRST`, then the other
    slow (end-to-end) ones, then the rest, each in its files' order.

    With ``--dist loadgroup`` a worker takes the next unit of work when it runs dry: the
    ``xdist_group`` groups first (the largest first), then single tests in collection order.
    A study of several minutes that starts last keeps one core busy while the other idles;
    started first, the short tests fill the other core around it. A run on one process
    (``-n 0``) keeps the files' order.
    """
    if os.environ.get("PYTEST_XDIST_WORKER"):  # a worker collects; the controller does not
        items.sort(key=_start_rank)  # stable


@pytest.fixture
def repo() -> Path:
    return REPO


@pytest.fixture
def write_space(tmp_path: Path):
    """Write a parameter-space mapping to a YAML file and return its path."""

    def write(data: dict, name: str = "space.yaml") -> Path:
        path = tmp_path / name
        path.write_text(yaml.safe_dump(data, sort_keys=False))
        return path

    return write
