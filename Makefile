# phsdesign: every rule does its own set-up on a machine with only Python >= 3.10 and make.
# Safe under `make -j`: each result has its own folder, and the venv is one stamped target.
PYTHON ?= python3
VENV   ?= .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed
PAPER_FAST ?=
SWEEPS := $(wildcard configs/sweeps/*.yaml)
SWEEP_OUT := $(patsubst configs/sweeps/%.yaml,results/sweeps/%/sweep.csv,$(SWEEPS))

.PHONY: help paper demo test test-all fuzz bench sweep lint clean

help:
	@echo "make paper     - create $(VENV), install, reproduce every figure of the paper into results/paper"
	@echo "                 (PAPER_FAST=1: simulations sampled at 1e-4 s, for CI)"
	@echo "make demo      - create $(VENV), install, run 'phsdesign design configs/beam.yaml'"
	@echo "make test      - install the test dependencies and run the fast test suite"
	@echo "make test-all  - also run the slow tests (-m slow)"
	@echo "make test-matrix - the fast suite on every Python >= 3.10 found here, each in .venv-matrix/<version>/"
	@echo "                 (SMOKE=1: only the smoke subset, -m smoke; PYTHONS='PATH ...': more interpreters)"
	@echo "make fuzz      - the hypothesis fuzz suite (tests/test_fuzz.py) with 50x the examples"
	@echo "make sweep     - run every shipped sweep (configs/sweeps/*.yaml) into results/sweeps/"
	@echo "make bench     - benchmark table (medians over repeated runs)"

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[test]'
	touch $(STAMP)

# the bytecode of phsdesign's own modules, again whenever one changes: an editable
# install compiles none, and where PYTHONDONTWRITEBYTECODE is set (these machines) none
# is ever written, so every command compiled its 60 modules anew (0.1-0.15 s each time).
# checked-hash: each import compares the source's hash (not its mtime and size, which an
# edit within the same second can keep), at no measurable cost
PYC := $(VENV)/.compiled
$(PYC): $(STAMP) $(shell find phsdesign -name '*.py')
	$(BIN)/python -m compileall -q --invalidation-mode checked-hash phsdesign
	touch $(PYC)

paper: $(PYC)
	$(BIN)/phsdesign paper --out results/paper $(if $(filter 1 true yes,$(PAPER_FAST)),--fast,)

demo: $(PYC)
	$(BIN)/phsdesign design configs/beam.yaml
	$(BIN)/phsdesign verify --nc 200

# the suite in one worker process per core (pytest-xdist); TEST_JOBS=0 runs it in this one
TEST_JOBS ?= auto

test: $(PYC)
	$(BIN)/python -m pytest -q -n $(TEST_JOBS)

test-all: $(PYC)
	$(BIN)/python -m pytest -q -n $(TEST_JOBS) -m "slow or not slow"

# the suite on every Python >= 3.10 found (pyenv's, /usr/bin/python3, python3.1x on PATH),
# each in a venv of its own made once; one line per interpreter at the end (.ci/test_matrix.py)
.PHONY: test-matrix
test-matrix:
	$(PYTHON) .ci/test_matrix.py $(if $(filter 1 true yes,$(SMOKE)),--smoke,) $(foreach p,$(PYTHONS),--python $(p)) $(if $(MATRIX_SKIP),--skip-venv $(MATRIX_SKIP),)

# the fuzz suite with many more (randomly seeded) examples than `make test` runs
fuzz: $(PYC)
	PHSDESIGN_FUZZ=1 $(BIN)/python -m pytest -q tests/test_fuzz.py

# one rule per shipped sweep file, so `make -j sweep` runs them side by side
sweep: $(SWEEP_OUT)

results/sweeps/%/sweep.csv: configs/sweeps/%.yaml $(PYC)
	$(BIN)/phsdesign sweep $< --out results/sweeps/$*

bench: $(PYC)
	$(BIN)/python benchmarks/run.py

lint: $(STAMP)
	$(BIN)/python -m pip install --quiet ruff
	$(BIN)/ruff check phsdesign tests benchmarks

clean:
	rm -rf $(VENV) build *.egg-info .pytest_cache
