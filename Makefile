# The two front-door commands: `make run` (the main job) and `make test` (the checks).
# Each sets itself up on a fresh machine: it creates .venv when missing and installs twolip into it.
PYTHON ?= python3
VENV ?= .venv
BIN := $(VENV)/bin
CORE_STAMP := $(VENV)/.twolip-core
DEV_STAMP := $(VENV)/.twolip-dev
# `make run` needs only the core package (no PyTorch); `make test` adds the dev tools, the FCN
# baseline's PyTorch and Dask (the cluster test), each stamp redone when pyproject.toml changes.

.PHONY: test run lint typecheck docs unit slow bench clean browser

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip

$(CORE_STAMP): pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install --quiet -e .
	touch $(CORE_STAMP)

# The tests pin PyTorch to the CPU build this machine class keeps on disk (the fcn extra itself
# takes any torch >= 2.2).
TORCH_PIN ?= torch==2.13.0

$(DEV_STAMP): pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install --quiet -e '.[dev,fcn,dask]' '$(TORCH_PIN)'
	touch $(DEV_STAMP) $(CORE_STAMP)

test: $(DEV_STAMP) browser lint typecheck docs unit

# The report test loads the HTML report in headless Chromium (Debian's package).
browser:
	@command -v chromium >/dev/null 2>&1 || command -v chromium-browser >/dev/null 2>&1 || \
	  { echo "installing chromium for the browser test"; \
	    (apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium >/dev/null) || \
	    echo "warning: chromium could not be installed; the browser test will be skipped"; }

lint: $(DEV_STAMP)
	$(BIN)/ruff check src tests benchmarks scripts examples suite studies
	$(BIN)/ruff format --check src tests benchmarks scripts examples suite studies

typecheck: $(DEV_STAMP)
	$(BIN)/mypy

# The docs site (mkdocs-material, API pages from the docstrings), built strictly: a broken link,
# a missing page or a stale generated page fails the build.
docs: $(DEV_STAMP)
	$(BIN)/python scripts/make_docs_pages.py --check
	NO_MKDOCS_2_WARNING=1 $(BIN)/mkdocs build --strict --quiet --site-dir build/site

unit: $(DEV_STAMP)
	$(BIN)/pytest -q -m "not slow"

slow: $(DEV_STAMP)
	$(BIN)/pytest -q -m slow

run: $(CORE_STAMP)
	$(BIN)/twolip run

bench: $(CORE_STAMP)
	$(BIN)/python benchmarks/bench_games.py

clean:
	rm -rf $(VENV) build dist src/*.egg-info .pytest_cache .mypy_cache .ruff_cache
