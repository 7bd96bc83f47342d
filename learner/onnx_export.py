"""The greedy policy as one ONNX graph, to act outside tether (a robot, a C++ controller).

The graph is the learner's whole greedy step, from the raw observations a simulator sends to
the wheel-speed changes it applies: the angles brought into (-π, π] as the learner does
(learner.angles: a controller may write them signed or in [0, 2π)), the fixed observation
scaling, the greedy network and its checkpoint ensemble's mean, then the argmax (DQN, DDQN) or
the actor's output, mapped to cm/s.

    input   observations      float32 (robots, 31)  raw values, the layout of docs/protocol.md
    output  action            int64 (robots,)       DQN/DDQN: the discrete action, 0 … 8
                              float32 (robots, 2)   DDPG/TD3: the actor's point in [-1, 1]²
    output  wheel_delta_cm_s  float32 (robots, 2)   (ΔL, ΔR) to add to the wheel speeds, cm/s

``robots`` is a free dimension: one call may act for any number of robots, each on its own row.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import torch

from learner.algorithms import Algorithm
from learner.angles import OBS_ANGLES, PI_F32
from learner.atomic import write_atomically
from learner.observation import OBS_INV_SCALE
from learner.spaces import DiscreteWheelActions
from protocol.messages import OBS_SIZE

INPUT = "observations"
OUTPUTS = ("action", "wheel_delta_cm_s")
OPSET = 18


class GreedyGraph(torch.nn.Module):
    """Raw observations -> (action, wheel changes), as ``GreedyPolicy`` computes them."""

    def __init__(self, algorithm: Algorithm) -> None:
        super().__init__()
        ensemble = algorithm.greedy
        self.networks = torch.nn.ModuleList([ensemble.network, *ensemble.members])
        self.register_buffer("inv_scale", torch.from_numpy(OBS_INV_SCALE))
        is_angle = torch.zeros(OBS_SIZE, dtype=torch.bool)
        is_angle[OBS_ANGLES] = True
        self.register_buffer("is_angle", is_angle)
        self.discrete = isinstance(algorithm.space, DiscreteWheelActions)
        if self.discrete:
            table = algorithm.space.to_wheel_deltas(np.arange(algorithm.space.n))
            self.register_buffer("wheel_table", torch.from_numpy(table))
        else:
            self.scale_cm_s = float(algorithm.space.scale_cm_s)

    def forward(self, observations: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        turns = ((self.is_angle & (observations > PI_F32)).float()
                 - (self.is_angle & (observations < -PI_F32)).float())
        x = (observations - 2.0 * math.pi * turns) * self.inv_scale
        out = torch.stack([network(x) for network in self.networks]).mean(dim=0)
        if self.discrete:
            action = out.argmax(dim=1)
            return action, self.wheel_table[action]
        return out, out.clamp(-1.0, 1.0) * self.scale_cm_s


def export_onnx(algorithm: Algorithm, out: Path, metadata: dict[str, Any]) -> None:
    """Write ``algorithm``'s greedy step to ``out`` as ONNX; ``metadata`` (plain data) goes into
    the model's metadata properties, each value as JSON."""
    import onnx

    graph = GreedyGraph(algorithm).eval()
    example = torch.zeros(4, OBS_SIZE)
    program = torch.onnx.export(graph, (example,), input_names=[INPUT], output_names=list(OUTPUTS),
                                dynamic_shapes=({0: torch.export.Dim("robots")},),
                                opset_version=OPSET, dynamo=True, verbose=False)
    model = program.model_proto
    onnx.helper.set_model_props(model, {key: json.dumps(value) for key, value in metadata.items()})
    onnx.checker.check_model(model)
    out.parent.mkdir(parents=True, exist_ok=True)
    write_atomically(out, lambda f: f.write(model.SerializeToString()))


def export_onnx_file(model: Path, out: Path) -> dict[str, Any]:
    """Write the ONNX graph of ``model`` (a training checkpoint or an export) to ``out``;
    returns the metadata it carries: what made it, from which file, with which settings."""
    from learner.checkpoint import load_checkpoint
    from learner.export import EXPORT_FORMAT, source_of
    from learner.trainer import load_trained

    payload = load_checkpoint(model)
    metadata = {
        "format": EXPORT_FORMAT,
        "algorithm_name": payload["algorithm_name"],
        "observation_inverse_scale": OBS_INV_SCALE.tolist(),
        "config": payload["config"],
        "provenance": payload.get("provenance"),
        "exported_from": payload.get("exported_from") or source_of(model),
    }
    export_onnx(load_trained(model, "cpu"), out, metadata)
    return metadata
