# The two commands a newcomer types: `make reproduce` and `make test`. Each bootstraps .venv itself.
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed-stamp

.PHONY: venv test test-fast lint format bench tensorboard reproduce clean

venv: $(STAMP)

# Re-installs when pyproject.toml changes; a fresh clone gets the venv on its first make call.
$(STAMP): pyproject.toml
	@test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[dev]'
	@touch $(STAMP)

test: $(STAMP)
	$(PY) -m pytest

test-fast: $(STAMP)
	$(PY) -m pytest -m "not slow"

lint: $(STAMP)
	$(VENV)/bin/ruff check dqn_btom tests
	$(VENV)/bin/ruff format --check dqn_btom tests

format: $(STAMP)
	$(VENV)/bin/ruff format dqn_btom tests
	$(VENV)/bin/ruff check --fix dqn_btom tests

bench: $(STAMP)
	$(VENV)/bin/dqn-btom-bench

tensorboard: $(STAMP)
	$(VENV)/bin/tensorboard --logdir runs --host 127.0.0.1

reproduce: $(STAMP)
	@echo "make reproduce: the reproduction pipeline (Figure 4, Figure 5, Table 1) is not there yet." >&2
	@echo "Its pieces exist (dqn-btom-train, dqn-btom-eval, the ACC and ACCA envs); the pipeline that trains" >&2
	@echo "the grid and writes results/ does not, and no placeholder results are written." >&2
	@exit 1

clean:
	rm -rf $(VENV) .pytest_cache .ruff_cache renders
