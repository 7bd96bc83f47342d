"""Scenario plug-ins: each module of this package registers one ``Scenario`` (see ``base``)."""

from __future__ import annotations

import importlib
import pkgutil

from protocol.scenarios import load_plugins
from sim_server.scenarios.base import SCENARIOS, Disc, Scenario, Statics

for _module in pkgutil.iter_modules(__path__):
    importlib.import_module(f"{__name__}.{_module.name}")


def scenario_names() -> tuple[str, ...]:
    """Names of every registered scenario, sorted."""
    return tuple(sorted(SCENARIOS))


def get_scenario(name: str) -> Scenario:
    """The scenario registered as ``name`` (the plug-ins loaded first); ValueError naming the
    known ones otherwise."""
    load_plugins()
    try:
        return SCENARIOS[name]
    except KeyError:
        raise ValueError(f"unknown scenario {name!r} (known: {', '.join(scenario_names())})") from None


__all__ = ["Disc", "Scenario", "Statics", "get_scenario", "scenario_names"]
