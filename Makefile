# Dronument: `make demo` and `make test` set everything up on a fresh Debian machine.
SHELL := /bin/bash
.DEFAULT_GOAL := help

PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMPS := .stamps
CPP_BUILD := build/cpp
DEBIAN_PACKAGES := build-essential libeigen3-dev liboctomap-dev libpcl-dev libgtest-dev libnanoflann-dev clang-format
PY_TOOLS := "scikit-build-core>=0.10" "pybind11>=2.12" "cmake>=3.18" ninja
SOURCES := $(shell find cpp bindings python -type f -not -path '*/__pycache__/*') CMakeLists.txt pyproject.toml
CPP_TEST_SOURCES := $(shell find tests/cpp -type f)

.PHONY: help setup demo test lint test-cpp test-python bench campaigns fuzz format clean

help:
	@echo "make demo   set up, then run the demo on the default church (output in out/demo)"
	@echo "make test   set up, then lint and run the C++ (ctest) and Python (pytest) tests"
	@echo "make bench  set up, then run the benchmarks into bench/results.json"
	@echo "make campaigns  set up, then fly the closed-loop and fault campaigns into bench/"
	@echo "make fuzz   set up, then fuzz every reader for FUZZ_SECONDS each (default 60)"

$(STAMPS)/debian: Makefile
	@mkdir -p $(STAMPS)
	@missing=""; for p in $(DEBIAN_PACKAGES); do \
	  dpkg-query -W -f='$${Status}' $$p 2>/dev/null | grep -q "install ok installed" || missing="$$missing $$p"; \
	done; \
	if [ -n "$$missing" ]; then \
	  echo "installing Debian packages:$$missing"; \
	  if [ "$$(id -u)" = 0 ]; then SUDO=""; elif command -v sudo >/dev/null; then SUDO="sudo"; \
	  else echo "error: need root (or sudo) to apt-get install$$missing" >&2; exit 1; fi; \
	  $$SUDO apt-get update -qq && \
	  DEBIAN_FRONTEND=noninteractive $$SUDO apt-get install -y -qq --no-install-recommends $$missing >/dev/null; \
	fi
	@touch $@

$(STAMPS)/venv: pyproject.toml $(STAMPS)/debian
	@test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q $(PY_TOOLS)
	$(PY) -m pip install -q $$($(PY) -c 'import tomllib;d=tomllib.load(open("pyproject.toml","rb"))["project"];print(" ".join(d["dependencies"]+d["optional-dependencies"]["test"]))')
	@touch $@

$(STAMPS)/package: $(STAMPS)/venv $(SOURCES)
	$(PY) -m pip install -q --no-build-isolation --no-deps .
	@touch $@

setup: $(STAMPS)/package

$(STAMPS)/cpp: $(STAMPS)/venv $(SOURCES) $(CPP_TEST_SOURCES)
	$(VENV)/bin/cmake -S . -B $(CPP_BUILD) -G Ninja -DCMAKE_MAKE_PROGRAM=$(CURDIR)/$(VENV)/bin/ninja \
	  -DCMAKE_BUILD_TYPE=Release -DDRONUMENT_BUILD_TESTS=ON >/dev/null
	$(VENV)/bin/cmake --build $(CPP_BUILD) -j2
	@touch $@

demo: setup
	$(VENV)/bin/dronument demo -o out/demo

test-cpp: $(STAMPS)/cpp
	cd $(CPP_BUILD) && ../../$(VENV)/bin/ctest --output-on-failure -j2

test-python: setup
	$(PY) -m pytest

CPP_FILES = $$(find cpp bindings tests/cpp -name '*.hpp' -o -name '*.cpp')
PY_DIRS := python tests examples bench notebooks fuzz

lint: $(STAMPS)/venv
	$(VENV)/bin/ruff check $(PY_DIRS)
	$(VENV)/bin/ruff format --check $(PY_DIRS)
	clang-format --dry-run -Werror $(CPP_FILES)

test: setup lint test-cpp test-python

BENCH_BASELINES := rotorpy==3.0.0 osqp==1.1.3

bench: setup
	$(PY) -m pip install -q $(BENCH_BASELINES)
	$(PY) bench/run.py --output bench/results.json

# The closed-loop flights and the fault campaign (about 5 and 12 minutes on 2 cores).
campaigns: setup
	$(VENV)/bin/dronument fly-campaign -o bench/closed_loop --flights 100 --gust-flights 30
	$(VENV)/bin/dronument faults -o bench/faults

FUZZ_SECONDS ?= 60
FUZZ_TARGETS ?=
FUZZ_SEED ?= 0

# Seeded mutation fuzzing of every reader (see fuzz/README.md); failing inputs land in
# fuzz/regressions/, which the tests replay. FUZZ_TARGETS=bt,dmap picks targets.
fuzz: setup
	$(PY) fuzz/run.py --seconds $(FUZZ_SECONDS) --seed $(FUZZ_SEED) $(if $(FUZZ_TARGETS),--targets $(FUZZ_TARGETS))

format: $(STAMPS)/venv
	$(VENV)/bin/ruff format $(PY_DIRS)
	clang-format -i $(CPP_FILES)

clean:
	rm -rf build $(STAMPS) out
