# Named tasks. Every target sets itself up on a fresh machine (Python 3.11 + network to PyPI).
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: help serve demo test lint bench warm clean

help:  ## list the tasks
	@grep -E '^[a-z]+:.*##' $(MAKEFILE_LIST) | sed -E 's/:.*## /\t/'

NODE_STAMP := static/node_modules/.installed

# numba's compiled kernels, warmed at set-up (`tipover warm-up`: every kernel, every signature the
# engine uses), so the first `make serve` / `make test` / `tipover analyze` compiles nothing. The
# cache (core/__pycache__, or NUMBA_CACHE_DIR) is keyed on each kernel file's content (numba 0.68):
# an edit to one warms again here. (NUMBA_CACHE_DIR, when set, must be the same at run time.)
KERNEL_SOURCES := $(shell grep -rl --include='*.py' -e 'numba.njit' core)
WARM_STAMP := $(VENV)/.kernels-warm

# the engine's C kernels (core/native/) are compiled by the install: an edit to one installs again
ENGINE_SOURCES := $(wildcard core/native/*.c core/native/*.h)

$(STAMP): pyproject.toml setup.py $(ENGINE_SOURCES) $(NODE_STAMP)
	test -x $(BIN)/python || $(PY) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip
	$(BIN)/python -m pip install -q -e '.[test]'
	$(BIN)/tipover warm-up
	touch $(STAMP) $(WARM_STAMP)

$(WARM_STAMP): $(STAMP) $(KERNEL_SOURCES)
	$(BIN)/tipover warm-up
	touch $(WARM_STAMP)

# the dashboard's front-end libraries (uPlot), from the npm registry, exactly as locked
$(NODE_STAMP): static/package.json static/package-lock.json
	npm ci --prefix static --no-audit --no-fund --loglevel=error
	touch $(NODE_STAMP)

serve: $(WARM_STAMP)  ## the service with embedded defaults (SQLite in ./data, workers, demo data); ARGS="--port 8001"
	$(BIN)/tipover serve $(ARGS)

demo: $(WARM_STAMP)  ## analyse the bundled thesis §5.4 example (q1 quintic, T = 0.5 s) with the CLI
	mkdir -p out
	$(BIN)/tipover analyze core/presets/examples/q1_quintic_T0.5.csv \
	    --out out/q1_quintic_T0.5_timeline.csv --summary out/q1_quintic_T0.5_summary.json
	@echo "timeline: out/q1_quintic_T0.5_timeline.csv  summary: out/q1_quintic_T0.5_summary.json"

test: $(WARM_STAMP)  ## the whole test suite, with the lint
	$(BIN)/ruff check .
	$(BIN)/python -m pytest

lint: $(STAMP)  ## ruff only
	$(BIN)/ruff check .

bench: $(WARM_STAMP)  ## engine benchmarks (numbers for bench/RESULTS.md)
	$(BIN)/python bench/bench_engine.py

warm: $(STAMP)  ## compile the numba kernels into their cache again (e.g. after changing NUMBA_CACHE_DIR)
	$(BIN)/tipover warm-up
	touch $(WARM_STAMP)

clean:  ## remove the virtualenv and outputs
	rm -rf $(VENV) out bench/data
