# The README's two set-up commands: `make demo` and `make test`. Both create .venv on first use.
SHELL := /bin/bash
PYTHON ?= python3
VENV := .venv
STAMP := $(VENV)/.installed

.PHONY: demo test lint liggghts venv

# Re-created when the pinned requirements or the package metadata change.
$(STAMP): requirements.txt setup.py setup.cfg package.xml
	test -x $(VENV)/bin/python || $(PYTHON) -m venv $(VENV)
	$(VENV)/bin/pip install -r requirements.txt
	$(VENV)/bin/pip install --no-deps --no-build-isolation -e .
	touch $@

venv: $(STAMP)

demo: $(STAMP)
	$(VENV)/bin/dragline demo

# DEM cross-checks run the LIGGGHTS binary; install it from Debian when it is missing.
liggghts:
	@command -v liggghts >/dev/null || (apt-get update && DEBIAN_FRONTEND=noninteractive apt-get install -y liggghts)

lint: $(STAMP)
	$(VENV)/bin/ruff check .

test: $(STAMP) liggghts
	$(VENV)/bin/ruff check .
	$(VENV)/bin/pytest -q test
