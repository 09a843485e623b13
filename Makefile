# Every target creates .venv from nothing when it is missing.
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: venv demo test test-deps lint typecheck unit figures screenshot bench sweep-report clean

venv: $(STAMP)

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PY) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip
	$(BIN)/python -m pip install -q -e '.[dev]'
	@# the batch guidance kernel and the world's step compiled once here (numba caches them
	@# in services/guidance/ and sim_world/__pycache__), not by the first run or test
	$(BIN)/python -c "from services.guidance.batch import load_kernel; load_kernel()"
	$(BIN)/python -c "from sim_world.world import load_step_kernel; load_step_kernel()"
	touch $(STAMP)

lint: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .

typecheck: $(STAMP)
	$(BIN)/mypy

# The real clients the viewer's tests drive (tests/js: a Foxglove WebSocket client, Foxglove's
# published schemas, playwright-core) and Debian's chromium. Without npm, or without root for
# apt-get, it says so and those tests skip with the reason.
JS := tests/js
JS_STAMP := $(JS)/node_modules/.installed

test-deps: $(JS_STAMP)
	@test -x /usr/bin/chromium || { \
	  if [ "$$(id -u)" = 0 ] && command -v apt-get >/dev/null; then \
	    apt-get update -q && DEBIAN_FRONTEND=noninteractive apt-get install -y -q chromium; \
	  else echo "test-deps: chromium missing and apt-get not usable here: browser tests will skip"; fi; }

$(JS_STAMP): $(JS)/package.json $(JS)/package-lock.json
	@if command -v npm >/dev/null; then \
	  cd $(JS) && npm ci --no-audit --no-fund && touch node_modules/.installed; \
	else echo "test-deps: npm missing: the Foxglove client and browser tests will skip"; fi

# The whole suite, the slow tests included (plain `pytest` leaves those out).
test: lint typecheck test-deps
	$(BIN)/python -m pytest -q -m "slow or not slow"

unit: $(STAMP)
	$(BIN)/python -m pytest -q -m "not e2e"

demo: $(STAMP)
	$(BIN)/python -m services.launch.demo

figures: $(STAMP)
	$(BIN)/python -m services.plot.figures docs/img

# docs/img/view.png: the viewer's page during a run, taken by headless chromium.
screenshot: $(STAMP) test-deps
	$(BIN)/python -m tests.support.view_screenshot docs/img/view.png

bench: $(STAMP)
	$(BIN)/pursuit bench sim

# The paper-claims study (2040 headless runs on every local core; resumes where it stopped),
# then its tables and figures into docs/sweep-report.md, docs/img/ and the README.
sweep-report: $(STAMP)
	$(BIN)/pursuit sweep run sweeps/paper-claims.yaml --out out/paper-claims --resume
	$(BIN)/pursuit sweep report out/paper-claims -o docs/sweep-report.md --figures docs/img --readme README.md

clean:
	rm -rf $(VENV) out .pytest_cache .mypy_cache .ruff_cache
