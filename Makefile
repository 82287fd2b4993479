# Quick start: `make demo` (the main job) and `make test` (the tests).
# Each creates .venv and installs everything on first use.
PYTHON ?= $(shell command -v python3.11 || command -v python3)
VENV := .venv
PY := $(VENV)/bin/python
PKGS := udv_model udv_msgs_py udv_steering_ctrl udv_walking_ctrl udv_sim_bridge udv_supervisor
STAMP := $(VENV)/.installed

.PHONY: venv demo test bench lint clean

venv: $(STAMP)

$(STAMP): requirements.txt $(foreach p,$(PKGS),src/$(p)/setup.py src/$(p)/package.xml)
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip setuptools wheel
	$(PY) -m pip install --quiet -r requirements.txt
	$(PY) -m pip install --quiet --no-deps --no-build-isolation $(foreach p,$(PKGS),-e src/$(p))
	touch $(STAMP)

# The mission through the node graph, recorded, then the report of that bag.
demo: $(STAMP)
	@bag=bags/$$(date +%Y%m%d_%H%M%S)_mission; \
	$(VENV)/bin/udv launch mission --record $$bag && \
	$(VENV)/bin/udv report $$bag --out $$bag.report

test: $(STAMP)
	$(PY) -m pytest

# Peer libraries for the comparison only (requirements-bench.txt says why --no-deps).
# BENCH_ARGS=--quick for a smoke run.
bench: $(STAMP) requirements-bench.txt
	$(PY) -m pip install --quiet --no-deps -r requirements-bench.txt
	$(PY) -m udv_supervisor.bench $(BENCH_ARGS)

# Unused imports and names, undefined names (pyflakes, requirements-lint.txt).
lint: $(STAMP) requirements-lint.txt
	$(PY) -m pip install --quiet -r requirements-lint.txt
	$(PY) -m pyflakes src tests

clean:
	rm -rf $(VENV) build install log
