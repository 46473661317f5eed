# massgrade: `make run` runs the built-in default experiment, `make test` the tests.
# Each target creates the virtual environment .venv on first use.
PYTHON ?= python3
VENV ?= .venv
PY := $(VENV)/bin/python
RUN_DIR ?= runs/default

.PHONY: run test bench bench-quick clean

$(VENV)/.installed: pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[test]'
	touch $@

run: $(VENV)/.installed
	$(VENV)/bin/massgrade run --out $(RUN_DIR)

test: $(VENV)/.installed
	$(PY) -m pytest -q

# bench-quick: analysis time against loop time of a 200-truck, 30-minute run (its last line:
# analysis trucks=200 sim_s=1800 loop_s=… analysis_s=… ratio=…).
bench-quick: $(VENV)/.installed
	$(PY) -m runner.bench.analysis

# bench: loop and estimator speed (ratios against baselines in the same run), batch speed-up on
# 1 vs 2 workers, and the peak memory of a 1 h, 500-truck run (several minutes in all).
bench: $(VENV)/.installed
	$(PY) -m runner.bench.loop
	$(PY) -m runner.bench.batch
	$(PY) -m runner.bench.memory

clean:
	rm -rf $(VENV) runs .pytest_cache
