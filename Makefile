# The README's two commands: `make run` (set up, then the main job) and `make test`.
PYTHON ?= python3
VENV   ?= .venv
BIN     = $(VENV)/bin

.PHONY: run test bench clean

$(BIN)/.installed: pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[test]'
	touch $@

run: $(BIN)/.installed
	$(BIN)/cagegrasp optimize maeda2012 --r-min 40 --r-max 45

test: $(BIN)/.installed
	$(BIN)/python -m pytest -q --durations=10

bench: $(BIN)/.installed
	OMP_NUM_THREADS=1 $(BIN)/python tests/benchmarks/run_all.py

clean:
	rm -rf $(VENV) build *.egg-info
