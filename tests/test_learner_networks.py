"""The networks' optimiser: FusedAdam must step as torch's ``Adam(fused=True)`` does, bit for
bit, and resume from its own or torch's Adam state."""

import copy

import pytest
import torch

from learner.networks import FusedAdam, QNetwork


def twin_nets():
    torch.manual_seed(0)
    net = QNetwork(31, (16, 8), 9)
    twin = QNetwork(31, (16, 8), 9)
    twin.load_state_dict(net.state_dict())
    return net, twin


def train(pairs, steps, on_step=None):
    obs = torch.randn(100, 31, generator=torch.Generator().manual_seed(1))
    for step in range(steps):
        for model, optimizer in pairs:
            optimizer.zero_grad(set_to_none=True)
            model(obs * (1 + step % 3)).square().mean().backward()
            optimizer.step()
        if on_step:
            on_step(step)


def assert_close_state(net, opt, twin, twin_opt, **tolerance):
    for a, b in zip(net.parameters(), twin.parameters(), strict=True):
        torch.testing.assert_close(a, b, **tolerance)
    ours, stock = opt.state_dict(), twin_opt.state_dict()
    assert ours["state"].keys() == stock["state"].keys()
    for i, state in stock["state"].items():
        assert ours["state"][i].keys() == state.keys()
        for key, value in state.items():
            torch.testing.assert_close(ours["state"][i][key], value, **tolerance)


def test_fused_adam_steps_as_torch_adam_bit_for_bit_and_resumes_from_its_state():
    net, twin = twin_nets()
    opts = {"ours": FusedAdam(net.parameters(), 1e-3),
            "stock": torch.optim.Adam(twin.parameters(), lr=1e-3, fused=True)}
    pairs = [(net, opts["ours"]), (twin, opts["stock"])]

    def resume(step):
        if step == 10:  # a fresh FusedAdam from torch's own state (an older checkpoint's)
            opts["ours"] = FusedAdam(net.parameters(), 1e-3)
            opts["ours"].load_state_dict(copy.deepcopy(opts["stock"].state_dict()))
            pairs[0] = (net, opts["ours"])

    train(pairs, 30, resume)
    assert_close_state(net, opts["ours"], twin, opts["stock"], rtol=0, atol=0)


def test_fused_adam_is_deterministic_and_its_state_resumes_bit_for_bit():
    net, twin = twin_nets()
    opt, twin_opt = FusedAdam(net.parameters(), 1e-3), FusedAdam(twin.parameters(), 1e-3)
    train([(net, opt), (twin, twin_opt)], 5)
    saved_net, saved_opt = copy.deepcopy(net.state_dict()), copy.deepcopy(opt.state_dict())
    train([(net, opt)], 7)
    twin.load_state_dict(saved_net)
    twin_opt.load_state_dict(saved_opt)
    train([(twin, twin_opt)], 7)
    assert_close_state(net, opt, twin, twin_opt, rtol=0, atol=0)
    assert all(p.grad is not None for p in net.parameters())
    opt.zero_grad()
    assert all(p.grad is None for p in net.parameters())


def test_a_parameter_without_a_gradient_steps_as_torch_does_and_hooks_are_refused():
    net, twin = twin_nets()
    ours, stock = FusedAdam(net.parameters(), 1e-3), torch.optim.Adam(twin.parameters(), 1e-3,
                                                                        fused=True)
    train([(net, ours), (twin, stock)], 3)
    for model, optimizer in ((net, ours), (twin, stock)):
        next(model.parameters()).grad = None  # a frozen first layer's weight, say
        optimizer.step()
    assert_close_state(net, ours, twin, stock, rtol=0, atol=0)
    with pytest.raises(NotImplementedError, match="no hooks"):
        ours.register_step_pre_hook(lambda *_: None)
