"""Shared helpers for tests that start real tether processes, and the rule that marks them.

A test that starts processes is marked ``processes``, so that `make test-fast` (``-m "not
processes"``) leaves it out. The mark is not written by hand: a test gets it when its module
imports one of ``PROCESS_STARTERS`` (wherever the import stands) or it takes one of
``PROCESS_FIXTURES``. Every other test runs with Python processes refused, so a test the rule
misses fails, in `make test-fast` and `make test` alike, instead of slowing the fast loop down.
"""

from __future__ import annotations

import ast
import functools
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
HANG_S = 300.0
"""The deadline of a wait that only ends a hang: room for a machine whose cores are busy with
other work, so that no test fails for being slow."""
PROCESS_STARTERS = ("subprocess", "multiprocessing", "tests.conftest.tether", "tests.fake_learner",
                    "bench.validation_bench")
"""Modules (and names in them) whose importers start processes: a prefix matches its submodules."""
PROCESS_FIXTURES = frozenset({"learner_process"})


def imported_names(source: str) -> set[str]:
    """Every absolute module ``source`` imports and every name it imports from one (``a.b`` for
    ``from a import b``), wherever the import stands (a function's lazy import too), with
    ``importlib.import_module("...")`` and ``__import__("...")``."""
    names: set[str] = set()
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            names.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names.update([node.module, *(f"{node.module}.{alias.name}" for alias in node.names)])
        elif (isinstance(node, ast.Call) and node.args and isinstance(node.args[0], ast.Constant)
              and isinstance(node.args[0].value, str)
              and getattr(node.func, "attr", getattr(node.func, "id", None)) in ("import_module",
                                                                                   "__import__")):
            names.add(node.args[0].value)
    return names


@functools.cache
def starts_processes(module_file: str) -> bool:
    """Whether the test module at ``module_file`` imports one of ``PROCESS_STARTERS``."""
    names = imported_names(Path(module_file).read_text(encoding="utf-8"))
    return any(name == starter or name.startswith(f"{starter}.")
               for name in names for starter in PROCESS_STARTERS)


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    for item in items:
        if PROCESS_FIXTURES & set(getattr(item, "fixturenames", ())) or starts_processes(str(item.path)):
            item.add_marker(pytest.mark.processes)


@pytest.fixture(autouse=True)
def _processes_only_where_marked(request: pytest.FixtureRequest, monkeypatch: pytest.MonkeyPatch) -> None:
    """Refuse to start a Python process (tether, a simulator, Ray) in a test the rule above did
    not mark; a short tool such as git, which provenance asks, may run anywhere."""
    if request.node.get_closest_marker("processes") is not None:
        return
    popen = subprocess.Popen

    def refuse(*args, **kwargs):
        raise AssertionError(f"{request.node.nodeid} starts a Python process, but tests/conftest.py "
                             "does not mark it `processes`: add what its module imports to "
                             "PROCESS_STARTERS")

    def checked(argv, *args, **kwargs):
        command = argv if isinstance(argv, str | bytes | os.PathLike) else argv[0]
        program = Path(os.fsdecode(command).split()[0])
        if program.name.startswith("python") or program.parent == Path(sys.executable).parent:
            refuse()
        return popen(argv, *args, **kwargs)

    monkeypatch.setattr(subprocess, "Popen", checked)
    monkeypatch.setattr(os, "fork", refuse)


def tether(*args: str, timeout: float = HANG_S, check: bool = True) -> subprocess.CompletedProcess:
    """Run the real `tether` command line in a child process; the timeout only ends a hang, so
    it leaves room for a machine whose cores are busy with other work."""
    result = subprocess.run(
        [sys.executable, "-m", "tether", *args],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=timeout,
        env={**os.environ, "PYTHONUNBUFFERED": "1"},
    )
    if check and result.returncode != 0:
        raise AssertionError(
            f"tether {' '.join(args)} exited {result.returncode}\n"
            f"stdout:\n{result.stdout}\nstderr:\n{result.stderr}"
        )
    return result


POLL_S = 0.2
"""How often a wait looks again; each wait ends at its deadline or its event, whichever first."""


def wait_for(condition, process: subprocess.Popen | None, what: str, deadline_s: float,
             explain=str) -> None:
    """Return once ``condition()`` holds; fail if ``process`` exits first or ``deadline_s``
    passes, saying ``what`` was awaited (and ``explain()``, what was seen)."""
    deadline = time.monotonic() + deadline_s
    while not condition():
        if process is not None and process.poll() is not None:
            raise AssertionError(f"{process.args[:4]} exited {process.returncode} before {what}")
        if time.monotonic() > deadline:
            raise AssertionError(f"no sign of {what} within {deadline_s:.0f} s{explain()}")
        time.sleep(POLL_S)


def wait_for_file(path: Path, process: subprocess.Popen, timeout: float = HANG_S) -> str:
    """The content of ``path`` once a child has written it; fails if the child dies first."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if path.exists():
            return path.read_text().strip()
        if process.poll() is not None:
            raise AssertionError(f"process exited {process.returncode} before writing {path}")
        time.sleep(0.02)
    raise AssertionError(f"{path} not written within {timeout} s")


def marked_processes(variable: str, value: Path) -> list[int]:
    """Processes other than this one whose environment sets ``variable`` to ``value`` resolved:
    how a study or a search finds every process it started."""
    marker = f"{variable}={value.resolve()}".encode()
    found = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit() and int(entry.name) != os.getpid():
            try:
                if marker in (entry / "environ").read_bytes().split(b"\0"):
                    found.append(int(entry.name))
            except OSError:
                continue
    return found


@pytest.fixture
def learner_process(tmp_path):
    """Start `tether learn` with extra --set options; stops it (SIGTERM) after the test."""
    started: list[subprocess.Popen] = []

    def start(*sets: str) -> tuple[subprocess.Popen, str, Path]:
        run_dir = tmp_path / f"run{len(started)}"
        argv = [sys.executable, "-m", "tether", "learn", "--run-dir", str(run_dir)]
        for pair in sets:
            argv += ["--set", pair]
        process = subprocess.Popen(argv, cwd=ROOT, stdout=subprocess.PIPE,
                                   stderr=subprocess.STDOUT, text=True)
        started.append(process)
        endpoint = wait_for_file(run_dir / "endpoint", process)
        return process, endpoint, run_dir

    yield start
    for process in started:
        if process.poll() is None:
            process.terminate()
        process.wait(timeout=10)
