"""The learning methods by name: the one list of them, free of torch.

Loading a config must not import torch, yet it has to know which policies learn; so each method is
named here by where its class and config live ("module:Name"), and learner.algorithms imports them
only when one is built. Adding a method is its module and one ``register`` line.

DDQN and DDPG are not classes of their own but settings of DQN and TD3 (as Stable-Baselines3 makes
DDPG a TD3 setting): the name fixes those settings (``defining``).
"""

from __future__ import annotations

import importlib
from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any

from protocol.schema import SchemaError


@dataclass(frozen=True)
class Registration:
    """Where a learning method's code lives and what its name fixes."""

    algorithm: str
    """The class built, as "module:Name"; it takes (config, seed, torch.device)."""
    config: str
    """Its frozen config dataclass, as "module:Name"."""
    defining: Mapping[str, Any] = field(default_factory=dict)
    """Config settings the name means; a config that says otherwise is refused."""

    def load(self) -> tuple[type, type]:
        """The algorithm and config classes, importing their module (and torch) now."""
        return _load(self.algorithm), _load(self.config)


_REGISTERED: dict[str, Registration] = {}
REGISTERED: Mapping[str, Registration] = MappingProxyType(_REGISTERED)
"""Every registered method by name, read-only (``register`` adds to it)."""


def register(name: str, algorithm: str, config: str, defining: Mapping[str, Any] | None = None) -> None:
    """Make ``name`` a learning policy built from ``algorithm`` with ``config`` ("module:Name" each)."""
    if name in _REGISTERED:
        raise ValueError(f"algorithm {name!r} is registered already")
    _REGISTERED[name] = Registration(algorithm, config, MappingProxyType(dict(defining or {})))


def unregister(name: str) -> None:
    """Forget ``name`` (a method registered for one test or one session)."""
    del _REGISTERED[name]


def lookup(name: str) -> Registration:
    """The registration of ``name``; an unknown name is refused with the allowed ones."""
    if name not in _REGISTERED:
        raise SchemaError(f"algorithm: {name!r} is not one of {', '.join(sorted(_REGISTERED))}")
    return _REGISTERED[name]


def _load(target: str) -> type:
    module, _, attribute = target.partition(":")
    return getattr(importlib.import_module(module), attribute)


register("dqn", "learner.dqn:DQN", "learner.dqn:DQNConfig", {"double": False})
register("ddqn", "learner.dqn:DQN", "learner.dqn:DQNConfig", {"double": True})
register("ddpg", "learner.td3:TD3", "learner.td3:TD3Config",
         {"n_critics": 1, "target_noise": 0.0, "policy_delay": 1})
register("td3", "learner.td3:TD3", "learner.td3:TD3Config")
