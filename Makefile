# tether — the two commands a fresh machine needs are `make run` and `make test`.
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
# torch is pinned in one place, pyproject.toml's `learner` extra. From the public index the
# pinned wheel for Linux is the CUDA build (several GB); `make test
# TORCH_INDEX=https://download.pytorch.org/whl/cpu` adds the PyTorch CPU index, whose 2.13.0+cpu
# meets the pin and sorts above the public 2.13.0, so pip takes it (about 750 MB). Empty, the
# default, installs the pinned wheel from pip's own index (and its find-links, where set).
TORCH_INDEX ?=
# That pin, read from there and installed first and alone, so the rest resolves against it.
TORCH_PIN := $(shell sed -n 's/.*"\(torch==[^"]*\)".*/\1/p' pyproject.toml)
# `make run`: train DQN until a checkpoint validates at 95 %, test it, plot, make a video.
CONFIG ?= configs/dqn-fast.yaml

.PHONY: run test test-fast check-install bench lint clean

$(BIN)/tether: pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip
	$(BIN)/python -m pip install -q $(if $(TORCH_INDEX),--extra-index-url $(TORCH_INDEX)) '$(TORCH_PIN)'
	$(BIN)/python -m pip install -q $(if $(TORCH_INDEX),--extra-index-url $(TORCH_INDEX)) -e '.[dev]'
	touch $(BIN)/tether

run: $(BIN)/tether
	$(BIN)/python -m tether.first_run --config $(CONFIG)

# Two workers: the suite's integration tests spend much of their time waiting on the processes
# they start, so two of them share 2 cores; with worksteal a worker that runs out of tests takes
# some of the other's (their lengths range from milliseconds to minutes). The slowest 25 are
# listed at the end, so a CI log says where the suite's time goes.
TEST_WORKERS ?= 2

test: $(BIN)/tether
	$(BIN)/python -m pytest -n $(TEST_WORKERS) --dist worksteal --durations=25

# The edit-test loop: every test that starts no process (tests/conftest.py marks the others).
test-fast: $(BIN)/tether
	$(BIN)/python -m pytest -n $(TEST_WORKERS) --dist worksteal -m "not processes"

# `pip install .` in a fresh virtualenv: no torch, and its `tether sim` serves this venv's learner.
check-install: $(BIN)/tether
	$(BIN)/python -m pytest tests/test_install.py

bench: $(BIN)/tether
	$(BIN)/python -m bench.all

lint: $(BIN)/tether
	$(BIN)/ruff check .

clean:
	rm -rf $(VENV) runs *.egg-info
