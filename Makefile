# Every target creates .venv from nothing when it is missing.
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: venv demo test lint typecheck unit figures bench sweep-report clean

venv: $(STAMP)

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PY) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip
	$(BIN)/python -m pip install -q -e '.[dev]'
	touch $(STAMP)

lint: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .

typecheck: $(STAMP)
	$(BIN)/mypy

# The whole suite, the slow tests included (plain `pytest` leaves those out).
test: lint typecheck
	$(BIN)/python -m pytest -q -m "slow or not slow"

unit: $(STAMP)
	$(BIN)/python -m pytest -q -m "not e2e"

demo: $(STAMP)
	$(BIN)/python -m services.launch.demo

figures: $(STAMP)
	$(BIN)/python -m services.plot.figures docs/img

bench: $(STAMP)
	$(BIN)/pursuit bench sim

# The paper-claims study (2040 headless runs on every local core; resumes where it stopped),
# then its tables and figures into docs/sweep-report.md, docs/img/ and the README.
sweep-report: $(STAMP)
	$(BIN)/pursuit sweep run sweeps/paper-claims.yaml --out out/paper-claims --resume
	$(BIN)/pursuit sweep report out/paper-claims -o docs/sweep-report.md --figures docs/img --readme README.md

clean:
	rm -rf $(VENV) out .pytest_cache .mypy_cache .ruff_cache
