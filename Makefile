# NavHealth — every target does its own set-up on a fresh machine (creates .venv, installs).
SHELL := /bin/bash
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed-stamp
OUT ?= var/demo

.PHONY: run test bench validate lint install clean

$(STAMP): pyproject.toml
	@test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[dev]'
	@touch $(STAMP)

install: $(STAMP)

## run: simulate a demo flight and run the unified cycle on it (the service replaces this later)
run: $(STAMP)
	@mkdir -p $(OUT)
	$(VENV)/bin/navhealth simulate $(OUT)/demo-flight.zip --duration 1200 --seed 7 --truth
	$(VENV)/bin/navhealth validate $(OUT)/demo-flight.zip
	$(VENV)/bin/navhealth analyze $(OUT)/demo-flight.zip --json $(OUT)/demo-report.json \
	    --trajectory $(OUT)/demo-trajectory.csv
	@echo "demo output in $(OUT)/: demo-flight.zip, demo-report.json, demo-trajectory.csv"

## test: static checks, then the test suite
test: $(STAMP)
	$(VENV)/bin/ruff check backend tests
	$(VENV)/bin/lint-imports
	$(PY) -m pytest -q

## bench: speed targets, each printed against a baseline measured in the same run
bench: $(STAMP)
	$(PY) tests/benchmarks/run.py

## validate: long Monte-Carlo validations; rewrites docs/validation.md
validate: $(STAMP)
	$(PY) tests/validation/run.py --write docs/validation.md

lint: $(STAMP)
	$(VENV)/bin/ruff check backend tests
	$(VENV)/bin/ruff format --check backend tests
	$(VENV)/bin/mypy backend/navhealth/kinematics backend/navhealth/estimation \
	    backend/navhealth/flightlog backend/navhealth/simulation backend/navhealth/sensor_model.py
	$(VENV)/bin/lint-imports

clean:
	rm -rf $(VENV) var .pytest_cache
