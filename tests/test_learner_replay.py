"""The replay memory: ring-buffer order, vectorised insertion, sampling, restoring rows."""

from collections import deque

import numpy as np
import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

from learner.replay import Batch, ReplayBuffer


def transitions(start: int, n: int, continuous: bool = False):
    """n transitions whose every field encodes its serial number start … start+n-1."""
    ids = np.arange(start, start + n)
    obs = np.repeat(ids[:, None], 31, axis=1).astype(np.float32)
    actions = np.stack([ids, -ids], axis=1).astype(np.float32) if continuous else ids % 9
    return obs, actions, ids.astype(np.float32), obs + 0.5, ids % 2 == 0, ids % 3 == 0


def stored_ids(replay: ReplayBuffer) -> list[int]:
    """Serial numbers in storage order."""
    return replay.rewards[: len(replay)].astype(int).tolist()


def test_capacity_5_after_7_adds_the_oldest_2_are_overwritten():
    replay = ReplayBuffer(5, (), np.int64)
    for i in range(7):
        replay.add_batch(*transitions(i, 1))
    assert len(replay) == 5
    assert stored_ids(replay) == [5, 6, 2, 3, 4]  # slots 0 and 1 held transitions 0 and 1


def test_one_batch_spanning_the_end_wraps_around():
    replay = ReplayBuffer(5, (), np.int64)
    replay.add_batch(*transitions(0, 3))
    replay.add_batch(*transitions(3, 4))  # slots 3, 4, then 0, 1
    assert stored_ids(replay) == [5, 6, 2, 3, 4]
    np.testing.assert_array_equal(replay.obs[:, 0], [5, 6, 2, 3, 4])
    np.testing.assert_array_equal(replay.next_obs[:, 0], [5.5, 6.5, 2.5, 3.5, 4.5])
    np.testing.assert_array_equal(replay.terminated, [False, True, True, False, True])
    np.testing.assert_array_equal(replay.truncated, [False, True, False, True, False])


@settings(max_examples=60, deadline=None)
@given(capacity=st.integers(1, 12), sizes=st.lists(st.integers(0, 30), max_size=8))
def test_batch_adds_equal_adding_one_at_a_time(capacity, sizes):
    batched, single = ReplayBuffer(capacity, (2,), np.float32), ReplayBuffer(capacity, (2,),
                                                                             np.float32)
    newest: deque[int] = deque(maxlen=capacity)
    start = 0
    for n in sizes:
        batched.add_batch(*transitions(start, n, continuous=True))
        for i in range(start, start + n):
            single.add_batch(*transitions(i, 1, continuous=True))
            newest.append(i)
        start += n
    assert stored_ids(batched) == stored_ids(single)  # same slots, so same samples
    assert sorted(stored_ids(batched)) == sorted(newest)
    np.testing.assert_array_equal(batched.actions, single.actions)


def test_sample_gives_typed_tensors_and_follows_the_callers_rng():
    replay = ReplayBuffer(100, (2,), np.float32)
    replay.add_batch(*transitions(0, 50, continuous=True))
    batch = replay.sample(8, np.random.default_rng(7))
    assert isinstance(batch, Batch)
    assert batch.obs.shape == (8, 31) and batch.obs.dtype == torch.float32
    assert batch.actions.shape == (8, 2) and batch.actions.dtype == torch.float32
    assert batch.rewards.shape == (8,) and batch.terminated.dtype == torch.bool
    assert batch.truncated.dtype == torch.bool
    # rows stay together: every field of row i belongs to the same transition
    ids = batch.rewards.long()
    assert torch.equal(batch.obs[:, 0].long(), ids) and torch.equal(batch.terminated, ids % 2 == 0)
    again = replay.sample(8, np.random.default_rng(7))
    assert all(torch.equal(a, b) for a, b in zip(batch, again, strict=True))


def test_discrete_actions_sample_as_int64():
    replay = ReplayBuffer(10, (), np.int64)
    replay.add_batch(*transitions(0, 4))
    assert replay.sample(3, np.random.default_rng(0)).actions.dtype == torch.int64


def test_bootstrap_mask_stops_at_terminal_and_optionally_at_timeouts():
    t = torch.tensor
    batch = Batch(*(t([]),) * 4, terminated=t([False, False, True, True]),
                  truncated=t([False, True, False, True]))
    assert batch.bootstraps(False).tolist() == [1.0, 1.0, 0.0, 0.0]
    assert batch.bootstraps(True).tolist() == [1.0, 0.0, 0.0, 0.0]


@pytest.mark.parametrize("chunks", [[(0, 11)], [(0, 4), (4, 9), (9, 11)], [(3, 11)]])
def test_restored_rows_land_in_their_slots_and_sampling_continues_exactly(chunks):
    replay = ReplayBuffer(8, (), np.int64)
    replay.add_batch(*transitions(0, 11))
    assert replay.added == 11
    newest = replay.newest(3)
    assert newest["rewards"].tolist() == [8, 9, 10]  # oldest first

    restored = ReplayBuffer(8, (), np.int64)
    for first, end in chunks:  # rows 0-2 are overwritten: chunk (3, 11) alone is enough
        fields = dict(zip(Batch._fields, transitions(first, end - first), strict=True))
        restored.restore_rows(first, fields)
    assert restored.added == 11 and len(restored) == 8
    a, b = replay.sample(16, np.random.default_rng(1)), restored.sample(16, np.random.default_rng(1))
    assert all(torch.equal(x, y) for x, y in zip(a, b, strict=True))
    for memory in (replay, restored):  # and the next write goes to the same slot
        memory.add_batch(*transitions(11, 1))
    assert stored_ids(replay) == stored_ids(restored)


def test_errors_name_the_problem():
    replay = ReplayBuffer(4, (), np.int64)
    with pytest.raises(ValueError, match="empty"):
        replay.sample(1, np.random.default_rng(0))
    obs, actions, rewards, next_obs, terminated, truncated = transitions(0, 3)
    with pytest.raises(ValueError, match="rewards"):
        replay.add_batch(obs, actions, rewards[:2], next_obs, terminated, truncated)
    replay.add_batch(obs, actions, rewards, next_obs, terminated, truncated)
    with pytest.raises(ValueError, match="holds 3"):
        replay.newest(4)
    with pytest.raises(ValueError, match="rewards"):
        replay.restore_rows(0, {**replay.newest(3), "rewards": np.zeros(3, np.float64)})
    with pytest.raises(ValueError):
        ReplayBuffer(0, (), np.int64)
