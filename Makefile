# Quick start: `make run` (default case) and `make test` (default suite). Both create .venv if
# it is missing and install the package into it (editable, with the test extra).
PYTHON ?= python3
VENV   ?= .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.tbem-installed
OUT    ?= runs

.PHONY: install run test test-all bench clean

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)

$(STAMP): pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e ".[test]"
	@touch $(STAMP)

install: $(STAMP)

## run: the default jobs: the steady case (s/c = 4, 5 deg) and the default flapping run; prints where files went
run: $(STAMP)
	$(BIN)/tbem steady --span-over-chord 4 --alpha-deg 5 --out $(OUT)/steady --overwrite
	$(BIN)/tbem run studies/cases/screening.toml --out $(OUT)/default --overwrite

## test: the default suite (slow convergence runs excluded), under ~10 minutes on 2 cores
test: $(STAMP)
	$(BIN)/python -m pytest

## test-all: the default suite plus the @pytest.mark.slow convergence and validation runs
test-all: $(STAMP)
	$(BIN)/python -m pytest -m "slow or not slow"

## bench: kernel throughput, Taichi vs the NumPy reference, in one run
bench: $(STAMP)
	$(BIN)/python benchmarks/bench_kernels.py

clean:
	rm -rf runs .pytest_cache
