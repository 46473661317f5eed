# massgrade: `make run` runs the built-in default experiment, `make test` the tests.
# Each target creates the virtual environment .venv on first use.
PYTHON ?= python3
VENV ?= .venv
PY := $(VENV)/bin/python
RUN_DIR ?= runs/default

.PHONY: run test test-fast soak bench clean

$(VENV)/.installed: pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[test]'
	touch $@

run: $(VENV)/.installed
	$(VENV)/bin/massgrade run --out $(RUN_DIR)

test: $(VENV)/.installed
	$(PY) -m pytest -q

# test-fast: the tests that start no SUMO and take less than ~20 s each (markers in pyproject.toml).
test-fast: $(VENV)/.installed
	$(PY) -m pytest -q -m "not slow and not sumo"

# soak: 500 trucks for 2 simulated hours with faults on every sensor, checked on every step (long).
soak: $(VENV)/.installed
	$(PY) -m runner.bench.soak --trucks 500 --duration-s 7200

# bench: loop and estimator speed (ratios against baselines in the same run), batch speed-up on
# 1 vs 2 workers, and the peak memory of a 1 h, 500-truck run (several minutes in all).
bench: $(VENV)/.installed
	$(PY) -m runner.bench.loop
	$(PY) -m runner.bench.batch
	$(PY) -m runner.bench.memory

clean:
	rm -rf $(VENV) runs .pytest_cache
