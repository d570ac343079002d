# The two commands of the README:
#   make run    - set up .venv if needed, run the default study (snakemake, with the profile
#                 workflow/profiles/default: 2 cores), then write its report (results/report.html);
#                 after a killed run it removes the stale lock first (see below) and reruns
#                 the jobs that were cut short (the profile's rerun-incomplete)
#   make test   - set up .venv if needed, then run the test suite
# Other targets: make bench (benchmarks), make lint, make report, make schedule (the last
# run's critical path and Gantt chart from its Snakemake log, in benchmarks/rules/).

# pip installs with --no-compile: Python caches each module's byte code on its first import,
# which PYTHONDONTWRITEBYTECODE (set on some machines) forbids: every process of a run would
# compile TensorFlow and the rest anew (14 s of CPU per import against 4.5 s cached).
unexport PYTHONDONTWRITEBYTECODE

PYTHON ?= python3
VENV ?= .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
ARGS ?=

.PHONY: run test bench lint report dry-run clean-results schedule

# --no-compile: pip's byte-compilation of every installed module took 46 of the install's
# 81 s on 2 cores; Python compiles (and caches) only the modules a run imports, about 5 s.
$(STAMP): envs/requirements.lock.txt pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet --no-compile -r envs/requirements.lock.txt
	$(BIN)/python -m pip install --quiet --no-deps -e .
	touch $(STAMP)

# Snakemake loads the workflow profile profiles/default (a link to workflow/profiles/default:
# 2 cores, rerun-incomplete, logs of failed jobs) by itself. More options: make run ARGS="--cores 8".
# A run killed with kill -9 leaves its lock behind; metacirc.stale_lock removes it only when
# no snakemake process or job is still at work in the run's directory (its --directory in
# ARGS, else this one), with snakemake ARGS --unlock, and stops make otherwise.
run: $(STAMP)
	$(BIN)/python -m metacirc.stale_lock $(BIN)/snakemake $(ARGS)
	$(BIN)/snakemake $(ARGS)
	$(BIN)/snakemake $(ARGS) --report results/report.html

test: $(STAMP)
	$(BIN)/python -m pytest

bench: $(STAMP)
	$(BIN)/python benchmarks/run_all.py

lint: $(STAMP)
	$(BIN)/ruff check workflow tests benchmarks
	$(BIN)/snakemake --lint

dry-run: $(STAMP)
	$(BIN)/snakemake -n

schedule: $(STAMP)
	$(BIN)/python -m metacirc.schedule --out benchmarks/rules

report: $(STAMP)
	$(BIN)/snakemake --report results/report.html

clean-results:
	rm -rf results logs benchmarks/rules
