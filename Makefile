# The README's two set-up commands, `make demo` and `make test`, and the other jobs.
# Each target installs into .venv/ what its job needs: fishfab's default install plus the extras of
# pyproject.toml it names (one stamp per set of extras). The venv is made when missing, and a set is
# installed again when pyproject.toml is newer than its stamp. Each install ends by compiling the
# simulator's numba kernels into their on-disk cache (fishfab.simulation.warmup, ~45 s the first time,
# a load after that), so that the first command run afterwards does not wait for numba.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
# The test suite exercises every extra ([test] pulls in cad, dask, notebooks and docs).
STAMP := $(VENV)/.fishfab-installed-test

.PHONY: demo test lab lab-test bench docs clean-venv

# `make lab` options for JupyterLab, e.g. LAB_ARGS="--no-browser --ip 127.0.0.1 --port 8888".
LAB_ARGS ?=
# JupyterLab refuses to run as root unless told; as root (a container, CI) the Makefile tells it.
ROOT_ARGS := $(if $(filter 0,$(shell id -u)),--allow-root,)

# $* is the set of extras ("cad", "test", ...); "default" is the default install alone.
$(VENV)/.fishfab-installed-%: pyproject.toml
	@test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.$(if $(filter default,$*),,[$*])'
	$(BIN)/python -m fishfab.simulation.warmup || echo 'fishfab: the warm-up failed; the kernels compile on first use instead' >&2
	@touch $@

# export writes STEP files too: the cad extra
demo: $(VENV)/.fishfab-installed-cad
	$(BIN)/fishfab export --design best_energy

test: $(STAMP)
	$(BIN)/python -m pytest -n 2 --dist loadgroup

# Serves the project root (README, docs, runs/ and notebooks/ in the file browser).
lab: $(VENV)/.fishfab-installed-notebooks
	$(BIN)/jupyter lab --ServerApp.root_dir=. $(ROOT_ARGS) $(LAB_ARGS)

# Every notebook in a real JupyterLab in headless Chromium (Debian's /usr/bin/chromium);
# screenshots in build/lab-test/. Fails, rather than skips, when no browser is installed.
lab-test: $(STAMP)
	FISHFAB_REQUIRE_BROWSER=1 $(BIN)/python -m pytest -p no:xdist -m browser tests/notebooks/test_lab.py -v

bench: $(VENV)/.fishfab-installed-default
	$(BIN)/fishfab bench

# The API reference from the docstrings (pdoc): build/api/index.html
docs: $(VENV)/.fishfab-installed-docs
	$(BIN)/python docs/build_api.py --out build/api

clean-venv:
	rm -rf $(VENV)
