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
	$(PY) scripts/bench_planner.py
	$(PY) scripts/bench_loop.py
	$(PY) scripts/bench_stress.py
	$(PY) scripts/bench_stress.py --planner pso-mfb-global --out logs/bench_stress_global.json
	$(PY) scripts/bench_stress.py --planner pso-mfb --profile realistic \
		--out logs/bench_stress_realistic.json
	$(PY) scripts/bench_stress.py --planner pso-mfb-global --profile realistic \
		--out logs/bench_stress_global_realistic.json
	$(PY) scripts/bench_ablation.py
	$(PY) scripts/benchmark.py
	$(PY) scripts/benchmark.py --suites paper,cluttered,dynamic --worlds 24 --paper-seeds 3 \
		--seeds 1 --perceptions static --rungs ideal,realistic \
		--planners pso-mfb,mfb,pso-mfb-global,tangent-graph,oracle,ompl-bitstar \
		--out logs/bench/global.csv
	$(PY) scripts/benchmark.py --suites paper-dynamic,dynamic --paper-seeds 3 \
		--seeds 1 --perceptions static --rungs ideal,drive,sensors,latency,realistic \
		--planners pso-mfb,mfb,pso-mfb-global,oda-only,tangent-graph,oracle \
		--out logs/bench/ladder.csv

lint: setup
	$(VENV)/bin/ruff check .

mutation: setup
	$(PY) -m pip install --quiet "mutmut>=3.3"
	rm -rf mutants
	$(VENV)/bin/mutmut run; $(VENV)/bin/mutmut results | grep -c survived

clean:
	rm -rf $(VENV) logs/*.rrd logs/*.json
