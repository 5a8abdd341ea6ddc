# keepaway_lite: the two set-up commands of the README, and a few more.
# `make run` creates .venv with what the main job needs (the kit and its dependencies, pyproject.toml);
# `make test` and the other targets install everything of environment.txt (notebooks, tests, browser).
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed
RUN_STAMP := $(VENV)/.installed-run

.PHONY: run test test-fast test-solutions test-notebooks solutions test-browser site site-fast notebooks bench clean-venv strip notebook-outputs

CHROMIUM  := /usr/bin/chromium
SOLUTIONS := build/solutions
NBVAL     := -q --nbval-lax --nbval-current-env --nbval-cell-timeout=600 -p no:cacheprovider
# pytest-xdist: one worker per core and one more (the real-browser test's workers spend much of their time
# waiting on JupyterLab and Chromium: on 2 cores 3 workers ran `make test` in 3 min 9 s where 2 took 3 min 56 s);
# --dist loadscope keeps a module (a notebook: its cells in order) on one worker; --no-loadscope-reorder
# hands the modules out in the order collected (tests/browser's two long halves first; the notebooks
# last) instead of by their number of tests
WORKERS   := $(shell $(PYTHON) -c "import os; print((os.cpu_count() or 1) + 1)")
XDIST     := -n $(WORKERS) --dist loadscope --no-loadscope-reorder
# notebooks at full size (no smoke flag, no CI variable: the kernels inherit pytest's environment)
FULL_SIZE := env -u CI -u KEEPAWAY_FAST MPLBACKEND=Agg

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

## The whole test suite, one pytest run on every core: the unit tests with the real-browser test
## (tests/browser: every notebook in JupyterLab in Chromium at smoke size, when /usr/bin/chromium
## exists), then the solutions version of every notebook under nbval at full size, the size they
## ship at (the same cells with every exercise solved; a self-check that does not pass raises, and
## a marked output that a fresh run no longer gives fails: the marked outputs are the shipped ones).
test: $(STAMP) solutions
	@test -x $(CHROMIUM) || echo "browser test skipped: no Chromium at $(CHROMIUM)"
	$(FULL_SIZE) KEEPAWAY_SOLUTIONS=1 $(PY) -m pytest tests $(SOLUTIONS) -rfEs $(NBVAL) $(XDIST)

## The solutions version of every notebook (python -m keepaway_lite.course.exercises: every folded
## solution made a code cell, one source, so exercise and solution cannot drift), built in build/
## (ignored), next to a link to data/ so the notebooks' ../data paths hold.
solutions: $(STAMP)
	rm -rf $(SOLUTIONS) && mkdir -p $(dir $(SOLUTIONS)) && ln -sfn ../data $(dir $(SOLUTIONS))data
	$(PY) -m keepaway_lite.course.exercises notebooks/*.ipynb --out $(SOLUTIONS) > /dev/null

## The solutions run alone, with KEEPAWAY_SOLUTIONS=1 (a self-check that does not pass raises).
test-solutions: $(STAMP) solutions
	$(FULL_SIZE) KEEPAWAY_SOLUTIONS=1 $(PY) -m pytest $(SOLUTIONS) $(NBVAL) $(XDIST)

## The notebooks as they ship (the student's copies, exercises unsolved) under nbval at full size,
## each marked output compared with the shipped one. Not part of `make test`: the solutions run
## checks the same marked outputs, and the browser test runs these copies at smoke size.
test-notebooks: $(STAMP)
	$(FULL_SIZE) $(PY) -m pytest notebooks $(NBVAL) $(XDIST)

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
