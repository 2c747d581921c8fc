# Set-up commands that work on a fresh machine: each creates .venv on first use.
VENV   ?= .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.daac-installed
PYTHON ?= python3
# CPU wheel of torch (a plain `torch` would pull a multi-GB CUDA build).
TORCH  := torch==2.13.0
# The venv's numpy, pinned for make lint (numpy ships its stubs); users' range stays open.
CONSTRAINTS := dev-constraints.txt

.PHONY: demo test test-all test-ros lint bench-sim venv clean
ROS_APT := ros-core python3-rospy python3-sensor-msgs python3-geometry-msgs python3-nav-msgs

venv: $(STAMP)

$(STAMP): pyproject.toml $(CONSTRAINTS)
	$(PYTHON) -m venv $(VENV)
	$(VENV)/bin/pip install -q --upgrade pip
	$(VENV)/bin/pip install -q $(TORCH) -e ".[dev]" -c $(CONSTRAINTS)
	touch $(STAMP)

demo: $(STAMP)  ## the main job: the composed agent drives the paper's scenarios
	$(VENV)/bin/daac demo

test: lint  ## lint, then the whole fast test suite (slow learning runs and ROS skipped)
	$(VENV)/bin/pytest -q -m "not slow and not ros" -n 2

test-all: $(STAMP)  ## everything but ROS, including the long learning runs
	$(VENV)/bin/pytest -q -m "not ros" -n 2

test-ros: $(STAMP)  ## ROS 1 end to end on a real roscore (installs Debian's ROS 1 if missing)
	command -v roscore >/dev/null && dpkg -s $(ROS_APT) >/dev/null 2>&1 || \
		{ apt-get update && DEBIAN_FRONTEND=noninteractive apt-get install -y $(ROS_APT); }
	DAAC_REQUIRE_ROS=1 $(VENV)/bin/pytest -q -m ros -p no:xdist tests/test_ros_ros1.py

lint: $(STAMP)
	$(VENV)/bin/ruff check src tests benchmarks docs/scripts
	$(VENV)/bin/ruff format --check src tests benchmarks docs/scripts
	$(VENV)/bin/mypy  # [tool.mypy] in pyproject.toml: the files, the options

bench-sim: $(STAMP)  ## simulator speed figures (not `daac bench`, the policy benchmark)
	$(PY) benchmarks/sim_speed.py

clean:
	rm -rf $(VENV) .pytest_cache .ruff_cache .mypy_cache .hypothesis
