"""The networks' optimiser: FlatAdam must step as torch's Adam does, deterministically, and
resume from its own or torch's Adam state."""

import copy

import pytest
import torch

from learner.networks import FlatAdam, QNetwork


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


def test_flat_adam_steps_as_torch_adam_and_resumes_from_torch_adam_state():
    net, twin = twin_nets()
    opts = {"ours": FlatAdam(net.parameters(), 1e-3),
            "stock": torch.optim.Adam(twin.parameters(), lr=1e-3, fused=True)}
    pairs = [(net, opts["ours"]), (twin, opts["stock"])]

    def resume(step):
        if step == 10:  # a fresh FlatAdam from torch's own state (an older checkpoint's)
            opts["ours"] = FlatAdam(net.parameters(), 1e-3)
            opts["ours"].load_state_dict(copy.deepcopy(opts["stock"].state_dict()))
            pairs[0] = (net, opts["ours"])

    train(pairs, 30, resume)
    assert_close_state(net, opts["ours"], twin, opts["stock"], rtol=1e-5, atol=1e-6)
    flat_storage = opts["ours"]._flat.untyped_storage().data_ptr()
    assert all(p.untyped_storage().data_ptr() == flat_storage for p in net.parameters())
    assert all(p.storage_offset() % FlatAdam.ALIGN == 0 for p in net.parameters())


def test_flat_adam_is_deterministic_and_its_state_resumes_bit_for_bit():
    net, twin = twin_nets()
    opt, twin_opt = FlatAdam(net.parameters(), 1e-3), FlatAdam(twin.parameters(), 1e-3)
    train([(net, opt), (twin, twin_opt)], 5)
    saved_net, saved_opt = copy.deepcopy(net.state_dict()), copy.deepcopy(opt.state_dict())
    train([(net, opt)], 7)
    twin.load_state_dict(saved_net)  # in place: the parameters stay views of the flat buffer
    twin_opt.load_state_dict(saved_opt)
    train([(twin, twin_opt)], 7)
    assert_close_state(net, opt, twin, twin_opt, rtol=0, atol=0)
    assert all(p.grad is not None for p in net.parameters())
    opt.zero_grad()
    assert all(p.grad is None for p in net.parameters())


def test_flat_adam_refuses_what_it_cannot_step_or_load():
    net, _ = twin_nets()
    opt = FlatAdam(net.parameters(), 1e-3)
    with pytest.raises(ValueError, match="a gradient for every parameter"):
        opt.step()
    state = opt.state_dict()
    state["state"] = {i: {"step": torch.tensor(float(i)), "exp_avg": torch.zeros_like(p),
                          "exp_avg_sq": torch.zeros_like(p)} for i, p in enumerate(net.parameters())}
    with pytest.raises(ValueError, match="different step counts"):
        opt.load_state_dict(state)
