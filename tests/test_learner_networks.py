"""The learners' optimiser is torch's own fused Adam: it resumes bit for bit from its state, and
every committed model's optimiser state (written by the hand-made FusedAdam it replaced, which
kept torch's format) still loads and steps."""

import copy

import numpy as np
import pytest
import torch

from learner.dqn import DQN
from learner.networks import QNetwork, adam
from learner.replay import Batch
from learner.trainer import load_trained
from tests.conftest import ROOT

MODELS = sorted(ROOT.glob("models/*.pt"))
"""The committed training checkpoints; models/study/ holds exports, which keep no optimiser."""


def optimizers(algo) -> list[torch.optim.Optimizer]:
    """The critic's (TD3) or the Q network's first: the one every update steps."""
    return [algo.optimizer] if isinstance(algo, DQN) else [algo.critic_optimizer, algo.actor_optimizer]


def twin_nets():
    torch.manual_seed(0)
    net = QNetwork(31, (16, 8), 9)
    twin = QNetwork(31, (16, 8), 9)
    twin.load_state_dict(net.state_dict())
    return net, twin


def train(pairs, steps):
    obs = torch.randn(100, 31, generator=torch.Generator().manual_seed(1))
    for step in range(steps):
        for model, optimizer in pairs:
            optimizer.zero_grad(set_to_none=True)
            model(obs * (1 + step % 3)).square().mean().backward()
            optimizer.step()


def test_the_learners_adam_is_torchs_fused_adam():
    net, _ = twin_nets()
    optimizer = adam(net.parameters(), 1e-3)
    assert type(optimizer) is torch.optim.Adam
    assert optimizer.defaults["fused"] and optimizer.defaults["lr"] == 1e-3


def test_adam_is_deterministic_and_its_state_resumes_bit_for_bit():
    net, twin = twin_nets()
    opt, twin_opt = adam(net.parameters(), 1e-3), adam(twin.parameters(), 1e-3)
    train([(net, opt), (twin, twin_opt)], 5)
    saved_net, saved_opt = copy.deepcopy(net.state_dict()), copy.deepcopy(opt.state_dict())
    train([(net, opt)], 7)
    twin.load_state_dict(saved_net)
    twin_opt.load_state_dict(saved_opt)
    train([(twin, twin_opt)], 7)
    for a, b in zip(net.parameters(), twin.parameters(), strict=True):
        assert torch.equal(a, b)


@pytest.mark.parametrize("path", MODELS, ids=lambda p: str(p.relative_to(ROOT)))
def test_a_committed_model_loads_its_optimiser_state_and_learns_on(path):
    algo = load_trained(path, device="cpu")
    assert all(opt.state for opt in optimizers(algo))
    rng = np.random.default_rng(0)
    obs = torch.from_numpy(rng.normal(size=(8, 31)).astype(np.float32))
    actions = torch.from_numpy(algo.act(obs.numpy(), explore=True))
    batch = Batch(obs, actions, torch.ones(8), obs.flip(0), torch.zeros(8, dtype=torch.bool),
                  torch.zeros(8, dtype=torch.bool))
    steps = {id(opt): [s["step"].item() for s in opt.state.values()] for opt in optimizers(algo)}
    algo.update(batch)
    for opt in optimizers(algo)[:1]:
        assert [s["step"].item() for s in opt.state.values()] == [n + 1 for n in steps[id(opt)]]
