# Set-up commands that work on a fresh machine: each creates .venv on first use.
VENV   ?= .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.daac-installed
PYTHON ?= python3
# CPU wheel of torch (a plain `torch` would pull a multi-GB CUDA build).
TORCH  := torch==2.13.0

.PHONY: demo test test-all lint bench venv clean

venv: $(STAMP)

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(VENV)/bin/pip install -q --upgrade pip
	$(VENV)/bin/pip install -q $(TORCH) -e ".[dev]"
	touch $(STAMP)

demo: $(STAMP)  ## the main job: the composed agent drives the paper's scenarios
	$(VENV)/bin/daac demo

test: lint  ## lint, then the whole fast test suite (slow learning runs skipped)
	$(VENV)/bin/pytest -q -m "not slow" -n 2

test-all: $(STAMP)  ## everything, including the long learning runs
	$(VENV)/bin/pytest -q -n 2

lint: $(STAMP)
	$(VENV)/bin/ruff check src tests benchmarks docs/scripts
	$(VENV)/bin/ruff format --check src tests benchmarks docs/scripts
	$(VENV)/bin/mypy  # [tool.mypy] in pyproject.toml: the files, the options

bench: $(STAMP)  ## simulator speed figures
	$(PY) benchmarks/sim_speed.py

clean:
	rm -rf $(VENV) .pytest_cache .ruff_cache .mypy_cache .hypothesis
