# mtaps: every target bootstraps .venv from nothing (venv, install, FMU build) first. The
# development install is mtaps[sim,test,dist]; the rig PC installs only mtaps (see README).
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
MTAPS  := $(VENV)/bin/mtaps
STAMP  := $(VENV)/.mtaps-installed
FMU_DIR := build/fmus
FMU_STAMP := $(FMU_DIR)/.built
# Crane.fmu bundles the crane's Python code (fmus/crane/build.py PROJECT_MODULES) besides fmus/.
FMU_SOURCES := $(shell find fmus -name '*.c' -o -name '*.h' -o -name '*.toml' -o -name '*.py' | grep -v __pycache__) \
	$(wildcard exudyn_model/*.py) orchestrator/component.py orchestrator/signals.py

.PHONY: setup demo test test-fast test-slow lint bench mutation clean

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[sim,test,dist,osp]'
	touch $@

$(FMU_STAMP): $(STAMP) $(FMU_SOURCES)
	$(MTAPS) build-fmus --out $(FMU_DIR)
	touch $@

setup: $(FMU_STAMP)

# The paper's Table 4, condition 1 (rig, regular payload), without and with the tension law;
# the lift as a picture (the rig's slender beam in the ASPD, Table 5 condition 1, the first
# 30 s without and with the tension law side by side in results/demo/compare.gif); then every
# paper scenario side by side with the paper's tables, with the positioning controller's
# column and the bound (mtaps bound) of every case that has one.
demo: setup
	$(MTAPS) run scenarios/rig/condition_1_regular_off.toml scenarios/rig/condition_1_regular_mtas.toml \
		--out results/demo --plot --fmus $(FMU_DIR)
	$(MTAPS) run scenarios/paper/table5_condition_1_without.toml scenarios/paper/table5_condition_1_with.toml \
		--out results/demo/aspd --stop 30 --record-geometry --fmus $(FMU_DIR)
	$(MTAPS) animate results/demo/aspd/table5_condition_1_without results/demo/aspd/table5_condition_1_with \
		--out results/demo/compare.gif
	$(MTAPS) tables --out results/tables --fmus $(FMU_DIR) --bound

lint: $(STAMP)
	$(VENV)/bin/ruff check .

# Fast suite, then the slow paper-reproduction suite (pytest exit 5 = no slow tests yet).
test: setup lint
	MTAPS_FMU_DIR=$(FMU_DIR) $(PY) -m pytest -m "not slow" -q
	MTAPS_FMU_DIR=$(FMU_DIR) $(PY) -m pytest -m slow -q tests/paper || [ $$? -eq 5 ]

bench: setup
	$(PY) bench/fmu_step.py --fmus $(FMU_DIR)
	$(PY) bench/plant_step.py
	$(PY) bench/cosim_step.py --fmus $(FMU_DIR)
	$(PY) bench/tables_workers.py --fmus $(FMU_DIR)
	$(PY) bench/gateway_loop.py --fmus $(FMU_DIR)

# Mutation score (not CI; 53 min on 2 quiet cores): Python modules by mutmut, then the
# hand-written C mutants of the FMUs. Reports in build/mutation.
mutation: setup
	$(PY) -m pip install --quiet -e '.[sim,test,dist,osp,mutation]'
	$(PY) bench/mutation.py --fmus $(FMU_DIR) --out build/mutation; py=$$?; \
	$(PY) bench/c_mutants.py --fmus $(FMU_DIR) --out build/mutation/c_mutants.json \
		--work build/mutation/c; c=$$?; exit $$(( py || c ))

clean:
	rm -rf build $(VENV) .pytest_cache .ruff_cache .hypothesis
