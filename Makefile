# keepaway_lite: the two set-up commands of the README, and a few more.
# `make run` and `make test` each create .venv from environment.txt when it is missing.
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed

.PHONY: run test test-fast notebooks bench clean-venv strip notebook-outputs

$(STAMP): environment.txt pyproject.toml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -r environment.txt
	touch $(STAMP)

## The main job: the reproduction (quick profile), results under results/.
run: $(STAMP)
	$(PY) -m keepaway_lite main --out results

## The whole test suite: unit tests, then every notebook under nbval (smoke size).
test: $(STAMP)
	KEEPAWAY_FAST=1 MPLBACKEND=Agg $(PY) -m pytest tests notebooks \
	  --nbval-lax --nbval-current-env --nbval-cell-timeout=600 -p no:cacheprovider -q

## Unit tests only.
test-fast: $(STAMP)
	MPLBACKEND=Agg $(PY) -m pytest tests -q -p no:cacheprovider

## JupyterLab on the notebooks.
notebooks: $(STAMP)
	$(VENV)/bin/jupyter lab notebooks/

## Speed benchmarks (print figures; not tests).
bench: $(STAMP)
	$(PY) -m keepaway_lite bench --task 3v2 --policy hand-coded --cycles 20000
	$(PY) -m keepaway_lite bench --task 5v4 --policy hand-coded --cycles 20000
	$(PY) -m keepaway_lite bench --task 3v2 --learning --cycles 20000
	$(PY) -m keepaway_lite bench --task 5v4 --learning --cycles 20000

## Before committing notebooks: run them at smoke size and keep only the outputs
## nbval compares (cells marked # NBVAL_CHECK_OUTPUT); every other output is removed.
notebook-outputs: $(STAMP)
	$(PY) tools/refresh_notebooks.py notebooks/*.ipynb

## Remove every notebook output.
strip: $(STAMP)
	$(PY) tools/refresh_notebooks.py --strip notebooks/*.ipynb

clean-venv:
	rm -rf $(VENV)
