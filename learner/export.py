"""Exports: a trained model cut down to what acting greedily needs.

A training checkpoint is a resume point for the algorithm: it carries the critics, the target
networks and both optimisers' state, several MB for DDPG and TD3. A greedy policy needs only
the network its actions come from (the Q network or the actor) and the copies of it that the
greedy ensemble averages. An export is that, with the observation scales, the run's config and
its provenance, in the checkpoint's own safe format (``torch.load(weights_only=True)`` reads
it), so `tether eval --checkpoint EXPORT` plays the same episodes, bit for bit, as the
checkpoint it came from.
"""

from __future__ import annotations

import hashlib
from pathlib import Path
from typing import Any

from learner.algorithms import Algorithm, Device, make_algorithm
from learner.checkpoint import CheckpointError, load_checkpoint, save_checkpoint
from learner.observation import OBS_SCALE

EXPORT_FORMAT = "tether-greedy-policy/1"
"""The ``format`` entry of an export; a training checkpoint has none."""


def is_export(payload: dict[str, Any]) -> bool:
    return payload.get("format") == EXPORT_FORMAT


def export_model(checkpoint: Path, out: Path) -> dict[str, Any]:
    """Write the export of training checkpoint ``checkpoint`` to ``out``; returns its payload."""
    payload = load_checkpoint(checkpoint)
    if is_export(payload):
        raise CheckpointError(f"{checkpoint}: already an export")
    algorithm = algorithm_of(checkpoint, payload)
    algorithm.load_state_dict(payload["algorithm"])
    exported = {
        "format": EXPORT_FORMAT,
        "algorithm_name": payload["algorithm_name"],
        "greedy": greedy_state(algorithm),
        "observation_scale": OBS_SCALE.tolist(),
        "config": payload["config"],
        "episodes": payload.get("episodes"),
        "env_ticks": payload.get("env_ticks"),
        "provenance": payload.get("provenance"),
        "exported_from": source_of(checkpoint),
    }
    save_checkpoint(out, exported)
    return exported


def source_of(checkpoint: Path) -> dict[str, str]:
    """Which file an export was made from: its name and SHA-256."""
    return {"file": checkpoint.name, "sha256": hashlib.sha256(checkpoint.read_bytes()).hexdigest()}


def greedy_state(algorithm: Algorithm) -> dict[str, Any]:
    """The greedy network's weights and its ensemble's copies."""
    return {"network": algorithm.greedy.network.state_dict(), **algorithm.greedy.state_entry()}


def load_export(path: Path, payload: dict[str, Any], algorithm: Algorithm) -> None:
    """Give ``algorithm`` the greedy network of export ``payload`` (read from ``path``)."""
    if payload.get("observation_scale") != OBS_SCALE.tolist():
        raise CheckpointError(f"{path}: exported with other observation scales than this "
                              "learner's (learner/observation.py), so its inputs would mean "
                              "something else")
    try:
        algorithm.greedy.network.load_state_dict(payload["greedy"]["network"])
        algorithm.greedy.load_state_entry(payload["greedy"])
    except (KeyError, RuntimeError) as err:
        raise CheckpointError(f"{path}: its networks do not fit its config ({err})") from None


def algorithm_of(path: Path, payload: dict[str, Any], device: Device = "cpu") -> Algorithm:
    """The algorithm a checkpoint or export was made by, freshly built from its config."""
    try:
        name = payload["algorithm_name"]
        settings = payload["config"]["algorithm"]
        seed = payload["config"]["seed"]
    except (KeyError, TypeError):
        raise CheckpointError(f"{path}: not a tether training checkpoint or export") from None
    return make_algorithm(name, settings, seed, device)
