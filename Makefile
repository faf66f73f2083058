# Dronument: `make demo` and `make test` set everything up on a fresh Debian machine.
SHELL := /bin/bash
.DEFAULT_GOAL := help

PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMPS := .stamps
CPP_BUILD := build/cpp
SANITIZE_BUILD := build/cpp-sanitize
DEBIAN_PACKAGES := build-essential libeigen3-dev liboctomap-dev libpcl-dev libgtest-dev libnanoflann-dev clang-format
FUZZ_DEBIAN_PACKAGES := clang-14 libclang-rt-14-dev
FUZZ_CPP_BUILD := build/fuzz-cpp
PY_TOOLS := "scikit-build-core>=0.10" "pybind11>=2.12" "cmake>=3.18" ninja
SOURCES := $(shell find cpp bindings python -type f -not -path '*/__pycache__/*') CMakeLists.txt pyproject.toml
CPP_TEST_SOURCES := $(shell find tests/cpp -type f)

.PHONY: help setup demo test lint test-cpp test-sanitize test-sanitize-quick test-python bench campaigns fuzz fuzz-cpp format clean

help:
	@echo "make demo   set up, then run the demo on the default church (output in out/demo)"
	@echo "make test   set up, then lint and run the C++ tests (ctest, and the readers, map and localization tests again under ASan+UBSan) and the Python tests (pytest)"
	@echo "make test-sanitize  the C++ tests built with AddressSanitizer and UndefinedBehaviorSanitizer"
	@echo "make bench  set up, then run the benchmarks into bench/results.json"
	@echo "make campaigns  set up, then fly the closed-loop and fault campaigns into bench/"
	@echo "make fuzz   set up, then fuzz every reader for FUZZ_SECONDS each (default 60)"
	@echo "make fuzz-cpp  the C++ OctoMap reader under libFuzzer (clang) for FUZZ_SECONDS per format"

# Installs the Debian packages of $(1) that are missing (as root, or through sudo).
define apt_install
	@mkdir -p $(STAMPS)
	@missing=""; for p in $(1); do \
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
endef

$(STAMPS)/debian: Makefile
	$(call apt_install,$(DEBIAN_PACKAGES))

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

# The C++ tests again under AddressSanitizer and UndefinedBehaviorSanitizer (gcc's runtimes).
$(STAMPS)/cpp-sanitize: $(STAMPS)/venv $(SOURCES) $(CPP_TEST_SOURCES)
	$(VENV)/bin/cmake -S . -B $(SANITIZE_BUILD) -G Ninja -DCMAKE_MAKE_PROGRAM=$(CURDIR)/$(VENV)/bin/ninja \
	  -DCMAKE_BUILD_TYPE=Release -DCMAKE_CXX_FLAGS=-g1 -DDRONUMENT_SANITIZE=ON -DDRONUMENT_BUILD_TESTS=ON >/dev/null
	$(VENV)/bin/cmake --build $(SANITIZE_BUILD) -j2
	@touch $@

SANITIZE_ENV := ASAN_OPTIONS=detect_leaks=1:abort_on_error=1:strict_string_checks=1 \
  UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1 DRONUMENT_SOURCE_DIR=$(CURDIR)

test-sanitize: $(STAMPS)/cpp-sanitize
	cd $(SANITIZE_BUILD) && $(SANITIZE_ENV) ../../$(VENV)/bin/ctest --output-on-failure -j2

# What `make test` runs under the sanitizers: the tests of the code that takes outside input or
# indexes memory by it (file readers, octree and grids, ray casting, worlds, map preparation,
# sensors, localization, planning). `make test-sanitize` runs every C++ test.
SANITIZE_QUICK := test_octree_file test_occupancy_map test_distance_field test_ray_caster \
  test_world test_prep test_sensors test_localization test_planning

