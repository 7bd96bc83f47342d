"""The four learners of the study by name, behind one small interface.

The server drives any of them the same way::

    algo = make_algorithm("td3", {"batch_size": 100}, seed=1, device="auto")
    replay = ReplayBuffer(algo.config.replay_capacity, algo.space.action_shape,
                          algo.space.action_dtype)
    actions = algo.act(obs, explore=True)
    wheel = algo.space.to_wheel_deltas(actions)
    replay.add_batch(obs, actions, rewards, next_obs, terminated, truncated)
    if len(replay) >= algo.config.learning_starts:
        algo.update(replay.sample(algo.config.batch_size, rng))

The names, and the settings each fixes, are learner.registry's; a config that contradicts a name's
settings is refused rather than silently changed.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, Literal, Protocol

import numpy as np
import torch

from learner.ensemble import CheckpointEnsemble
from learner.registry import lookup
from learner.replay import Batch
from learner.spaces import ActionSpace
from protocol.schema import SchemaError, from_dict

Device = Literal["auto", "cpu", "cuda"]


class Algorithm(Protocol):
    """What the server needs from a learner."""

    config: Any
    """The algorithm's frozen config dataclass (DQNConfig or TD3Config)."""
    space: ActionSpace
    """Maps ``act``'s output to wheel-speed changes and tells the replay its action layout."""
    learn_steps: int
    """Learning steps (``update`` calls) so far."""
    greedy: CheckpointEnsemble
    """The network greedy actions come from (the Q network or the actor) and its remembered
    copies: all an export keeps (learner.export)."""

    def act(self, obs_raw: np.ndarray, explore: bool) -> np.ndarray:
        """(B, 31) raw observations -> one action per robot (exploring when asked)."""
        ...

    def update(self, batch: Batch) -> dict[str, float]:
        """One learning step; returns scalars to log."""
        ...

    def exploration(self) -> float:
        """Current exploration level (ε or the noise σ), for progress display."""
        ...

    def checkpoint_saved(self) -> None:
        """A model checkpoint of the current state was just written (for ``greedy_ensemble``)."""
        ...

    def state_dict(self) -> dict[str, Any]:
        """Networks, optimisers, counters and rng states (tensors and plain data)."""
        ...

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restore what ``state_dict`` returned."""
        ...


def default_config(name: str, overrides: Mapping[str, Any] | None = None) -> Any:
    """The config of algorithm ``name``: its defining settings, then ``overrides`` (plain data,
    checked like YAML). Overriding a defining setting with another value is an error."""
    registration = lookup(name)
    _, config_cls = registration.load()
    settings = registration.defining
    config = from_dict(config_cls, {**settings, **(overrides or {})})
    _check_settings(name, config, settings)
    return config


def make_algorithm(
    name: str,
    config: Any = None,
    seed: int = 0,
    device: Device = "auto",
) -> Algorithm:
    """Build algorithm ``name`` from plain overrides (a Mapping) or a ready config, seeded, on ``device``."""
    registration = lookup(name)
    algorithm_cls, config_cls = registration.load()
    settings = registration.defining
    if config is None or isinstance(config, Mapping):
        config = default_config(name, config)
    elif not isinstance(config, config_cls):
        raise TypeError(f"{name} takes a {config_cls.__name__}, got {type(config).__name__}")
    else:
        _check_settings(name, config, settings)
    return algorithm_cls(config, seed, resolve_device(device))


def resolve_device(device: Device) -> torch.device:
    """auto: cuda when available, else cpu. Asking for cuda without one is an error."""
    if device == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    if device == "cuda" and not torch.cuda.is_available():
        raise ValueError("device 'cuda' was asked for, but torch sees no CUDA device")
    if device not in ("cpu", "cuda"):
        raise ValueError(f"device must be auto, cpu or cuda, got {device!r}")
    return torch.device(device)


def _check_settings(name: str, config: Any, settings: Mapping[str, Any]) -> None:
    for key, value in settings.items():
        if getattr(config, key) != value:
            raise SchemaError(f"{key}: {name} means {key}={value!r}, got {getattr(config, key)!r}")
