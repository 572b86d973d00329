# The project's commands. `make run` runs the main job, `make test` every test;
# both set the workspace up first (venv, pinned packages, colcon build).
SHELL := /bin/bash
.SHELLFLAGS := -eu -o pipefail -c
.DEFAULT_GOAL := help

VENV := .venv
STAMP_VENV := $(VENV)/.lock-sha256
STAMP_BUILD := install/.built
# Every file colcon builds from; a change to any of them triggers a rebuild.
WORKSPACE_SOURCES := $(shell find msgs src -type f -not -path '*/__pycache__/*' -not -name '*.pyc' 2>/dev/null)
# Run a command inside the built workspace (venv + install/setup.bash).
IN_WS := tools/in_workspace.sh

.PHONY: help setup build browser run test unit-test graph-test lint bench lock clean

help:
	@echo "make setup   create .venv, install the pinned dependencies, colcon build"
	@echo "make run     the main job: the default campaign (7 panels, paper protocol) into runs/, with its report"
	@echo "make test    every test: ruff, mypy, the dependency check, unit tests, graph tests"
	@echo "make browser install Debian's chromium and chromium-driver (the report's browser test; make test does)"
	@echo "make bench   the benchmarks of bench/ (each prints its figures, then one JSON line)"
	@echo "make lock    regenerate requirements.txt from requirements.in"
	@echo "make clean   remove build/, install/, log/ (keeps .venv)"

setup: $(STAMP_BUILD)

$(STAMP_VENV): requirements.txt tools/setup_venv.sh tools/fix_cmake_exports.py
	tools/setup_venv.sh

$(STAMP_BUILD): $(STAMP_VENV) $(WORKSPACE_SOURCES)
	tools/build.sh
	touch $@

build: setup

# Debian's Chromium and ChromeDriver, for the report's browser test (root or sudo).
browser:
	tools/setup_browser.sh

run: setup
	$(IN_WS) cell run

test: setup lint unit-test graph-test

lint: setup
	$(IN_WS) ruff check src tests tools bench
	$(IN_WS) mypy
	$(IN_WS) python tools/check_layering.py

unit-test: setup
	$(IN_WS) python -m pytest --doctest-modules --ignore-glob='*/setup.py' src

graph-test: setup browser
	$(IN_WS) python -m pytest tests

bench: setup
	@for script in bench/*_bench.py; do echo "== $$script"; $(IN_WS) python $$script; done

lock:
	tools/lock.sh

clean:
	rm -rf build install log
