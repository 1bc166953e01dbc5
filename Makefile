PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed
TEST_STAMP := $(VENV)/.installed-test
LINT_STAMP := $(VENV)/.installed-lint
KERNELS := $(VENV)/.kernels
export RERUN_ANALYTICS := 0
export MUJOCO_GL := disable
# Python writes the bytecode of what it imports into the venv (pip does not compile it:
# --no-compile below); without the cache every test's child process would compile the
# same modules again
unexport PYTHONDONTWRITEBYTECODE

.PHONY: setup run test bench lint mutation clean

# the venv with the test extras too (CONTRACT.md section 6); `make run` and `make bench`
# install only what running needs, `make test` the test extras, `make lint` ruff
# (docs/install.md)
setup: $(KERNELS) $(TEST_STAMP)

# --no-compile: Python compiles what it imports on first use; byte-compiling every file
# of every package up front (Ray's alone are thousands) was a third of the install
$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --no-compile -e .
	touch $(STAMP)

# pytest, xdist, hypothesis, ruff, Ray (the tests of the Ray backend)
$(TEST_STAMP): $(STAMP)
	$(PY) -m pip install --quiet --no-compile -e '.[test]'
	touch $(TEST_STAMP)

$(LINT_STAMP): $(STAMP)
	$(PY) -m pip install --quiet --no-compile -e '.[lint]'
	touch $(LINT_STAMP)

# numba's kernels compiled once into their cache, so that the first run is as fast as
# the second (numba recompiles a kernel by itself when its source changes).
$(KERNELS): $(STAMP)
	$(PY) scripts/build_kernel_cache.py
	touch $(KERNELS)

run: $(KERNELS)
	$(PY) scripts/run_dynamic.py $(ARGS)

# the suite spread over the machine's cores (pytest-xdist): most tests run the CLI in a
# child process, so two cores take about half the time of one
test: setup
	$(PY) -m pytest -n auto --maxprocesses 8 --dist worksteal

# the benchmarks need nothing beyond running (OMPL is a dependency; Ray only for
# psomfb-bench --backend ray and scripts/bench_ray.py: pip install -e '.[ray]')
bench: $(KERNELS)
	$(PY) scripts/bench_all.py

lint: $(LINT_STAMP)
	$(VENV)/bin/ruff check .

mutation: setup
	$(PY) -m pip install --quiet "mutmut>=3.3"
	rm -rf mutants
	NUMBA_DISABLE_JIT=1 $(VENV)/bin/mutmut run; $(VENV)/bin/mutmut results | grep -c survived

clean:
	rm -rf $(VENV) logs/*.rrd logs/*.json logs/bench
