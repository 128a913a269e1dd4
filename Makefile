# Every target creates .venv itself and installs what it needs: nothing relies on a
# hand-made environment.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed-$(shell cat pyproject.toml | cksum | cut -d' ' -f1)

.PHONY: demo test bench docs lint fuzz clean

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e ".[test,octomap,speed,milp,outofcore,geotiff,bench,bags]"
	rm -f $(VENV)/.installed-*
	touch $(STAMP)

demo: $(STAMP)
	$(BIN)/ibtree demo

# Three workers on the two cores: a worker often waits, for a kernel signature another worker
# is compiling (each compiled by one process, core/jit.py; Numba's on-disk cache beside the
# sources) or for a child process, and the third keeps both cores busy (on an empty cache,
# 282 s against 321 s with two). Whole files each, so that module-scoped fixtures (the
# brute-force oracle) are built once; the demo runs once for all (tests/conftest.py). Files go
# out in collection order, which tests/conftest.py starts with the slow ones (xdist would
# otherwise send the largest first).
test: $(STAMP)
	$(BIN)/python -m pytest -n 3 --dist loadfile --no-loadscope-reorder

bench: $(STAMP)
	$(BIN)/python benchmarks/solve.py

# The docs site: Sphinx, offline, warnings as errors; the gallery's examples run during the build.
DOCS_STAMP := $(VENV)/.docs-$(shell cat pyproject.toml | cksum | cut -d' ' -f1)

$(DOCS_STAMP): $(STAMP)
	$(BIN)/python -m pip install --quiet -e ".[docs]"
	rm -f $(VENV)/.docs-*
	touch $(DOCS_STAMP)

docs: $(DOCS_STAMP)
	$(BIN)/python -m sphinx -W --keep-going -b html docs docs/_build/html

# ruff's lint and its format check (no file is rewritten).
LINT_STAMP := $(VENV)/.lint-$(shell cat pyproject.toml | cksum | cut -d' ' -f1)

$(LINT_STAMP): $(STAMP)
	$(BIN)/python -m pip install --quiet -e ".[lint]"
	rm -f $(VENV)/.lint-*
	touch $(LINT_STAMP)

lint: $(LINT_STAMP)
	$(BIN)/ruff check src tests benchmarks
	$(BIN)/ruff format --check src tests benchmarks

# Fuzz every reader and loader: FUZZ_INPUTS inputs per target (Atheris when the fuzz extra
# installs, else the seeded mutator of tests/fuzz/mutate.py), then a table. Failing inputs
# are kept in fuzz-out/<target>/.
FUZZ_INPUTS ?= 100000
FUZZ_STAMP := $(VENV)/.fuzz-$(shell cat pyproject.toml | cksum | cut -d' ' -f1)

$(FUZZ_STAMP): $(STAMP)
	$(BIN)/python -m pip install --quiet -e ".[fuzz]" || echo "atheris did not install: fuzzing with tests/fuzz/mutate.py"
	touch $(FUZZ_STAMP)

fuzz: $(FUZZ_STAMP)
	$(BIN)/python tests/fuzz/run.py --inputs $(FUZZ_INPUTS) --out fuzz-out

clean:
	rm -rf $(VENV) ibtree-demo .pytest_cache .hypothesis docs/_build docs/auto_examples docs/api/generated fuzz-out
