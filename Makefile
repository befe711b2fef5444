# The two commands of the README. Both create .venv with only Python 3.11 and pip.
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin

.PHONY: install run test test-slow validate bench clean

$(BIN)/ditch: pyproject.toml
	$(PY) -m venv $(VENV)
	$(BIN)/pip install -q --upgrade pip
	$(BIN)/pip install -q -e '.[test]'
	@touch $@

install: $(BIN)/ditch

run: install
	$(BIN)/ditch run

test: install
	$(BIN)/python -m pytest -q

test-slow: install
	$(BIN)/python -m pytest -q -m slow

validate: install
	$(BIN)/ditch validate hydrostatic
	$(BIN)/ditch validate dam-break-2d

bench: install
	$(BIN)/python benchmarks/dam_break_3d.py

clean:
	rm -rf $(VENV) *.egg-info out
