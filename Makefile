# Both targets create the virtualenv themselves: a fresh machine needs nothing else.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: demo test test-fast docs results-docs check-results lint bench clean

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

# the fast subset (tests not marked slow) while iterating, on every core (pytest-xdist); the
# full suite (serial, as CI runs it) before a review
test-fast: $(STAMP)
	$(BIN)/python -m pytest -m "not slow" -n auto

# The docs' results pages, each reproduce's report.md (as index.md) with the result file it is
# rendered from (summary.json) and its figures, copied, never typed: docs/results/default (make
# demo's experiment, one placement) and docs/results/seeds (the same over placements 0-9, the
# README's figures). Both from fresh runs of the current code: no --resume, which would keep
# cells of an older version. `make check-results` runs them again and fails where a committed
# page is not its summary.json or differs from the fresh run (Table II as the page prints it;
# policies/jobs/experiments/results_check.py).
RESULTS_PAGES := default seeds
define reproduce_pages
	rm -rf $(1)
	$(BIN)/safeshield reproduce --out $(1)/default
	$(BIN)/safeshield reproduce --seeds 0-9 --out $(1)/seeds
endef

results-docs: $(STAMP)
	$(call reproduce_pages,results/pages)
	for p in $(RESULTS_PAGES); do \
	  mkdir -p docs/results/$$p && \
	  cp results/pages/$$p/report.md docs/results/$$p/index.md && \
	  cp results/pages/$$p/summary.json results/pages/$$p/*.png docs/results/$$p/ || exit 1; \
	done

check-results: $(STAMP)
	$(call reproduce_pages,results/check)
	status=0; for p in $(RESULTS_PAGES); do \
	  $(BIN)/python -m policies.jobs.experiments.results_check \
	    docs/results/$$p results/check/$$p || status=1; \
	done; exit $$status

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
