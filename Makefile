# The two commands a newcomer types: `make reproduce` and `make test`. Each bootstraps .venv itself.
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed-stamp
# The grids' launch (pipeline/launch.py): make reproduce LAUNCHER=slurm LAUNCHER_SET="partition=cpu" JOBS=32
LAUNCH  = $(if $(LAUNCHER),--launcher $(LAUNCHER)) $(if $(LAUNCHER_SET),--launcher-set $(LAUNCHER_SET)) \
          $(if $(JOBS),--jobs $(JOBS))

.PHONY: venv lock test test-fast lint format bench tensorboard mutation reproduce reproduce-ten-seeds reproduce-population-ten-seeds reproduce-quick reproduce-population safety drive clean

venv: $(STAMP)

# Re-installs when pyproject.toml or the lock changes; a fresh clone gets the venv on its first make call.
# pyproject.toml holds the supported ranges, requirements.lock the exact versions measured with.
$(STAMP): pyproject.toml requirements.lock
	@test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -c requirements.lock -e '.[dev]'
	@touch $(STAMP)

# Rewrite requirements.lock from what the venv has (after changing a range in pyproject.toml).
lock: $(STAMP)
	@{ sed -n '1,3p' requirements.lock; $(PY) -m pip freeze --exclude-editable | grep -iv '^dqn.btom'; } > requirements.lock.new
	@mv requirements.lock.new requirements.lock

# On every core (pytest-xdist); tests/conftest.py starts the longest tests first.
test: $(STAMP)
	$(PY) -m pytest -n auto --dist load --maxschedchunk 1

test-fast: $(STAMP)
	$(PY) -m pytest -n auto --dist load --maxschedchunk 1 -m "not slow"

lint: $(STAMP)
	$(VENV)/bin/ruff check dqn_btom tests tools
	$(VENV)/bin/ruff format --check dqn_btom tests tools

format: $(STAMP)
	$(VENV)/bin/ruff format dqn_btom tests
	$(VENV)/bin/ruff check --fix dqn_btom tests

bench: $(STAMP)
	$(VENV)/bin/dqn-btom-bench

# Mutation testing of the core (docs/reference/mutation.md): about 36 minutes on 2 cores (AMD EPYC), not part of `make test`.
mutation: $(STAMP)
	rm -rf mutants
	OMP_NUM_THREADS=1 $(VENV)/bin/mutmut run --max-children 2
	$(PY) tools/mutation_report.py | tee mutants/report.md

tensorboard: $(STAMP)
	$(VENV)/bin/tensorboard --logdir runs --host 127.0.0.1

# The paper's grid (grids/paper.yaml); a rerun reuses finished runs, FORCE=1 retrains them all.
reproduce: $(STAMP)
	$(VENV)/bin/dqn-btom-reproduce --grid grids/paper.yaml --results results $(if $(FORCE),--force) $(LAUNCH)

# The safety campaign of the paper grid's learned ACCs: every lead preset, both weathers, every seed,
# DRIVES per lead and weather (default 1000), into results/safety.md (run make reproduce first).
safety: $(STAMP)
	$(VENV)/bin/dqn-btom-safety --grid grids/paper.yaml --results results $(if $(DRIVES),--drives $(DRIVES))

# A person drives in the browser while the assistant learns their gap (docs/guide/drive.md): open the
# URL it prints. Any dqn-btom-drive override: make drive ARGS="weather=wet_sunset drive.minutes=5"
drive: $(STAMP)
	$(VENV)/bin/dqn-btom-drive $(ARGS)

# One assistant for every driver (grids/population.yaml, issue 13): not part of the paper grid.
reproduce-population: $(STAMP)
	$(VENV)/bin/dqn-btom-population --grid grids/population.yaml --results results/population $(if $(FORCE),--force) $(LAUNCH)

# the population grid on ten seeds (issue 42), its runs and cells of seeds 0-2 reused from
# `make reproduce-population`; an interrupted run keeps every cell it evaluated
reproduce-population-ten-seeds: $(STAMP)
	$(VENV)/bin/dqn-btom-population --grid grids/population.yaml --seeds 0,1,2,3,4,5,6,7,8,9 --results results/population_ten_seeds $(if $(FORCE),--force) $(LAUNCH)

# the paper grid on ten seeds (issue 42), its runs of seeds 0-2 reused from `make reproduce`
reproduce-ten-seeds: $(STAMP)
	$(VENV)/bin/dqn-btom-reproduce --grid grids/paper.yaml --seeds 0,1,2,3,4,5,6,7,8,9 --results results/ten_seeds $(if $(FORCE),--force) $(LAUNCH)

# The same pipeline on the quick preset: a couple of minutes, numbers that mean nothing.
reproduce-quick: $(STAMP)
	$(VENV)/bin/dqn-btom-reproduce --grid grids/quick.yaml --results results-quick $(if $(FORCE),--force) $(LAUNCH)

clean:
	rm -rf $(VENV) .pytest_cache .ruff_cache renders results-quick mutants
