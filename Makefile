# massgrade: `make run` runs the built-in default experiment, `make test` the tests, `make lint` ruff.
# Each target creates the virtual environment .venv on first use.
PYTHON ?= python3
VENV ?= .venv
PY := $(VENV)/bin/python
RUN_DIR ?= runs/default

.PHONY: run test test-fast test-long lint soak bench bench-quick clean

$(VENV)/.installed: pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[test]'
	touch $@

run: $(VENV)/.installed
	$(VENV)/bin/massgrade run --out $(RUN_DIR)

test: $(VENV)/.installed
	$(PY) -m pytest -q

# test-fast: the tests that start no SUMO, netconvert or other process and take seconds (markers in pyproject.toml).
test-fast: $(VENV)/.installed
	$(PY) -m pytest -q -m "not sumo and not slow"

# test-long: the runs of many minutes that `make test` leaves out (the full soak, 10,000 examples per reader).
test-long: $(VENV)/.installed
	$(PY) -m pytest -q -m long

# bench-quick: the estimators on every path (estimate, replay, live loop at N = 48 and 1000, imm_ckf
# against its filterpy twin), one line each, in a few minutes; the kernels' compile or cache load first.
# Its last line: analysis time against loop time of a 200-truck, 30-minute run (python -m runner.bench.analysis).
bench-quick: $(VENV)/.installed
	$(PY) -m runner.bench.quick

# lint: ruff with the rules of pyproject.toml's [tool.ruff]; it must report nothing.
lint: $(VENV)/.installed
	$(VENV)/bin/ruff check .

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
