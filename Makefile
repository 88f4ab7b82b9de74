# The two front-door commands: `make run` (the main job) and `make test` (the checks).
# Each sets itself up on a fresh machine: it creates .venv when missing and installs twolip into it.
PYTHON ?= python3
VENV ?= .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.twolip-installed

.PHONY: test run lint typecheck unit slow bench clean browser

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[dev,fcn]'
	touch $(STAMP)

test: $(STAMP) browser lint typecheck unit

# The report test loads the HTML report in headless Chromium (Debian's package).
browser:
	@command -v chromium >/dev/null 2>&1 || command -v chromium-browser >/dev/null 2>&1 || \
	  { echo "installing chromium for the browser test"; \
	    (apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium >/dev/null) || \
	    echo "warning: chromium could not be installed; the browser test will be skipped"; }

lint: $(STAMP)
	$(BIN)/ruff check src tests benchmarks scripts
	$(BIN)/ruff format --check src tests benchmarks scripts

typecheck: $(STAMP)
	$(BIN)/mypy

unit: $(STAMP)
	$(BIN)/pytest -q -m "not slow"

slow: $(STAMP)
	$(BIN)/pytest -q -m slow

run: $(STAMP)
	$(BIN)/twolip run

bench: $(STAMP)
	$(BIN)/python benchmarks/bench_games.py

clean:
	rm -rf $(VENV) build dist src/*.egg-info .pytest_cache .mypy_cache .ruff_cache
