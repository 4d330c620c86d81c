# crossstrip_ros: set-up, build, demo, tests, benchmarks.
#   make demo      venv + colcon build + the main job
#   make test      venv + the unit, stack and lab tiers of the suite (linters included), timed
#   make test-all  the same and the studies (benchmarks' quick modes, soak, paper run, builds)
#   make bench     venv + the benchmarks (prints figures)
SHELL := /bin/bash
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
VENV_STAMP := $(VENV)/.requirements-installed
BUILD_STAMP := install/.crossstrip_ros-built
INTERFACES_STAMP := install/.crossstrip_interfaces-built
PACKAGE_SOURCES := package.xml setup.py setup.cfg resource/crossstrip_ros \
	$(shell find crossstrip_ros config -type f -not -name '*.pyc' 2>/dev/null)
INTERFACE_SOURCES := $(shell find crossstrip_interfaces -type f 2>/dev/null)
# crossstrip_interfaces (ament_cmake) builds against the ROS wheels in the venv: their merged
# prefix is the venv, and CMake takes the venv's interpreter (for numpy's headers).
# colcon does not look inside a folder that is itself a package: both are named.
COLCON_BUILD := AMENT_PREFIX_PATH=$(CURDIR)/$(VENV)$${AMENT_PREFIX_PATH:+:$$AMENT_PREFIX_PATH} \
	CMAKE_PREFIX_PATH=$(CURDIR)/$(VENV)$${CMAKE_PREFIX_PATH:+:$$CMAKE_PREFIX_PATH} \
	$(BIN)/colcon --log-base log build --base-paths . crossstrip_interfaces \
	--build-base build --install-base install --event-handlers console_cohesion- summary-
CMAKE_ARGS := --cmake-args -DPython3_EXECUTABLE=$(CURDIR)/$(BIN)/python -DBUILD_TESTING=OFF
INTERFACES_ENV := install/crossstrip_interfaces/share/crossstrip_interfaces/package.bash

# DDS never leaves loopback; a fresh domain per run keeps parallel runs apart.
export ROS_AUTOMATIC_DISCOVERY_RANGE := LOCALHOST
export ROS_DOMAIN_ID ?= $(shell shuf -i 1-100 -n 1)

.PHONY: venv build interfaces demo test test-all test-unit test-stack test-lab test-study \
	bench lint clean

venv: $(VENV_STAMP)

$(VENV_STAMP): requirements.txt
	@test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --disable-pip-version-check -r requirements.txt
	@touch $@

build: $(BUILD_STAMP)

$(BUILD_STAMP): $(VENV_STAMP) $(PACKAGE_SOURCES) $(INTERFACE_SOURCES)
	$(COLCON_BUILD) $(CMAKE_ARGS)
	@touch $@ $(INTERFACES_STAMP)

# The interfaces alone: what the tests need (they run crossstrip_ros from this source tree).
interfaces: $(INTERFACES_STAMP)

$(INTERFACES_STAMP): $(VENV_STAMP) $(INTERFACE_SOURCES)
	$(COLCON_BUILD) --packages-select crossstrip_interfaces $(CMAKE_ARGS)
	@touch $@

# What `ros2 run crossstrip_ros paper_experiment` does: look the package prefix up in the ament
# index and run <prefix>/lib/crossstrip_ros/paper_experiment.
demo: build
	@source install/setup.bash && \
	prefix=$$($(BIN)/python -c "from ament_index_python.packages import get_package_prefix; print(get_package_prefix('crossstrip_ros'))") && \
	"$$prefix/lib/crossstrip_ros/paper_experiment"

# The suite's tiers (doc/tests-and-benchmarks.md), each a pytest marker: unit in parallel on
# both cores; stack and lab one test at a time (they judge timing on a machine they share);
# the studies on two workers (they judge no timing: each is the other's busy neighbour, and
# the tests of the one colcon build share a worker). Every tier runs even when one before
# failed; the recipe fails if any did, and prints their times.
define run_tiers
@source $(INTERFACES_ENV) && failed='' && times='' && for tier in $(1); do \
	case $$tier in unit) parallel='-n 2';; study) parallel='-n 2 --dist loadgroup';; \
	*) parallel='';; esac; \
	start=$$(date +%s); echo "== tier $$tier"; \
	$(BIN)/python -m pytest -q -m $$tier $$parallel || failed="$$failed $$tier"; \
	times="$$times $$tier $$(( $$(date +%s) - start )) s,"; done; \
	echo "tier times:$${times%,}"; \
	if [ -n "$$failed" ]; then echo "failed tiers:$$failed"; exit 1; fi
endef

test: $(INTERFACES_STAMP)
	$(call run_tiers,unit stack lab)

test-all: $(INTERFACES_STAMP)
	$(call run_tiers,unit stack lab study)

test-unit test-stack test-lab test-study: $(INTERFACES_STAMP)
	$(call run_tiers,$(@:test-%=%))

bench: $(INTERFACES_STAMP)
	source $(INTERFACES_ENV) && \
	$(BIN)/python bench/bench_kinematics.py && \
	$(BIN)/python bench/bench_driver.py && \
	$(BIN)/python bench/bench_system.py && \
	$(BIN)/python bench/bench_faults.py && \
	$(BIN)/python bench/bench_stops.py

lint: $(INTERFACES_STAMP)
	source $(INTERFACES_ENV) && $(BIN)/python -m pytest -q -m linter

clean:
	rm -rf build install log
