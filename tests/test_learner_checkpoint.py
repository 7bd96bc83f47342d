"""Checkpoints: exact round trips, atomic writes, clear errors."""

import errno

import numpy as np
import pytest
import torch

from learner import atomic
from learner.algorithms import make_algorithm
from learner.atomic import StorageError
from learner.checkpoint import CheckpointError, load_checkpoint, save_checkpoint
from learner.config import LEARNING_POLICIES
from learner.replay import ReplayBuffer
from protocol.schema import to_dict

SMALL = {"dqn": {"hidden_sizes": [16, 16]}, "ddqn": {"hidden_sizes": [16, 16]},
         "ddpg": {"actor_hidden_sizes": [16], "critic_hidden_sizes": [16]},
         "td3": {"actor_hidden_sizes": [16], "critic_hidden_sizes": [16]}}


def trained(name: str, seed: int):
    """An algorithm a few updates into training, and a replay memory to keep sampling from."""
    algo = make_algorithm(name, {**SMALL[name], "batch_size": 16, "learning_starts": 16},
                          seed=seed, device="cpu")
    rng = np.random.default_rng(seed)
    replay = ReplayBuffer(256, algo.space.action_shape, algo.space.action_dtype)
    obs = rng.normal(size=(64, 31)).astype(np.float32)
    replay.add_batch(obs, algo.act(obs, explore=True), rng.normal(size=64),
                     rng.normal(size=(64, 31)).astype(np.float32), rng.random(64) < 0.2,
                     rng.random(64) < 0.2)
    for _ in range(5):
        algo.update(replay.sample(16, rng))
    return algo, replay


@pytest.mark.parametrize("name", sorted(LEARNING_POLICIES))
def test_a_loaded_checkpoint_acts_and_learns_exactly_as_the_saved_one(name, tmp_path):
    saved, replay = trained(name, seed=0)
    path = tmp_path / "model.pt"
    save_checkpoint(path, {"name": name, "config": to_dict(saved.config), "episode": 10,
                           "algorithm": saved.state_dict()})

    payload = load_checkpoint(path)
    assert payload["episode"] == 10
    loaded = make_algorithm(payload["name"], payload["config"], seed=123, device="cpu")
    loaded.load_state_dict(payload["algorithm"])
    assert loaded.config == saved.config and loaded.learn_steps == saved.learn_steps == 5

    obs = np.random.default_rng(9).normal(size=(32, 31)).astype(np.float32)
    np.testing.assert_array_equal(loaded.act(obs, explore=False), saved.act(obs, explore=False))
    np.testing.assert_array_equal(loaded.act(obs, explore=True), saved.act(obs, explore=True))
    for _ in range(2):  # optimiser moments and noise generators were restored too
        batch = replay.sample(16, np.random.default_rng(4))
        assert loaded.update(batch) == saved.update(batch)
    for key, value in saved.state_dict().items():
        if isinstance(value, dict) and key != "rng" and "optimizer" not in key:
            for tensor_name, tensor in value.items():
                torch.testing.assert_close(loaded.state_dict()[key][tensor_name], tensor,
                                           rtol=0, atol=0)


def test_a_failed_write_leaves_the_previous_checkpoint_whole(tmp_path, monkeypatch):
    path = tmp_path / "model.pt"
    save_checkpoint(path, {"weights": torch.arange(4.0), "episode": 1})

    def disk_full(fd):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(atomic.os, "fsync", disk_full)
    with pytest.raises(StorageError, match=r"cannot write .*model.pt: No space left on device"):
        save_checkpoint(path, {"weights": torch.zeros(4), "episode": 2})
    monkeypatch.undo()
    payload = load_checkpoint(path)
    assert payload["episode"] == 1 and torch.equal(payload["weights"], torch.arange(4.0))
    assert [p.name for p in tmp_path.iterdir()] == ["model.pt"]  # no temporary file left


def test_missing_and_corrupt_files_raise_a_clear_error(tmp_path):
    with pytest.raises(CheckpointError, match="no checkpoint file"):
        load_checkpoint(tmp_path / "absent.pt")
    garbage = tmp_path / "garbage.pt"
    garbage.write_bytes(b"this is not a checkpoint")
    with pytest.raises(CheckpointError, match="garbage.pt: not a readable checkpoint"):
        load_checkpoint(garbage)
    good = tmp_path / "good.pt"
    save_checkpoint(good, {"w": torch.randn(1000)})
    torn = tmp_path / "torn.pt"
    torn.write_bytes(good.read_bytes()[:2000])
    with pytest.raises(CheckpointError, match="torn.pt"):
        load_checkpoint(torn)


class NotPlainData:
    """Loading this would mean running pickled code: weights_only refuses it."""


def test_payloads_that_need_pickled_code_are_refused(tmp_path):
    path = tmp_path / "object.pt"
    torch.save({"thing": NotPlainData()}, path)
    with pytest.raises(CheckpointError, match="object.pt"):
        load_checkpoint(path)
