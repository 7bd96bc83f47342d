"""The layering of README's 'How it fits together': protocol knows no Box2D or torch, the simulator no torch,
the learner no Box2D. A simulator process that imported torch would start seconds slower.

And no import goes up: `tether/` orchestrates the learner and the simulators, so they never import it
(the early stop's validation is handed to the learner by `tether learn`, learner.early_stop), and the
wire imports neither side. A simulator-only install therefore runs whatever `tether` adds on top."""

from __future__ import annotations

import subprocess
import sys

import pytest

from tests.conftest import HANG_S, ROOT, imported_names


@pytest.mark.parametrize(("modules", "forbidden"), [
    ("protocol.codec, protocol.log, protocol.security, protocol.actions", ("torch", "Box2D")),
    ("sim_server.client, sim_server.vec_env, sim_server.render, tether.cli, tether.envs",
     ("torch",)),
    ("learner.run, learner.trainer, learner.server", ("Box2D",)),
])
def test_packages_import_only_their_own_world(modules, forbidden):
    probe = f"import sys, {modules}; print([m for m in {forbidden!r} if m in sys.modules])"
    result = subprocess.run([sys.executable, "-c", probe], cwd=ROOT, capture_output=True,
                            text=True, timeout=HANG_S, check=True)
    assert result.stdout.strip() == "[]"


ENTRY_POINT = "__main__.py"
"""`python -m learner` and `python -m sim_server`: programs, never imported, that hand their
arguments to the one command line; the scan leaves them out, and they may import nothing else."""


def upward_imports(package: str, above: tuple[str, ...]) -> list[str]:
    """``file: module`` for each import of a package in ``above`` by a module of ``package``."""
    return [f"{path.relative_to(ROOT)}: {name}"
            for path in sorted((ROOT / package).rglob("*.py")) if path.name != ENTRY_POINT
            for name in sorted(imported_names(path.read_text(encoding="utf-8")))
            if name.split(".")[0] in above]


@pytest.mark.parametrize(("package", "command"), [("learner", "learn"), ("sim_server", "sim")])
def test_python_m_of_a_package_is_its_tether_command_and_imports_only_that(package, command):
    entry = ROOT / package / ENTRY_POINT
    assert imported_names(entry.read_text(encoding="utf-8")) == {"sys", "tether.cli", "tether.cli.main"}
    ran = subprocess.run([sys.executable, "-m", package, "--help"], cwd=ROOT, capture_output=True,
                         text=True, timeout=HANG_S, check=True)
    assert ran.stdout.startswith(f"usage: tether {command} ")


@pytest.mark.parametrize(("package", "above"), [
    ("protocol", ("sim_server", "learner", "tether")),
    ("sim_server", ("tether",)),
    ("learner", ("tether",)),
])
def test_no_package_imports_the_layers_above_it(package, above):
    assert upward_imports(package, above) == []


def test_the_import_scan_sees_lazy_and_dynamic_imports():
    source = ("import os\nfrom tether import cli\n\ndef later():\n    from tether.evaluate import validate\n"
              "    import importlib\n    importlib.import_module('tether.launch')\n"
              "    from . import sibling\n")
    assert imported_names(source) == {"os", "tether", "tether.cli", "tether.evaluate",
                                      "tether.evaluate.validate", "importlib", "tether.launch"}
