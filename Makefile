# Quick start: `make demo` and `make test`. Each builds .venv once (a stamp file records it) and
# reinstalls only when pyproject.toml changes.
PYTHON ?= python3
VENV := .venv
STAMP := $(VENV)/.installed
BIN := $(VENV)/bin
# Tests use both cores unless told otherwise; set PYTEST_WORKERS=0 to run serially.
PYTEST_WORKERS ?= 2

.PHONY: demo test lint format bench venv clean

$(STAMP): pyproject.toml
	@test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip
	$(BIN)/python -m pip install -q -e '.[dev,plot,peers]'
	@touch $(STAMP)

venv: $(STAMP)

demo: $(STAMP)
	$(BIN)/cosyne-jax demo

# The notebooks run too (nbmake), shrunk by COSYNE_JAX_SMALL=1 to a few seeds each.
test: $(STAMP)
	COSYNE_JAX_SMALL=1 $(BIN)/python -m pytest -n $(PYTEST_WORKERS) -q --nbmake tests notebooks

lint: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .

format: $(STAMP)
	$(BIN)/ruff check --fix .
	$(BIN)/ruff format .

bench: $(STAMP)
	$(BIN)/python benchmarks/physics_throughput.py --json results/physics_throughput.json

clean:
	rm -rf $(VENV) .pytest_cache .ruff_cache *.egg-info
