# SPDX-License-Identifier: Apache-2.0
# ffm_dynamics: every target does its own set-up from nothing, and re-does none of it when
# nothing changed (stamps below).
SHELL := /bin/bash
.SHELLFLAGS := -eo pipefail -c
.DEFAULT_GOAL := help

VENV_STAMP := .venv/.ffm-installed
BUILD_STAMP := ros_ws/install/.ffm-built
WS_SOURCES := $(shell find ros_ws/src -name package.xml -o -name CMakeLists.txt \
	-o -name '*.msg' -o -name setup.py -o -name setup.cfg -o -name '*.launch.py' \
	-o -name '*.cpp' -o -name '*.hpp' 2>/dev/null) \
	$(wildcard config/*.yaml)
ENV := source ./env.sh &&
PYTEST_ARGS ?=
DEMO_SECONDS ?= 20
DEMO_OUTPUT ?= demo_output
DEMO_PARAMS ?=
ROBOT ?=
DEMO_CONTROL_ARGS ?=
# At least 2, at most conftest.py's MAX_WORKERS (each worker has DDS domains of its own).
TEST_JOBS ?= $(shell n=$$(nproc 2>/dev/null || echo 2); echo $$(( n < 2 ? 2 : n > 8 ? 8 : n )))

.PHONY: help setup build test test-compat demo demo-control bench clean

help:
	@echo "make demo   simulator + dynamics node, live view, plots in demo_output/"
	@echo "            ROBOT=baxter (or tiago_pro, talos, ...): that robot; two arms take turns"
	@echo "make demo-control  simulator (torque mode) + dynamics node + coordinated controller:"
	@echo "                   EE circle with PD alone, then with feed-forward; plots in demo_output/"
	@echo "                   ROBOT=baxter: a circle with each hand"
	@echo "make test   the whole test suite"
	@echo "make test-compat  the ROS-free tests on Pinocchio 3.4, NumPy 1.26, SciPy 1.11"
	@echo "                  (Ubuntu 24.04's), in .venv-compat/ (tools/check_compat.sh)"
	@echo "make bench  core and node benchmarks (ratios against a floor measured in the same run)"
	@echo "make clean  remove .venv, .venv-compat and the colcon build"

setup: $(VENV_STAMP)

$(VENV_STAMP): requirements.txt tools/setup_venv.sh tools/patch_ros_wheels.py
	bash tools/setup_venv.sh
	touch $@

build: $(BUILD_STAMP)

# The toolchain check first: what the compiled tick needs, missing, is one line, not CMake's.
$(BUILD_STAMP): $(VENV_STAMP) $(WS_SOURCES) tools/check_toolchain.sh
	$(ENV) bash tools/check_toolchain.sh
	$(ENV) cd ros_ws && colcon build --symlink-install --event-handlers console_cohesion- \
		--cmake-args -DBUILD_TESTING=OFF -DPython3_EXECUTABLE="$$(command -v python)"
	touch $@

# Test files run in TEST_JOBS processes (pytest-xdist), a file's tests in one of them (module
# fixtures start their nodes once); most tests wait on DDS and child processes, so even two
# cores run two files at once, the longest first (tests/conftest.py). TEST_JOBS=1: one
# process. PYTEST_ARGS naming test paths (tests/...) runs those only; otherwise the suite.
test: $(BUILD_STAMP)
	$(ENV) python -m pytest $(if $(filter tests%,$(PYTEST_ARGS)),,tests) \
		$(if $(filter-out 1,$(TEST_JOBS)),-n $(TEST_JOBS) --dist loadfile --no-loadscope-reorder) \
		$(PYTEST_ARGS)

# Its own environment and build, from nothing; needs neither .venv nor the colcon workspace.
test-compat:
	bash tools/check_compat.sh $(PYTEST_ARGS)

demo: $(BUILD_STAMP)
	$(ENV) python -m ffm_dynamics.demos.demo --seconds $(DEMO_SECONDS) --output $(DEMO_OUTPUT) \
		$(if $(DEMO_PARAMS),--params-file $(DEMO_PARAMS)) $(if $(ROBOT),--robot $(ROBOT))

demo-control: $(BUILD_STAMP)
	$(ENV) python -m ffm_dynamics.demos.control_demo --output $(DEMO_OUTPUT) \
		$(if $(DEMO_PARAMS),--params-file $(DEMO_PARAMS)) $(if $(ROBOT),--robot $(ROBOT)) \
		$(DEMO_CONTROL_ARGS)

# All benches always run (the node's and the control loop's figures also when the core misses
# its ratio); the status is the core's ratio target (bench_core.py), the in-process cost per
# joint state (bench_pipeline.py) and the node's targets (bench_node.py: its ratios to the I/O
# relays, p99 under overload, memory).
bench: $(BUILD_STAMP)
	$(ENV) { python bench/bench_core.py && core=0 || core=$$?; \
		python bench/bench_pipeline.py && pipeline=0 || pipeline=$$?; \
		python bench/bench_node.py && node=0 || node=$$?; python bench/bench_control.py; \
		exit $$(( core || pipeline || node )); }

clean:
	rm -rf .venv .venv-compat ros_ws/build ros_ws/install ros_ws/log
