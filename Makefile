# Set-up and the two Quick-start commands. Each target creates .venv if it is missing.
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed

.PHONY: demo test bench clean

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[test]'
	touch $(STAMP)

## Plan the parallel-wall transition (and, once the executor lands, run it on the emulated bus).
demo: $(STAMP)
	mkdir -p out
	$(BIN)/silvia plan parallel-wall -o out/parallel-wall.plan.yaml
	$(BIN)/silvia verify out/parallel-wall.plan.yaml

## The whole test suite (what .ci/run calls).
test: $(STAMP)
	$(BIN)/python -m pytest -q

bench: $(STAMP)
	$(BIN)/python scripts/bench_planner.py
	$(BIN)/python scripts/bench_bus.py

clean:
	rm -rf $(VENV) out .pytest_cache
