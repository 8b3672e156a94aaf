# Every target bootstraps .venv on first use: a fresh clone needs only
# Python 3.11+, make and gcc.
PYTHON ?= $(shell command -v python3.11 || command -v python3)
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed
# The first qLogNEHVI call compiles a C++ extension into the user's cache (mobo/strategies/
# torch_extensions.py); set TORCH_EXTENSIONS_DIR to put it elsewhere.
export PIP_DISABLE_PIP_VERSION_CHECK := 1

STUDY_GRID ?= runs/grid
STUDY_MOBO ?= runs/mobo
WORKERS    ?= 1
# make sweep STRATEGY=<name>: any strategy of mobo.strategies.STRATEGIES, into runs/<name>.
STRATEGY   ?= mobo
STUDY      ?= runs/$(STRATEGY)
# CONFIG=<study.toml>: a study config for make sweep and make front (e.g. configs/conditioned.toml).
CONFIG     ?=
# make front: the controller for a mean test power of at most MAX_POWER watts.
MAX_POWER  ?= 3
# make repeat: R paired sweeps of each of STRATEGIES; REPLAY=<table> replays a dense table instead
# of training; EXECUTOR=ray ADDRESS=auto runs the trials on a Ray cluster.
STRATEGIES ?= grid,mobo
REPEATS    ?= 5
REPLAY     ?=
DENSE_ALPHAS ?= 41
DENSE_SEEDS  ?= 5
EXECUTOR   ?= local
ADDRESS    ?= auto
# make twin PLANT=aero2-2dof: the 2-DoF pitch-yaw twin under its LQI, into runs/twin-aero2-2dof.
PLANT      ?= aero2-1dof

.PHONY: help venv test test-fast lint twin baselines front fronts sweep sweep-grid sweep-mobo compare report benchmark bench repeat dense clean sweep-2dof

help:
	@echo "make twin         build + validate the FMU, run the 80 s validation profile under PID, plot"
	@echo "                  (PLANT=aero2-2dof: the 2-DoF twin under its LQI, runs/twin-aero2-2dof)"
	@echo "make baselines    the PID, LQI, NMPC and open-loop limit fronts on the test set (cached by plant)"
	@echo "make sweep-grid   the paper's 11-point grid over alpha (real PPO)"
	@echo "make sweep-mobo   the paper's MOBO sweep: 5 Sobol + 6 qLogNEHVI trials (real PPO)"
	@echo "make sweep-2dof   a short grid on the 2-DoF pitch-yaw plant (6 PPO trials, configs/2dof-short.toml)"
	@echo "make sweep        any strategy, STRATEGY=grid|grid-coarse|mobo|extremes|ols|mobo-extremes|conditioned (runs/<name>, CONFIG=study.toml)"
	@echo "make front        the whole job: sweep, PID + open-loop baselines, choice for MAX_POWER=3 W, datasheet, ONNX/FMU export, cosim (runs/front)"
	@echo "make compare      report (Table 1 + figures) from the grid and MOBO studies"
	@echo "make repeat       R paired sweeps per strategy, metrics with intervals (STRATEGIES=grid,mobo, REPEATS=5, REPLAY=table, EXECUTOR=ray)"
	@echo "make dense        train the dense replay table, 41 alpha x 5 seeds (real PPO, 205 trials)"
	@echo "make test         the whole test suite (slow end-to-end tests included)"
	@echo "make test-fast    the test suite without the slow tests"
	@echo "make bench        benchmark scripts (figures go to benchmarks/results/)"

$(STAMP): pyproject.toml constraints.txt
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install -q -U pip
	# CPU build of torch first, so nothing pulls the CUDA build (see constraints.txt).
	$(BIN)/pip install -q -c constraints.txt torch
	$(BIN)/pip install -q -c constraints.txt -e '.[dev,ray]'
	touch $@

venv: $(STAMP)

# Both use every core (pytest-xdist); the measured times are in the README.
test: $(STAMP)
	$(BIN)/python -m pytest -q -n auto

test-fast: $(STAMP)
	$(BIN)/python -m pytest -q -n auto -m "not slow"

lint: $(STAMP)
	$(BIN)/ruff check records twin rl mobo baselines tests benchmarks studies
	$(BIN)/ruff format --check records twin rl mobo baselines tests benchmarks studies

twin: $(STAMP)
	$(BIN)/python -m twin run --out runs/twin$(if $(filter-out aero2-1dof,$(PLANT)),-$(PLANT) --plant $(PLANT))

# The PID, LQI, NMPC and open-loop limit fronts of the built-in twin, scored on test-v1, cached
# by plant (a second run is instant): runs/baselines/<name>.json.
baselines: $(STAMP)
	$(BIN)/python -m baselines build --out runs/baselines

sweep: $(STAMP)
	$(BIN)/python -m mobo sweep --strategy $(STRATEGY) --study $(STUDY) --workers $(WORKERS) $(if $(CONFIG),--config $(CONFIG))

sweep-grid: $(STAMP)
	$(BIN)/python -m mobo sweep --strategy grid --study $(STUDY_GRID) --workers $(WORKERS)

sweep-mobo: $(STAMP)
	$(BIN)/python -m mobo sweep --strategy mobo --study $(STUDY_MOBO) --workers $(WORKERS)

# A short grid over the weight simplex on the 2-DoF pitch-yaw plant (docs/plant-2dof.md).
sweep-2dof: $(STAMP)
	$(BIN)/python -m mobo sweep --config configs/2dof-short.toml --study runs/2dof-short --workers $(WORKERS)

# The whole job in one command (docs/deploy.md, "One command"): the sweep of STRATEGY into STUDY
# (resumed), the pid-ff and open-loop baselines (cached), the choice under MAX_POWER, its
# datasheet, the best policy exported as ONNX and FMU and co-simulated: runs/front/front.md.
front: $(STAMP)
	$(BIN)/python -m deploy front --strategy $(STRATEGY) --study $(STUDY) --max-power $(MAX_POWER) --workers $(WORKERS) --out runs/front $(if $(CONFIG),--config $(CONFIG))

compare report: $(STAMP)
	$(BIN)/python -m mobo compare $(STUDY_GRID) $(STUDY_MOBO) --out runs/report $(if $(wildcard runs/baselines/*.json),--baselines $(wildcard runs/baselines/*.json))

repeat: $(STAMP)
	$(BIN)/python -m mobo repeat --strategies $(STRATEGIES) --repeats $(REPEATS) --workers $(WORKERS) --executor $(EXECUTOR) --address $(ADDRESS) $(if $(REPLAY),--replay $(REPLAY))

dense: $(STAMP)
	$(BIN)/python -m mobo dense --alphas $(DENSE_ALPHAS) --seeds $(DENSE_SEEDS) --study runs/dense --workers $(WORKERS) --executor $(EXECUTOR) --address $(ADDRESS)

# The quick benchmarks (a few minutes); the trial, sweep, Ray and replay
# benchmarks take longer and are run by hand (commands in docs/benchmarks.md).
bench benchmark: $(STAMP)
	$(BIN)/python benchmarks/bench_twin.py
	$(BIN)/python benchmarks/bench_env.py
	$(BIN)/python benchmarks/bench_ppo.py

clean:
	rm -rf fmus/build runs/twin .pytest_cache
