PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed
export RERUN_ANALYTICS := 0
export MUJOCO_GL := disable

.PHONY: setup run test bench lint mutation clean

setup: $(STAMP)

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[test]'
	touch $(STAMP)

run: setup
	$(PY) scripts/run_dynamic.py $(ARGS)

test: setup
	$(PY) -m pytest

bench: setup
	$(PY) scripts/bench_all.py

lint: setup
	$(VENV)/bin/ruff check .

mutation: setup
	$(PY) -m pip install --quiet "mutmut>=3.3"
	rm -rf mutants
	$(VENV)/bin/mutmut run; $(VENV)/bin/mutmut results | grep -c survived

clean:
	rm -rf $(VENV) logs/*.rrd logs/*.json
