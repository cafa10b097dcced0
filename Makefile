# Standalone environment (no ROS install needed): every target creates .venv on first use and reuses it.
# See README.md. On a real ROS 2 Jazzy install, use colcon instead (README: "In a real ROS 2 Jazzy workspace").

PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed
PYTEST_ARGS ?=

# DDS stays on this machine unless the user says otherwise; ROS_DOMAIN_ID is reserved per run by the tools
# themselves (vphmpc_ros/ros/env.py) when it is not set, and always by the test suite.
export ROS_AUTOMATIC_DISCOVERY_RANGE ?= LOCALHOST
export PYTHONUNBUFFERED := 1

.PHONY: all venv test test-fast demo bench lint bench-vph bench-mpc bench-sim bench-stack clean

all: test

venv: $(STAMP)

$(STAMP): requirements.txt setup.py setup.cfg package.xml interfaces/build.sh interfaces/requirements-build.txt
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --disable-pip-version-check -r requirements.txt
	interfaces/build.sh $(VENV)
	$(PY) -m pip install -q --disable-pip-version-check --no-deps --no-build-isolation -e .
	# the console scripts live in lib/vphmpc_ros, where ros2 run looks (setup.cfg); link them onto the venv's PATH
	for script in $(VENV)/lib/vphmpc_ros/*; do ln -sfn ../lib/vphmpc_ros/$${script##*/} $(VENV)/bin/$${script##*/}; done
	touch $@

test: $(STAMP)
	$(PY) -m pytest $(PYTEST_ARGS)

test-fast: $(STAMP)  # every tier but the full-stack one (unit, node, lint, layers): under a minute
	$(PY) -m pytest -m "not stack" $(PYTEST_ARGS)

lint: $(STAMP)
	$(VENV)/bin/ruff check .
	$(VENV)/bin/ruff format --check .

demo: $(STAMP)
	$(PY) -m vphmpc_ros.apps.demo

bench: $(STAMP)
	rm -rf out/bench  # a fresh report of this commit: the CLI would resume the rows of an earlier one
	$(PY) -m vphmpc_ros.bench.cli --suite smoke --controllers vphmpc,vph_only,ftg,dwa --jobs 2 --out out/bench

bench-vph: $(STAMP)
	$(PY) tools/bench_vph.py

bench-mpc: $(STAMP)
	$(PY) tools/bench_mpc.py

bench-sim: $(STAMP)
	$(PY) tools/bench_sim.py

bench-stack: $(STAMP)
	$(PY) tools/bench_stack.py --runs 5

clean:
	rm -rf $(VENV) build *.egg-info .pytest_cache .ruff_cache out
