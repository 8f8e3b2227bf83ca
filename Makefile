# Two commands on a fresh machine: `make demo` runs the main job, `make test` the tests.
PYTHON ?= python3
VENV   ?= .venv
BIN    := $(VENV)/bin
OUT    ?= out

.PHONY: demo test install install-dev install-sweep clean

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip

# A non-editable install: what a user of the package gets.
install: $(BIN)/python
	$(BIN)/python -m pip install --quiet .

# The package with Ray, for `hdca sweep` and `hdca sensitivity` (make install-dev has it too).
install-sweep: $(BIN)/python
	$(BIN)/python -m pip install --quiet ".[sweep]"

install-dev: $(BIN)/python
	$(BIN)/python -m pip install --quiet -e ".[dev]"

demo: install
	$(BIN)/hdca reproduce --out $(OUT)

test: install-dev
	$(BIN)/python -m pytest

clean:
	rm -rf $(VENV) $(OUT) build dist *.egg-info
