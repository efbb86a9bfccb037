# Two entry points for a fresh clone:  `make run`  and  `make test`.
# Both create (or reuse) a virtual environment in .venv and install the project into it.
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed
WORLD  ?= testbed3
ARGS   ?=

CHROMIUM ?= /usr/bin/chromium

.PHONY: install run test test-fast bench clean browser

install: $(STAMP)

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --disable-pip-version-check -e '.[vision,ros2,test,sim]'
	touch $(STAMP)

run: $(STAMP)
	$(BIN)/hsi run --world $(WORLD) $(ARGS)

# On every core (pytest-xdist): tests are handed out one at a time, except those of one
# xdist_group (a module's expensive fixture, a run that two modules judge, the onboard
# deployments: one at a time), which one worker runs in a row. JOBS=0: all in one process.
JOBS   ?= auto
PYTEST := $(BIN)/python -m pytest -n $(JOBS) --dist loadgroup

test: $(STAMP) browser
	$(PYTEST) $(ARGS)

# The fast part alone (a developer's loop): everything but the tests marked slow (a second or
# more: separate processes, whole runs, the recorded summaries). CI runs `make test`: everything.
test-fast: $(STAMP)
	$(PYTEST) -m "not slow" $(ARGS)

# The console's browser test drives Debian's chromium (Playwright cannot download its own here).
# Installed when missing where we are root with apt (CI); elsewhere the test says why it skips.
browser:
	@test -x $(CHROMIUM) || { [ "$$(id -u)" = 0 ] && command -v apt-get >/dev/null \
	  && { apt-get update -qq && apt-get install -y -qq chromium >/dev/null; } \
	  || echo "make: could not install chromium: the console's browser test will be skipped"; }

bench: $(STAMP)   # every figure of docs/results.md: tables on stdout, JSON under runs/
	$(BIN)/python scripts/bench_sim.py
	$(BIN)/python scripts/bench_vision.py
	$(BIN)/python scripts/bench_recognition.py
	$(BIN)/python scripts/bench_transport.py
	$(BIN)/python scripts/bench_delay.py
	$(BIN)/python scripts/bench_tracker.py
	$(BIN)/python scripts/bench_console.py
	$(BIN)/python scripts/bench_security.py
	$(BIN)/python scripts/bench_lidar.py
	$(BIN)/python scripts/bench_safety.py
	$(BIN)/python scripts/bench_onnx.py
	$(BIN)/python scripts/bench_view.py
	$(BIN)/python scripts/bench_onboard.py
	$(BIN)/python scripts/bench_landmarks.py

clean:
	rm -rf $(VENV) runs .pytest_cache
