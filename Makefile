# keepaway_lite: the two set-up commands of the README, and a few more.
# `make run` creates .venv with what the main job needs (the kit and its dependencies, pyproject.toml);
# `make test` and the other targets install everything of environment.txt (notebooks, tests, browser).
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed
RUN_STAMP := $(VENV)/.installed-run

.PHONY: run test test-fast test-solutions test-browser site site-fast notebooks bench clean-venv strip notebook-outputs

CHROMIUM  := /usr/bin/chromium
SOLUTIONS := build/solutions
NBVAL     := --nbval-lax --nbval-current-env --nbval-cell-timeout=600 -p no:cacheprovider
# pytest-xdist: one worker per core; --dist loadscope keeps a module (a notebook: its cells in order) on one worker
XDIST     := -n auto --dist loadscope

$(STAMP): environment.txt pyproject.toml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -r environment.txt
	touch $(STAMP) $(RUN_STAMP)

$(RUN_STAMP): pyproject.toml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e .
	touch $(RUN_STAMP)

## The main job: the reproduction at the paper's hours (3 seeds) and its report, under results/paper/.
run: $(RUN_STAMP)
	$(PY) -m keepaway_lite main

## The whole test suite: unit tests and the real-browser test (tests/browser: JupyterLab in
## Chromium, when /usr/bin/chromium exists), every notebook under nbval at the size it ships at
## (full size: a shipped output that a fresh run no longer gives fails), and the solutions run.
test: $(STAMP)
	@test -x $(CHROMIUM) || echo "browser test skipped: no Chromium at $(CHROMIUM)"
	KEEPAWAY_FAST=1 MPLBACKEND=Agg $(PY) -m pytest tests -q -rs -p no:cacheprovider $(XDIST)
	env -u CI -u KEEPAWAY_FAST MPLBACKEND=Agg $(PY) -m pytest notebooks $(NBVAL) -q $(XDIST)
	@$(MAKE) --no-print-directory test-solutions

## The solutions version of every notebook (python -m keepaway_lite.course.exercises) under nbval, with
## KEEPAWAY_SOLUTIONS=1 so a self-check that does not pass raises, at full size like the notebooks
## (their marked outputs are the shipped full-size ones). Built in build/ (ignored), next to a link
## to data/ so the notebooks' ../data paths hold.
test-solutions: $(STAMP)
	rm -rf $(SOLUTIONS) && mkdir -p $(dir $(SOLUTIONS)) && ln -sfn ../data $(dir $(SOLUTIONS))data
	$(PY) -m keepaway_lite.course.exercises notebooks/*.ipynb --out $(SOLUTIONS) > /dev/null
	env -u CI -u KEEPAWAY_FAST KEEPAWAY_SOLUTIONS=1 MPLBACKEND=Agg $(PY) -m pytest $(SOLUTIONS) $(NBVAL) -q $(XDIST)

## The real-browser test alone (skipped, saying so, without /usr/bin/chromium).
test-browser: $(STAMP)
	$(PY) -m pytest tests/browser -q -rs -p no:cacheprovider

## Unit tests only.
test-fast: $(STAMP)
	MPLBACKEND=Agg $(PY) -m pytest tests -q -p no:cacheprovider --ignore=tests/browser

## The course site: every notebook executed at full size into site/ (HTML with figures, index.html,
## timings.json). site-fast: the same at smoke size, in seconds a notebook.
site: $(STAMP)
	$(PY) -m keepaway_lite site --out site

site-fast: $(STAMP)
	$(PY) -m keepaway_lite site --out site --fast

## JupyterLab on the notebooks.
notebooks: $(STAMP)
	$(VENV)/bin/jupyter lab notebooks/

## The speed benchmark (prints figures; not a test): both engines' learning cycles/s per task
## beside a plain pymunk loop, and their ratios, measured in one run.
bench: $(STAMP)
	$(PY) -m keepaway_lite bench --suite

## Before committing notebooks: run them at full size and ship them with every output (figures
## at 72 dpi; widget views as text); `make test` then compares the marked outputs with a fresh run.
notebook-outputs: $(STAMP)
	$(PY) tools/refresh_notebooks.py notebooks/*.ipynb

## Remove every notebook output.
strip: $(STAMP)
	$(PY) tools/refresh_notebooks.py --strip notebooks/*.ipynb

clean-venv:
	rm -rf $(VENV)
