# Standalone environment (no ROS install needed): every target creates .venv on first use and reuses it.
# See README.md. On a real ROS 2 Jazzy install, use colcon instead (README: "In a real ROS 2 Jazzy workspace").

PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed
PYTEST_ARGS ?=

# DDS stays on this machine unless the user says otherwise (README: "Environment variables"), as in
# vphmpc_ros/ros/env.py, which the tools apply to every process they start: Fast DDS gets the loopback-only profile
# config/dds/loopback_only.xml, with ROS_AUTOMATIC_DISCOVERY_RANGE=SYSTEM_DEFAULT so that the profile alone decides.
# VPHMPC_DDS_LOCALHOST_ONLY=0 opts out (ROS_AUTOMATIC_DISCOVERY_RANGE and ROS_STATIC_PEERS are then yours, the range
# LOCALHOST when unset); a profile file of your own, or another RMW, is kept, with LOCALHOST. ROS_DOMAIN_ID:
# vphmpc-run and make demo use yours when it is set, else reserve a free one and print it; the bench reserves one
# per job, the test suite always its own (and it always applies the profile).
DDS_PROFILE := $(CURDIR)/config/dds/loopback_only.xml
DDS_LOCALHOST_ONLY := $(or $(strip $(VPHMPC_DDS_LOCALHOST_ONLY)),1)
DDS_FOREIGN := $(filter-out $(DDS_PROFILE),$(FASTRTPS_DEFAULT_PROFILES_FILE) $(FASTDDS_DEFAULT_PROFILES_FILE))
DDS_FOREIGN += $(filter-out rmw_fastrtps_cpp rmw_fastrtps_dynamic_cpp,$(RMW_IMPLEMENTATION))
ifeq ($(DDS_LOCALHOST_ONLY)$(strip $(DDS_FOREIGN)),1)
export FASTRTPS_DEFAULT_PROFILES_FILE := $(DDS_PROFILE)
export FASTDDS_DEFAULT_PROFILES_FILE := $(DDS_PROFILE)
export ROS_AUTOMATIC_DISCOVERY_RANGE := SYSTEM_DEFAULT
unexport ROS_STATIC_PEERS ROS_LOCALHOST_ONLY
else ifneq ($(DDS_LOCALHOST_ONLY),0)
export ROS_AUTOMATIC_DISCOVERY_RANGE := LOCALHOST
unexport ROS_STATIC_PEERS
endif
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
	$(VENV)/bin/mypy

demo: $(STAMP)  # the README's demo table and docs/demo/results.json are this run's (test/unit/test_demo_table.py)
	$(PY) -m vphmpc_ros.apps.demo --readme README.md --results docs/demo/results.json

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
