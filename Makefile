# crossstrip_ros: set-up, build, demo, tests, benchmarks.
#   make demo   venv + colcon build + the main job
#   make test   venv + the whole test suite (linters included)
#   make bench  venv + the benchmarks (prints figures)
SHELL := /bin/bash
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
VENV_STAMP := $(VENV)/.requirements-installed
BUILD_STAMP := install/.crossstrip_ros-built
PACKAGE_SOURCES := package.xml setup.py setup.cfg resource/crossstrip_ros \
	$(shell find crossstrip_ros config -type f -not -name '*.pyc' 2>/dev/null)

# DDS never leaves loopback; a fresh domain per run keeps parallel runs apart.
export ROS_AUTOMATIC_DISCOVERY_RANGE := LOCALHOST
export ROS_DOMAIN_ID ?= $(shell shuf -i 1-100 -n 1)

.PHONY: venv build demo test bench lint clean

venv: $(VENV_STAMP)

$(VENV_STAMP): requirements.txt
	@test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --disable-pip-version-check -r requirements.txt
	@touch $@

build: $(BUILD_STAMP)

$(BUILD_STAMP): $(VENV_STAMP) $(PACKAGE_SOURCES)
	$(BIN)/colcon --log-base log build --base-paths . --build-base build --install-base install \
		--event-handlers console_cohesion- summary-
	@touch $@

# What `ros2 run crossstrip_ros paper_experiment` does: look the package prefix up in the ament
# index and run <prefix>/lib/crossstrip_ros/paper_experiment.
demo: build
	@source install/setup.bash && \
	prefix=$$($(BIN)/python -c "from ament_index_python.packages import get_package_prefix; print(get_package_prefix('crossstrip_ros'))") && \
	"$$prefix/lib/crossstrip_ros/paper_experiment"

test: $(VENV_STAMP)
	$(BIN)/python -m pytest -q

bench: $(VENV_STAMP)
	PYTHONPATH=$(CURDIR) $(BIN)/python bench/bench_kinematics.py
	PYTHONPATH=$(CURDIR) $(BIN)/python bench/bench_driver.py
	PYTHONPATH=$(CURDIR) $(BIN)/python bench/bench_system.py
	PYTHONPATH=$(CURDIR) $(BIN)/python bench/bench_faults.py
	PYTHONPATH=$(CURDIR) $(BIN)/python bench/bench_stops.py

lint: $(VENV_STAMP)
	$(BIN)/python -m pytest -q -m linter

clean:
	rm -rf build install log
