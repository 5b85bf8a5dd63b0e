# The README's two commands: `make run` (set up, then the main job) and `make test`.
PYTHON ?= python3
VENV   ?= .venv
BIN     = $(VENV)/bin

.PHONY: run test bench clean browser notebooks

$(BIN)/.installed: pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[test]'
	touch $@

run: $(BIN)/.installed
	$(BIN)/cagegrasp optimize maeda2012 --r-min 40 --r-max 45

# the suite on every CPU (pytest-xdist; one file per worker, so a module's fixtures are built once)
test: $(BIN)/.installed browser
	$(BIN)/python -m pytest -q -n auto --dist loadfile --durations=10

# Debian's chromium for the browser test of the 3-D view (tests/test_view_browser.py):
# installed with apt-get when absent and running as root; otherwise that test is skipped.
browser:
	@if command -v chromium >/dev/null 2>&1; then :; \
	elif [ "$$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then \
	  echo "installing chromium (Debian) for the browser test"; \
	  (apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium >/dev/null) \
	  || echo "chromium could not be installed: the browser test will be skipped"; \
	else echo "no chromium and not root: the browser test will be skipped"; fi

# run every notebook in full and store its outputs (figures, 3-D views) in notebooks/*.ipynb
notebooks: $(BIN)/.installed
	$(BIN)/python notebooks/make_notebooks.py --execute

bench: $(BIN)/.installed
	OMP_NUM_THREADS=1 $(BIN)/python tests/benchmarks/run_all.py --doc docs/benchmarks.md

clean:
	rm -rf $(VENV) build *.egg-info
