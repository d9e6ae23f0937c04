# Set-up and the two Quick-start commands. Each target creates .venv if it is missing.
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed

.PHONY: demo test bench thresholds sweep clean

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[test]'
	touch $(STAMP)

## Plan the parallel-wall transition, check the plan, execute it on the emulated robot (servos +
## simulated body, in-process, in lockstep: deterministic), write the event log and the rerun recordings
## of the plan and the run. Without --lockstep the same run goes on the wall clock (README).
demo: $(STAMP)
	mkdir -p out
	$(BIN)/silvia plan parallel-wall -o out/parallel-wall.plan.yaml
	$(BIN)/silvia verify out/parallel-wall.plan.yaml
	$(BIN)/silvia show out/parallel-wall.plan.yaml -o out/parallel-wall.plan.rrd
	$(BIN)/silvia run out/parallel-wall.plan.yaml --emulate --lockstep --yes --log out/parallel-wall.run.jsonl --record out/parallel-wall.run.rrd

## The whole test suite (what .ci/run calls).
test: $(STAMP)
	$(BIN)/python -m pytest -q

## Benchmarks (not part of the tests: timings on shared machines are noisy).
bench: $(STAMP)
	$(BIN)/python scripts/bench_planner.py
	$(BIN)/python scripts/bench_bus.py
	$(BIN)/python scripts/bench_stream.py
	$(BIN)/python scripts/bench_sweep.py

## The map of contact sequences of the parallel wall on a local Dask cluster (docs/planner.md,
## "Map of contact sequences"): out/sweep/sweep.csv and out/sweep/sweep.png.
sweep: $(STAMP)
	mkdir -p out/sweep
	$(BIN)/silvia sweep parallel-wall --s-mu 1.1:7.7:12 --s-tau 0.6:9.6:16 --starts 4 --workers 2 -o out/sweep --force

## The measured phase thresholds of the paper's sequences and max||J^T||_inf of the geometry.
thresholds: $(STAMP)
	$(BIN)/python scripts/phase_thresholds.py
	$(BIN)/python scripts/max_jt.py

clean:
	rm -rf $(VENV) out .pytest_cache
