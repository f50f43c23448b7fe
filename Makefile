# Quick start: `make run` (ground station at http://127.0.0.1:8000) and `make test`.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
RUN_STAMP := $(VENV)/.run-installed
TEST_STAMP := $(VENV)/.test-installed

.PHONY: run test test-fast test-wheel bench lint format clean

$(PY):
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip

# The compiled kernels of a flight's tick are built once, here, and kept on disk: a
# minute of simulated flight calls each of them (about 30 s the first time), so that
# neither the first flight nor the first test waits for the compiler.
WARM_KERNELS := $(VENV)/bin/gcs fly paper_mission --duration 60 > /dev/null

$(RUN_STAMP): pyproject.toml constraints.txt | $(PY)
	$(PY) -m pip install --quiet -c constraints.txt -e .
	$(WARM_KERNELS)
	touch $@

$(TEST_STAMP): pyproject.toml constraints.txt | $(PY)
	$(PY) -m pip install --quiet -c constraints.txt -e '.[test]'
	$(WARM_KERNELS)
	touch $@ $(RUN_STAMP)

run: $(RUN_STAMP)
	$(VENV)/bin/gcs serve --host 127.0.0.1 --port 8000

test: $(TEST_STAMP)
	bash scripts/ensure-test-system-deps
	$(VENV)/bin/ruff check .
	$(VENV)/bin/ruff format --check .
	$(VENV)/bin/lint-imports
	$(VENV)/bin/mypy
	@# Two processes for the tests that keep no wall-clock pace, then the paced ones
	@# alone (a MAVLink or browser flight beside another test's CPU work would
	@# measure the machine); both parts always run, and either failing fails.
	$(VENV)/bin/pytest -n 2 --dist loadfile -m "not realtime"; a=$$?; \
	$(VENV)/bin/pytest -m realtime; b=$$?; \
	test $$a -eq 0 -a $$b -eq 0

# The built wheel in a fresh venv (also part of `make test`, as a slow test).
test-wheel: $(TEST_STAMP)
	$(VENV)/bin/pytest tests/test_wheel.py

test-fast: $(TEST_STAMP)
	$(VENV)/bin/pytest -n 2 -m "not slow and not browser and not jsbsim"

bench: $(RUN_STAMP)
	$(VENV)/bin/gcs bench planner
	$(VENV)/bin/gcs bench flight
	$(VENV)/bin/gcs bench server

lint: $(TEST_STAMP)
	$(VENV)/bin/ruff check .
	$(VENV)/bin/ruff format --check .
	$(VENV)/bin/lint-imports
	$(VENV)/bin/mypy

format: $(TEST_STAMP)
	$(VENV)/bin/ruff format .
	$(VENV)/bin/ruff check --fix .

clean:
	rm -rf $(VENV) build dist *.egg-info .pytest_cache
