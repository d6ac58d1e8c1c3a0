# legid: the README's two commands are `make run` and `make test`; the rest are their parts.
PYTHON ?= python3
VENV ?= .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: run test test-quick env lint typecheck bench bench-quick record-shipped clean

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[test,report,dask]'
	touch $(STAMP)

env: $(STAMP)

# The main job on the embedded default: analyze the shipped recording of paper16.
run: $(STAMP)
	$(BIN)/legid-analyze recordings/paper16_hang.mcap --json out/paper16_hang.json --force

# Lint, type-check and run every test (two workers: one per core of the machines it runs on).
test: $(STAMP) lint typecheck
	$(BIN)/python -m pytest -q -n 2

# The quick inner loop: every test but the slow ones, on two workers.
test-quick: $(STAMP)
	$(BIN)/python -m pytest -q -n 2 -m "not slow"

lint: $(STAMP)
	$(BIN)/ruff check legid recorder tests benchmarks

typecheck: $(STAMP)
	$(BIN)/mypy

bench: $(STAMP)
	$(BIN)/python -m benchmarks --all

bench-quick: $(STAMP)
	$(BIN)/python -m benchmarks --quick

# Re-make the shipped recordings (the exact commands are in recordings/README.md).
record-shipped: $(STAMP)
	$(BIN)/legid-record --scenario hang --profile ideal --seed 1 --duration 4 --out recordings/paper16_hang.mcap --force
	$(BIN)/legid-record --scenario hang --profile realistic --seed 1 --duration 4 --out recordings/paper16_hang_realistic.mcap --force

clean:
	rm -rf $(VENV) out .pytest_cache .mypy_cache .ruff_cache
