# Every target bootstraps its own virtual environment on a fresh machine.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python

.PHONY: install smoke test train sweep report rollout bench scripted transfer figures
TASK ?= blockfit
METHOD ?= exp-single
SEEDS ?= 8

install: $(VENV)/.installed

$(VENV)/.installed: pyproject.toml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q -e '.[dev]'
	touch $@

# Both tiers are mostly XLA compiling, one program at a time per process: two processes
# (pytest-xdist) keep both of a 2-core machine's cores busy. The cold tier sends each
# test file to one worker (--dist loadfile), so that a module's shared programs compile
# once; each tier lists its slowest tests.
TEST_WORKERS ?= 2

smoke: install
	$(PY) -m pytest -q -m smoke -n $(TEST_WORKERS) --durations=10

test: smoke
	$(PY) -m pytest -q -m "not smoke" -n $(TEST_WORKERS) --dist loadfile --durations=20

train: install
	$(PY) -m train --task $(TASK) --method $(METHOD) --seeds $(SEEDS)

sweep: install
	$(PY) -m experiments.tables.sweep --task $(TASK) --seeds $(SEEDS) $(if $(METHODS),--methods $(METHODS)) $(if $(PRESET),--preset $(PRESET)) $(if $(JOBS),--jobs $(JOBS)) $(if $(RESULTS),--results $(RESULTS)) $(if $(EXECUTOR),--executor $(EXECUTOR))

report: install
	$(PY) -m experiments.tables.report $(if $(RESULTS),--results $(RESULTS) --out runs/report,--readme README.md) $(if $(PRESET),--preset $(PRESET))

rollout: install
	MUJOCO_GL=$${MUJOCO_GL:-egl} $(PY) -m experiments.pictures.rollout --task $(TASK) $(if $(RUN),--run $(RUN))

bench: install
	$(PY) -m experiments.speed.bench

scripted: install
	$(PY) -m experiments.probes.scripted --task $(TASK) --starts $(or $(STARTS),64) $(if $(SPLIT),--split $(SPLIT))

transfer: install
	$(PY) -m experiments.studies.transfer --task $(TASK) $(if $(RUN),--run $(RUN)) $(if $(EPISODES),--episodes $(EPISODES))

figures: install
	$(PY) -m experiments.pictures.figures
