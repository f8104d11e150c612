# Both targets create the virtualenv themselves: a fresh machine needs nothing else.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: demo test test-fast docs results-docs lint bench clean

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip

# torch first, pinned (the `rl` extra's pin), from PyTorch's CPU index, so that the CPU wheel this
# project is tested with is used (PyPI's build pulls several GB of CUDA libraries); where that
# index cannot be reached (a mirror or an index of its own, no internet), from the default
# index (the first attempt is bounded: 15 s per request, one retry; its messages go to
# $(VENV)/torch-cpu-index.log). Then the package with what `make demo`, `make test` and
# `make docs` need: rl (train/evaluate tests), dev (pytest, ruff, ray), docs.
TORCH := torch==2.13.0
TORCH_CPU_INDEX := https://download.pytorch.org/whl/cpu

$(STAMP): $(BIN)/python pyproject.toml
	$(BIN)/pip install --quiet --timeout 15 --retries 1 --index-url $(TORCH_CPU_INDEX) $(TORCH) \
	    2>$(VENV)/torch-cpu-index.log \
	  || { echo "$(TORCH_CPU_INDEX) not reachable: $(TORCH) from the default index"; \
	       $(BIN)/pip install --quiet $(TORCH); }
	$(BIN)/pip install --quiet -e '.[rl,dev,docs]'
	touch $(STAMP)

# The main job: the paper's experiment on the embedded default scenario, C0-C3 (Table II, III, Fig. 5).
demo: $(STAMP)
	$(BIN)/safeshield reproduce --out results/default

test: $(STAMP)
	$(BIN)/python -m pytest

# the fast subset (tests not marked slow) while iterating; the full suite before a review
test-fast: $(STAMP)
	$(BIN)/python -m pytest -m "not slow"

# the docs' results page: make demo's report and figures, copied (never typed)
results-docs: $(STAMP)
	$(BIN)/safeshield reproduce --out results/default --resume
	mkdir -p docs/results/default
	cp results/default/report.md docs/results/default/index.md
	cp results/default/*.png docs/results/default/

# the documentation site into site/; --strict: a broken link or a missing API object fails it
docs: $(STAMP)
	$(BIN)/mkdocs build --strict --site-dir site

lint: $(STAMP)
	$(BIN)/ruff check .

bench: $(STAMP)
	$(BIN)/pip install --quiet -e '.[dev,bench]'
	for f in benchmarks/[a-z]*.py; do echo "== $$f"; $(BIN)/python $$f; done

clean:
	rm -rf $(VENV) results site .pytest_cache
