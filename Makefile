# phsdesign: all set-up is done by these rules on a machine with only Python >= 3.10 and make.
PYTHON ?= python3
VENV   ?= .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed

.PHONY: demo test test-all bench lint clean help

help:
	@echo "make demo      - create $(VENV), install, run 'phsdesign design configs/beam.yaml'"
	@echo "make test      - install test deps and run the fast test suite"
	@echo "make test-all  - also run the slow tests (-m slow)"
	@echo "make bench     - benchmark table (medians over repeated runs)"

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[test]'
	touch $(STAMP)

demo: $(STAMP)
	$(BIN)/phsdesign design configs/beam.yaml

test: $(STAMP)
	$(BIN)/python -m pytest -q

test-all: $(STAMP)
	$(BIN)/python -m pytest -q -m "slow or not slow"

bench: $(STAMP)
	$(BIN)/python benchmarks/run.py

lint: $(STAMP)
	$(BIN)/python -m pip install --quiet ruff
	$(BIN)/ruff check phsdesign tests benchmarks

clean:
	rm -rf $(VENV) build *.egg-info .pytest_cache
