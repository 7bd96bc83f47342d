# tether — the two commands a fresh machine needs are `make run` and `make test`.
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
# torch is pinned and installed first, so that the open `torch>=2.4` range in pyproject.toml is
# already satisfied. From the public index the pinned wheel for Linux is the CUDA build (several
# GB); `make test TORCH_INDEX=https://download.pytorch.org/whl/cpu` installs the CPU build
# instead (about 750 MB). Empty, the default, installs the pinned wheel from pip's own index.
TORCH_PIN := torch==2.13.0
TORCH_INDEX ?=
# `make run`: train DQN until a checkpoint validates at 95 %, test it, plot, make a video.
CONFIG ?= configs/dqn-fast.yaml

.PHONY: run test test-fast bench lint clean

$(BIN)/tether: pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip
	$(BIN)/python -m pip install -q $(if $(TORCH_INDEX),--index-url $(TORCH_INDEX)) $(TORCH_PIN)
	$(BIN)/python -m pip install -q -e '.[dev]'
	touch $(BIN)/tether

run: $(BIN)/tether
	$(BIN)/python -m tether.first_run --config $(CONFIG)

# Two workers: the suite's integration tests spend much of their time waiting on the processes
# they start, so two of them share 2 cores; with worksteal a worker that runs out of tests takes
# some of the other's (their lengths range from milliseconds to minutes).
TEST_WORKERS ?= 2

test: $(BIN)/tether
	$(BIN)/python -m pytest -n $(TEST_WORKERS) --dist worksteal

# The edit-test loop: every test that starts no process (tests/conftest.py marks the others).
test-fast: $(BIN)/tether
	$(BIN)/python -m pytest -n $(TEST_WORKERS) --dist worksteal -m "not processes"

bench: $(BIN)/tether
	$(BIN)/python -m bench.all

lint: $(BIN)/tether
	$(BIN)/ruff check .

clean:
	rm -rf $(VENV) runs *.egg-info
