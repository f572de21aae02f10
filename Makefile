# ptos_servo — set-up, demo and tests.  `make demo` and `make test` are the README's contract.
#
# Without a ROS install, `make setup` builds .venv on CPython 3.11 from pinned PyPI wheels
# (requirements-ros.txt + requirements.txt), points the wheels' CMake exports at this
# interpreter, and builds the workspace (ptos_msgs from msg_defs/, and ptos_servo) with
# colcon into install/.  With ROS 2 Jazzy sourced (ROS_DISTRO=jazzy) the venv sees the
# system packages and only the Python libraries are installed.  Every step is stamped:
# a second `make setup` with nothing changed does nothing.

SHELL := /bin/bash
PYTHON ?= python3.11
VENV := .venv
VPY := $(VENV)/bin/python
STAMP_DEPS := $(VENV)/.stamp-deps
STAMP_BUILD := install/.stamp-build
PIP_QUIET := --quiet --disable-pip-version-check
# pip warns about absent local mirror folders on these machines; the filter keeps the log readable
PIP_FILTER := 2>&1 | grep -v "^WARNING: Location" || true
MSG_FILES := $(wildcard msg_defs/msg/*.msg) $(wildcard msg_defs/action/*.action) msg_defs/CMakeLists.txt msg_defs/package.xml
PKG_FILES := setup.py setup.cfg package.xml $(wildcard config/*.yaml) $(wildcard ptos_sim/canopen/*.eds) \
             $(shell find ptos_servo ptos_sim -name '*.py' 2>/dev/null)
PYTEST_ARGS ?=

ifeq ($(ROS_DISTRO),jazzy)
VENV_FLAGS := --system-site-packages
ROS_REQUIREMENTS :=
else
VENV_FLAGS :=
ROS_REQUIREMENTS := -r requirements-ros.txt
endif

.PHONY: setup demo lint test test-fast test-stress coverage bench clean

setup: $(STAMP_BUILD)

$(VPY):
	$(PYTHON) -m venv $(VENV_FLAGS) $(VENV)

$(STAMP_DEPS): requirements.txt requirements-dev.txt requirements-ros.txt tools/fix_wheel_prefix.py | $(VPY)
	@echo "== installing pinned Python packages into $(VENV)"
	set -o pipefail; $(VPY) -m pip install $(PIP_QUIET) $(ROS_REQUIREMENTS) -r requirements.txt -r requirements-dev.txt $(PIP_FILTER)
	$(VPY) -c "import numpy, scipy, mcap, yaml, pytest"
	$(if $(ROS_REQUIREMENTS),$(VPY) tools/fix_wheel_prefix.py)
	touch $@

$(STAMP_BUILD): $(STAMP_DEPS) $(MSG_FILES) $(PKG_FILES)
	@echo "== building ptos_msgs and ptos_servo with colcon"
	AMENT_PREFIX_PATH="$(CURDIR)/$(VENV)$${AMENT_PREFIX_PATH:+:$$AMENT_PREFIX_PATH}" \
	CMAKE_PREFIX_PATH="$(CURDIR)/$(VENV)$${CMAKE_PREFIX_PATH:+:$$CMAKE_PREFIX_PATH}" \
	  $(VENV)/bin/colcon --log-base log build --base-paths . msg_defs \
	  --event-handlers console_cohesion- summary+ \
	  --cmake-args -DBUILD_TESTING=OFF -DPython3_EXECUTABLE="$(CURDIR)/$(VPY)" \
	  2>&1 | grep -v "doesn't contain any 'local_setup" ; test $${PIPESTATUS[0]} -eq 0
	$(VPY) -m pip install $(PIP_QUIET) --no-deps --no-build-isolation -e . $(PIP_FILTER)
	ln -sf ../lib/ptos_servo/ptos $(VENV)/bin/ptos
	$(VENV)/bin/ptos --version
	touch $@

demo: setup
	$(VENV)/bin/ptos demo

# static checks (ruff.toml, mypy.ini): pyflakes/pycodestyle-error/bugbear subset, types of the
# two packages
lint: setup
	$(VENV)/bin/ruff check --quiet .
	$(VENV)/bin/mypy

# the whole suite on two workers, a module per worker at a time (a module shares one in-process
# ROS context: test/loop_harness.py; each worker its own ROS domain), the 25 slowest tests listed
TEST_FLAGS := -n 2 --dist loadfile --durations=25
test: lint
	$(VPY) -m ptos_servo.workspace $(VPY) -m pytest $(TEST_FLAGS) $(PYTEST_ARGS)

# the edit-test loop: the pure tests only (no ROS node, no child process; under a minute)
test-fast: setup
	$(VPY) -m ptos_servo.workspace $(VPY) -m pytest -n 2 -m "not ros" --durations=10 $(PYTEST_ARGS)

# the same with both cores busy: tools/stress.sh starts one CPU-bound process per core and
# stops them when the tests end (also on failure or Ctrl-C)
test-stress: setup
	tools/stress.sh $(MAKE) --no-print-directory test

# line coverage of ptos_servo/ and ptos_sim/ over the whole suite, measured in the pytest
# process (the node processes the tests start are not measured); report on the console
coverage: setup
	$(VPY) -m ptos_servo.workspace $(VPY) -m coverage run --data-file=.coverage \
	  --source=ptos_servo,ptos_sim -m pytest $(PYTEST_ARGS)
	$(VPY) -m coverage report --data-file=.coverage

bench: setup
	@for script in bench/*.py; do echo "== $$script"; $(VPY) -m ptos_servo.workspace $(VPY) $$script || exit 1; done

clean:
	rm -rf build install log