$(STAMPS)/cpp-sanitize-quick: $(STAMPS)/venv $(SOURCES) $(CPP_TEST_SOURCES)
	$(VENV)/bin/cmake -S . -B $(SANITIZE_BUILD) -G Ninja -DCMAKE_MAKE_PROGRAM=$(CURDIR)/$(VENV)/bin/ninja \
	  -DCMAKE_BUILD_TYPE=Release -DCMAKE_CXX_FLAGS=-g1 -DDRONUMENT_SANITIZE=ON -DDRONUMENT_BUILD_TESTS=ON >/dev/null
	$(VENV)/bin/cmake --build $(SANITIZE_BUILD) -j2 --target $(SANITIZE_QUICK)
	@touch $@

test-sanitize-quick: $(STAMPS)/cpp-sanitize-quick
	@for t in $(SANITIZE_QUICK); do \
	  echo "sanitized: $$t"; \
	  $(SANITIZE_ENV) $(SANITIZE_BUILD)/tests/cpp/$$t --gtest_brief=1 || exit 1; \
	done

test-python: setup
	$(PY) -m pytest

CPP_FILES = $$(find cpp bindings tests/cpp fuzz/cpp -name '*.hpp' -o -name '*.cpp')
PY_DIRS := python tests examples bench notebooks fuzz

lint: $(STAMPS)/venv
	$(VENV)/bin/ruff check $(PY_DIRS)
	$(VENV)/bin/ruff format --check $(PY_DIRS)
	clang-format --dry-run -Werror $(CPP_FILES)

test: setup lint test-cpp test-sanitize-quick test-python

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
fuzz: setup fuzz-cpp
	$(PY) fuzz/run.py --seconds $(FUZZ_SECONDS) --seed $(FUZZ_SEED) $(if $(FUZZ_TARGETS),--targets $(FUZZ_TARGETS))

$(STAMPS)/fuzz-debian: Makefile
	$(call apt_install,$(FUZZ_DEBIAN_PACKAGES))

# The C++ OctoMap reader coverage-guided by libFuzzer, with AddressSanitizer and
# UndefinedBehaviorSanitizer: one binary per format, seeded from fuzz/corpus and
# fuzz/regressions; what it finds is written to fuzz/regressions/<format>/ (replayed by ctest).
$(FUZZ_CPP_BUILD)/octree_%_fuzz: fuzz/cpp/octree_fuzz.cpp cpp/map/src/octree_file.cpp cpp/map/include/dronument/map/octree_file.hpp $(STAMPS)/fuzz-debian
	@mkdir -p $(FUZZ_CPP_BUILD)
	clang++-14 -std=c++17 -g -O1 -fsanitize=fuzzer,address,undefined -fno-sanitize-recover=all \
	  -DOCTREE_BINARY=$(if $(filter bt,$*),1,0) -Icpp/map/include \
	  fuzz/cpp/octree_fuzz.cpp cpp/map/src/octree_file.cpp -loctomap -loctomath -o $@

fuzz-cpp: $(FUZZ_CPP_BUILD)/octree_bt_fuzz $(FUZZ_CPP_BUILD)/octree_ot_fuzz
	@for f in bt ot; do \
	  mkdir -p $(FUZZ_CPP_BUILD)/corpus-$$f fuzz/regressions/$$f; \
	  echo "libFuzzer: octree .$$f for $(FUZZ_SECONDS) s"; \
	  $(FUZZ_CPP_BUILD)/octree_$${f}_fuzz -max_total_time=$(FUZZ_SECONDS) -timeout=10 -rss_limit_mb=2048 \
	    -seed=$$(( $(FUZZ_SEED) + 1 )) -print_final_stats=1 -artifact_prefix=fuzz/regressions/$$f/libfuzzer- \
	    $(FUZZ_CPP_BUILD)/corpus-$$f fuzz/corpus/$$f fuzz/regressions/$$f 2>&1 | grep -E "^(stat::|#[0-9]+ +DONE|==[0-9]+==|SUMMARY)" ; \
	  test $${PIPESTATUS[0]} -eq 0 || exit 1; \
	done

format: $(STAMPS)/venv
	$(VENV)/bin/ruff format $(PY_DIRS)
	clang-format -i $(CPP_FILES)

clean:
	rm -rf build $(STAMPS) out
