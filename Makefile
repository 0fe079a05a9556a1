# NavHealth — every target does its own set-up on a fresh machine (creates .venv, installs).
SHELL := /bin/bash
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed-stamp
OUT ?= var/demo
# make test's worker processes (pytest-xdist, one test file per worker: some files share state
# between their tests through module fixtures); the suite is half waiting on servers and pools
TEST_WORKERS ?= 2

.PHONY: run test bench bench-pages validate validate-real soak lint install clean clean-numba e2e-deps e2e-deps-auto

$(STAMP): pyproject.toml
	@test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[dev]'
	$(PY) -m navhealth.warmup  # numba caches built now, not on the first analysis
	@touch $(STAMP)

install: $(STAMP)

## run: the product: migrate the database, seed the demo (idempotent), serve on 127.0.0.1:8000
## (the demo fleet, 6 tails x 15 flights, is uploaded through the API while the server runs;
##  resumable: a second run reuses the data; `navhealth demo` seeds the small demo alone)
run: $(STAMP)
	$(PY) -m navhealth.dashboard.demo_fleet run --host 127.0.0.1 --port 8000

## e2e-deps: Debian's Chromium for the browser tests (tests/e2e), installed only when missing
e2e-deps:
	@test -x /usr/bin/chromium || (apt-get update && apt-get install -y chromium)

# Chromium for the browser tests when it is absent and this user can install it (root with
# apt-get); otherwise a note, and the browser tests skip with the reason (CI fails instead).
e2e-deps-auto:
	@if [ -x /usr/bin/chromium ]; then :; \
	elif [ "$$(id -u)" = 0 ] && command -v apt-get >/dev/null; then \
	  echo "make test: installing Debian's Chromium for the browser tests"; \
	  (apt-get update -qq && apt-get install -y -qq chromium >/dev/null) \
	    || echo "make test: Chromium could not be installed; the browser tests will skip"; \
	else echo "make test: /usr/bin/chromium is absent and this user cannot install it;" \
	  "the browser tests will skip (enable them with: sudo make e2e-deps)"; fi

## test: static checks, then the test suite (installs Chromium for the browser tests as root)
test: $(STAMP) e2e-deps-auto
	$(VENV)/bin/ruff check backend tests
	$(VENV)/bin/lint-imports
	@$(PY) -m pytest -q -n $(TEST_WORKERS) --dist loadfile --durations=25; rc=$$?; \
	if [ ! -x /usr/bin/chromium ]; then echo; \
	  echo "make test: the browser tests (tests/e2e) were SKIPPED: /usr/bin/chromium is absent."; \
	  echo "make test: enable them with: sudo make e2e-deps"; fi; exit $$rc

## bench: speed targets, each printed against a baseline measured in the same run
bench: $(STAMP)
	@if [ -z "$$NAVHEALTH_TEST_DATABASE_URL" ] && command -v pg_isready >/dev/null \
	    && pg_isready -q -h 127.0.0.1 -p 5432; then \
	  export NAVHEALTH_TEST_DATABASE_URL="postgresql+psycopg://postgres@127.0.0.1:5432/test"; fi; \
	$(PY) tests/benchmarks/run.py

## bench-pages: the dashboard's page loads in Chromium alone (aircraft page of 200 flights, a 1 h
## flight; seeded once through the upload API into var/bench-pages/, reused afterwards)
bench-pages: $(STAMP)
	$(PY) tests/benchmarks/run.py pages

## validate: long Monte-Carlo validations; rewrites docs/validation.md
validate: $(STAMP)
	$(PY) tests/validation/run.py --write docs/validation.md

## validate-real: the cycle on the real logs in ../shared/data; rewrites docs/validation-real.md
validate-real: $(STAMP)
	$(PY) tests/validation_real/run.py --write docs/validation-real.md

## soak: issue 16's statistical reliability runs (damaged-log corpus, load, kills; <= 30 min);
## rewrites the generated part of docs/reliability.md (PostgreSQL too when 127.0.0.1:5432 answers)
soak: $(STAMP)
	$(PY) tests/soak/run.py --write docs/reliability.md

lint: $(STAMP)
	$(VENV)/bin/ruff check backend tests
	$(VENV)/bin/ruff format --check backend tests
	$(VENV)/bin/mypy backend/navhealth/kinematics backend/navhealth/estimation backend/navhealth/diagnostics \
	    backend/navhealth/flightlog backend/navhealth/simulation backend/navhealth/sensor_model.py \
	    backend/navhealth/cycle.py backend/navhealth/series.py
	$(VENV)/bin/lint-imports

clean: clean-numba
	rm -rf $(VENV) var .pytest_cache

# numba's on-disk caches (a kernel's cache does not notice edits to the kernels it calls)
clean-numba:
	find backend -name '*.nbi' -delete -o -name '*.nbc' -delete
