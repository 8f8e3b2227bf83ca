# Two commands on a fresh machine: `make demo` runs the main job, `make test` the tests;
# `make docs` builds the documentation site into site/ (mkdocs build --strict).
PYTHON ?= python3
VENV   ?= .venv
BIN    := $(VENV)/bin
OUT    ?= out

.PHONY: demo test check docs install install-dev install-sweep install-docs install-rl test-rl clean

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip

# A non-editable install: what a user of the package gets (`make demo` installs editable,
# install-dev, so that edits of tasks/, experiments/ and assets/ in the checkout take effect).
install: $(BIN)/python
	$(BIN)/python -m pip install --quiet .

# The package with Ray, for `hdca sweep` and `hdca sensitivity` (make install-dev has it too).
install-sweep: $(BIN)/python
	$(BIN)/python -m pip install --quiet ".[sweep]"

install-dev: $(BIN)/python
	$(BIN)/python -m pip install --quiet -e ".[dev]"

# The RL client for the PPO smoke test (the rl extra: torch==2.13.0, its CPU build from the
# wheel folder, and stable-baselines3); not in dev, so that `make test` needs no torch.
install-rl: $(BIN)/python
	$(BIN)/python -m pip install --quiet -e ".[dev,rl]"

# The documentation site's generator (MkDocs with mkdocstrings; the docs extra), editable so
# that the API reference and the parameters page read this checkout.
install-docs: $(BIN)/python
	$(BIN)/python -m pip install --quiet -e ".[docs]"

demo: install-dev
	$(BIN)/hdca reproduce --out $(OUT)

test: install-dev
	$(BIN)/python -m pytest -n 2 --dist loadgroup

# The PPO smoke test (tests/test_rl.py, marker rl): stable-baselines3 trains on the Gymnasium
# environment headless. `make test` runs it too where torch is installed, and skips it (one
# line: the rl extra) where it is not. About 35 s of install and 40 s of test on 2 cores.
test-rl: install-rl
	$(BIN)/python -m pytest -m rl

# The fast tier for the edit-test loop (about 40 s on 2 cores): every test not marked slow, ray
# or display (markers: pyproject.toml). `make test` and CI run everything.
check: install-dev
	$(BIN)/python -m pytest -n 2 --dist loadgroup -m "not slow and not ray and not display"

docs: install-docs
	DISABLE_MKDOCS_2_WARNING=true NO_MKDOCS_2_WARNING=1 $(BIN)/mkdocs build --strict

clean:
	rm -rf $(VENV) $(OUT) build dist site *.egg-info
