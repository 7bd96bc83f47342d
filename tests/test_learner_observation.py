"""The fixed observation scaling (learner.observation)."""

import math

import numpy as np
import pytest
import torch

from learner.observation import OBS_SCALE, TorchObservationScaler, scale_observations


def test_each_value_is_divided_by_its_documented_scale():
    raw = np.zeros((1, 31), dtype=np.float32)
    raw[0, :7] = [10.0, math.pi, -10.0, 5.0, 0.6, -math.pi / 2, 20.0]
    raw[0, 7:] = np.linspace(0, 1, 24)
    scaled = scale_observations(raw)
    assert scaled.dtype == np.float32
    np.testing.assert_allclose(scaled[0, :7], [1.0, 1.0, -1.0, 0.5, 0.6, -0.5, 2.0], rtol=1e-6)
    np.testing.assert_allclose(scaled[0, 7:], raw[0, 7:])  # proximity is already in [0, 1]


def test_torch_scaler_matches_numpy():
    raw = np.random.default_rng(0).normal(size=(5, 31)).astype(np.float32) * OBS_SCALE
    scaled = TorchObservationScaler(torch.device("cpu"))(torch.from_numpy(raw))
    np.testing.assert_allclose(scaled.numpy(), scale_observations(raw), rtol=1e-6)


def test_wrong_shape_is_refused():
    with pytest.raises(ValueError, match="31"):
        scale_observations(np.zeros((2, 30), dtype=np.float32))
