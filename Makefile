PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed
export RERUN_ANALYTICS := 0
export MUJOCO_GL := disable

.PHONY: setup run test bench lint clean

setup: $(STAMP)

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[test]'
	touch $(STAMP)

run: setup
	$(PY) scripts/run_dynamic.py

test: setup
	$(PY) -m pytest

bench: setup
	$(PY) scripts/bench_planner.py
	$(PY) scripts/bench_loop.py
	$(PY) scripts/bench_stress.py
	$(PY) scripts/benchmark.py --no-progress

lint: setup
	$(VENV)/bin/ruff check .

clean:
	rm -rf $(VENV) logs/*.rrd logs/*.json
