# Quick start: `make demo` and `make test` on a fresh clone; both create .venv.
PYTHON ?= python3
VENV   ?= .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed

.PHONY: demo test lint bench clean

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e ".[test,bench,step,foxglove,gui]"
	touch $(STAMP)

demo: $(STAMP)
	$(VENV)/bin/visurf demo

lint: $(STAMP)
	$(VENV)/bin/ruff check visurf tests bench
	$(VENV)/bin/ruff format --check visurf tests bench
	$(VENV)/bin/mypy

test: lint
	$(PY) -m pytest -q

bench: $(STAMP)
	$(PY) -m bench all

clean:
	rm -rf $(VENV) build *.egg-info .pytest_cache .mypy_cache .ruff_cache
