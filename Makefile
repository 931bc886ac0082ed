# The two commands of the README: `make run` and `make test`.  Everything else supports them.
SHELL := /bin/bash
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
# The ASAM quality checker's OpenDRIVE bundle pins numpy < 2: a tool environment of its own,
# which the tests run it from (tests/exchange/qc.py, docs/exports.md).
QC_VENV := .venv-qc
QC_OPENDRIVE := asam-qc-opendrive==1.0.0

.PHONY: run test setup frontend lint bench clean system-deps

# Debian's Mosquitto is the broker `up` starts: installed here when missing (root or sudo).
run: setup frontend
	scripts/ensure-system-deps.sh mosquitto
	$(BIN)/troublemaker up

test: setup frontend system-deps
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .
	$(BIN)/mypy
	cd frontend && npm run lint && npm test
	$(BIN)/python -m pytest

bench: setup frontend
	mkdir -p bench
	$(BIN)/troublemaker bench planner --json bench/planner.json
	$(BIN)/troublemaker bench estop --json bench/estop.json
	$(BIN)/troublemaker bench bridge --participants 1000 --seconds 60 --json bench/bridge.json
	$(BIN)/python -m benchmarks.live_view --json bench/live_view.json
	$(BIN)/troublemaker bench table2 --json bench/table2.json
	$(BIN)/troublemaker bench campaign --runs 200 --workers 1,2 --json bench/campaign.json
	$(BIN)/troublemaker bench robustness --json bench/robustness.json

setup: $(STAMP)

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip install --quiet -e '.[dev]'
	test -x $(QC_VENV)/bin/python || $(PYTHON) -m venv $(QC_VENV)
	$(QC_VENV)/bin/pip install --quiet '$(QC_OPENDRIVE)'
	touch $(STAMP)

frontend: frontend/dist/index.html

frontend/node_modules/.package-lock.json: frontend/package-lock.json
	cd frontend && npm ci --no-audit --no-fund

frontend/dist/index.html: frontend/node_modules/.package-lock.json $(shell find frontend/src frontend/index.html -type f 2>/dev/null)
	cd frontend && npm run build

# Debian packages the tests need: chromium (browser tests), mosquitto (the broker) and
# docker-compose (compose config check).
system-deps:
	scripts/ensure-system-deps.sh

lint: setup
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .
	$(BIN)/mypy

clean:
	rm -rf $(VENV) $(QC_VENV) frontend/node_modules frontend/dist .troublemaker
