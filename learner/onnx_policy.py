"""A policy that acts through an exported ONNX graph (learner.onnx_export), on onnxruntime.

`tether eval --policy onnx:FILE` plays test episodes with it: the same episodes as the torch
model's, so an export can be checked through the real pipeline before it goes to a robot.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from learner.checkpoint import CheckpointError
from learner.onnx_export import INPUT, OUTPUTS


class OnnxPolicy:
    """Wheel-speed changes from the ``wheel_delta_cm_s`` output of an exported graph."""

    def __init__(self, path: str | Path, threads: int = 1) -> None:
        import onnxruntime

        options = onnxruntime.SessionOptions()
        options.intra_op_num_threads = options.inter_op_num_threads = threads
        try:
            self.session = onnxruntime.InferenceSession(str(path), options,
                                                        providers=["CPUExecutionProvider"])
        except Exception as err:  # onnxruntime raises its own untyped errors for a bad file
            raise CheckpointError(f"{path}: not a readable ONNX model ({err})") from None
        names = [i.name for i in self.session.get_inputs()], [o.name for o in self.session.get_outputs()]
        if names != ([INPUT], list(OUTPUTS)):
            raise CheckpointError(f"{path}: not a tether policy export (inputs and outputs "
                                  f"{names}, expected [{INPUT}] and {list(OUTPUTS)})")

    def wheel_deltas(self, obs: np.ndarray) -> np.ndarray:
        return self.session.run([OUTPUTS[1]], {INPUT: np.asarray(obs, dtype=np.float32)})[0]
