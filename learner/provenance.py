"""Where a number came from: the code, the libraries, the machine and the config behind it.

Every run directory, model checkpoint, evaluation summary and study report carries this record,
so that a figure can be traced to the commit (and whether the tree held uncommitted changes),
the versions and the machine that made it, and to the exact resolved config by its hash.
Versions are read from the installed distributions, so recording them imports nothing (the
learner never imports Box2D).
"""

from __future__ import annotations

import hashlib
import json
import os
import platform
import subprocess
import sys
from functools import cache
from importlib import metadata
from pathlib import Path
from typing import Any

SOURCE_ROOT = Path(__file__).resolve().parent.parent
DISTRIBUTIONS = {"torch": "torch", "numpy": "numpy", "box2d": "box2d", "pyzmq": "pyzmq",
                 "msgpack": "msgpack"}
"""Name in the record → distribution name on the package index."""
GIT_TIMEOUT_S = 10.0


def provenance(config_data: dict[str, Any] | None = None) -> dict[str, Any]:
    """The record for work done now, by this process, with ``config_data`` (a resolved config
    as plain data) when there is one."""
    record = {"code": code_version(), "versions": versions(), "machine": machine()}
    if config_data is not None:
        record["config_sha256"] = config_hash(config_data)
    return record


def config_hash(config_data: dict[str, Any]) -> str:
    """SHA-256 of the config as canonical JSON (sorted keys): equal configs, equal hashes."""
    canonical = json.dumps(config_data, sort_keys=True, separators=(",", ":"), default=str)
    return hashlib.sha256(canonical.encode()).hexdigest()


@cache
def code_version() -> dict[str, Any]:
    """The git commit of the source tree and whether it had uncommitted changes; None for
    both where the code is not a git checkout (an installed wheel)."""
    try:
        commit = _git("rev-parse", "HEAD")
        dirty = bool(_git("status", "--porcelain", "--untracked-files=no"))
    except (OSError, subprocess.SubprocessError):
        return {"commit": None, "dirty": None}
    return {"commit": commit, "dirty": dirty}


@cache
def versions() -> dict[str, str | None]:
    found: dict[str, str | None] = {"python": platform.python_version()}
    for name, distribution in DISTRIBUTIONS.items():
        try:
            found[name] = metadata.version(distribution)
        except metadata.PackageNotFoundError:
            found[name] = None
    return found


@cache
def machine() -> dict[str, Any]:
    return {"cpu": _cpu_model(), "cores": os.cpu_count(), "system": platform.platform(),
            "gpu": _gpu_name()}


def _git(*args: str) -> str:
    done = subprocess.run(["git", "-C", str(SOURCE_ROOT), *args], capture_output=True, text=True,
                          timeout=GIT_TIMEOUT_S, check=True)
    return done.stdout.strip()


def _cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.partition(":")[2].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def _gpu_name() -> str | None:
    """The GPU torch would use, if torch is loaded here already (the study driver and the
    simulators never load it just to ask)."""
    torch = sys.modules.get("torch")
    if torch is None or not torch.cuda.is_available():
        return None
    return torch.cuda.get_device_name(0)
