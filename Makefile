# Copyright 2026 xdrr_ros authors. Apache-2.0.
# make setup | demo | session | test | bench       (everything runs in .venv through tools/venv_exec.sh)
SHELL := /bin/bash
RUN := tools/venv_exec.sh
PYTEST_ARGS ?=
BENCHES := $(sort $(wildcard bench/*.py))

.PHONY: setup demo session test bench

setup:
	bash tools/setup_env.sh

demo: setup
	$(RUN) xdrr demo

# the main job through the ROS nodes: replay bags/phantom_seed7 -> translator -> registration, record to runs/
session: setup
	$(RUN) xdrr session

# DDS isolation: localhost discovery here; test/conftest.py also gives each run its own ROS_DOMAIN_ID.
# Any failure fails the target, and so does collecting no tests (pytest exit code 5).
test: setup
	@rc=0; ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST $(RUN) python -m pytest test -q $(PYTEST_ARGS) || rc=$$?; \
	if [ $$rc -eq 5 ]; then echo "make test: pytest collected no tests" >&2; fi; exit $$rc

bench: setup
	$(RUN) pip install -q --no-deps -r requirements-bench.txt
	@if [ -z "$(BENCHES)" ]; then echo "no benchmarks in bench/"; exit 1; fi
	@set -e; for b in $(BENCHES); do echo "== $$b"; $(RUN) python "$$b"; done
