# Two commands do all the set-up on a fresh machine (Python >= 3.11 only):
#   make reproduce   installs into .venv and reproduces the paper (results/)
#   make test        installs into .venv and runs lint, type check and tests
#   make docs        builds the documentation site into build/site (warnings are errors)
PYTHON ?= python3
VENV ?= .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
# the tested versions; `make test CONSTRAINTS=` in a new .venv takes the newest pip resolves
CONSTRAINTS ?= constraints.txt

.PHONY: reproduce test lint typecheck unit bench docs examples clean clean-cache

$(STAMP): pyproject.toml $(CONSTRAINTS)
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet $(if $(CONSTRAINTS),-c $(CONSTRAINTS)) -e '.[dev]'
	touch $(STAMP)

reproduce: $(STAMP)
	$(BIN)/flexjoint reproduce --out results

lint: $(STAMP)
	$(BIN)/ruff check .

typecheck: $(STAMP)
	$(BIN)/mypy

unit: $(STAMP)
	$(BIN)/python -m pytest -q

test: lint typecheck unit

# the site in build/site: README, guides, API reference; a figure is made again when
# the code or data that made it changed (tools/docs_hooks.py)
docs: $(STAMP)
	NO_MKDOCS_2_WARNING=1 $(BIN)/mkdocs build --strict
	$(BIN)/python tools/check_site_links.py build/site

# every script of examples/, writing under results/examples/
examples: $(STAMP)
	$(BIN)/python examples/digital_study.py --out results/examples/digital
	$(BIN)/python examples/estimation_study.py --out results/examples/estimation
	$(BIN)/python examples/arm_encoders.py --out results/examples/arm-encoders
	$(BIN)/python examples/tune_baselines.py

bench: $(STAMP)
	$(BIN)/python benchmarks/bench_simulate.py
	$(BIN)/python benchmarks/bench_digital.py
	$(BIN)/python benchmarks/bench_montecarlo.py
	$(BIN)/python benchmarks/bench_export.py
	$(BIN)/python benchmarks/bench_targets.py

clean:
	rm -rf $(VENV) results build docs/figures analysis cmp mc run tuned ctrl montecarlo .pytest_cache .mypy_cache .ruff_cache .hypothesis

# numba invalidates a kernel's cache only when its own file changes: after editing a
# compiled helper another kernel calls (sim/integrator.py, control/laws.py, ...), run this
clean-cache:
	find src -name '*.nbi' -delete -o -name '*.nbc' -delete
