# Quick start: `make run` (main job on the default case) and `make test` (the test suite).
# Both create .venv and install fvsolver into it on first use.
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
CASE   ?= cases/parabola-29deg
CORE   := $(VENV)/.core
STAMP  := $(VENV)/.installed
# test workers (pytest-xdist): one per core by default; JOBS=0 runs in this process
JOBS   ?= auto

.PHONY: run test test-all lint clean

# what running needs (the solver's dependencies only): `make run`
$(CORE): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e .
	touch $@

# what testing needs besides: the test extra, and the optional back-ends the tests cover
$(STAMP): $(CORE)
	$(BIN)/python -m pip install --quiet -e '.[test]'
	# the optional PARDISO back-end (fvsolver[fast], MKL): tested where it installs
	$(BIN)/python -m pip install --quiet 'pypardiso>=0.4.7' || echo "pypardiso unavailable: SuperLU only"
	# the grain-scale side (fvsolver[dem]: LAMMPS + mpich): its tests skip where it fails
	$(BIN)/python -m pip install --quiet 'lammps[mpi]>=2025.7.22.1' || echo "lammps unavailable: fvsolver dem writes scripts only"
	touch $@

run: $(CORE)
	$(BIN)/fvsolver run $(CASE)

test: $(STAMP)
	$(BIN)/python -m pytest -q -n $(JOBS)

test-all: $(STAMP)
	$(BIN)/python -m pytest -q -n $(JOBS) --runslow

lint: $(STAMP)
	$(BIN)/ruff check .

clean:
	rm -rf $(VENV) cases/*/output .pytest_cache
	find fvsolver tests -name '*.nbi' -delete -o -name '*.nbc' -delete  # numba caches
