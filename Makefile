# Two entry points for a fresh clone:  `make run`  and  `make test`.
# Both create (or reuse) a virtual environment in .venv and install the project into it.
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed
WORLD  ?= testbed3
ARGS   ?=

.PHONY: install run test bench clean

install: $(STAMP)

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --disable-pip-version-check -e '.[vision,ros2,test]'
	touch $(STAMP)

run: $(STAMP)
	$(BIN)/hsi run --world $(WORLD) $(ARGS)

test: $(STAMP)
	$(BIN)/python -m pytest $(ARGS)

bench: $(STAMP)   # every figure of the README: tables on stdout, JSON under runs/
	$(BIN)/python scripts/bench_sim.py
	$(BIN)/python scripts/bench_vision.py
	$(BIN)/python scripts/bench_transport.py
	$(BIN)/python scripts/bench_delay.py
	$(BIN)/python scripts/bench_tracker.py

clean:
	rm -rf $(VENV) runs .pytest_cache
