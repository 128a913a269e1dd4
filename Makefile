# Every target creates .venv itself and installs what it needs: nothing relies on a
# hand-made environment.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed-$(shell cat pyproject.toml | cksum | cut -d' ' -f1)

.PHONY: demo test bench fuzz clean

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e ".[test,octomap,speed,milp,outofcore,geotiff]"
	rm -f $(VENV)/.installed-*
	touch $(STAMP)

demo: $(STAMP)
	$(BIN)/ibtree demo

test: $(STAMP)
	$(BIN)/python -m pytest

bench: $(STAMP)
	$(BIN)/python benchmarks/solve.py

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
	rm -rf $(VENV) ibtree-demo .pytest_cache .hypothesis fuzz-out
