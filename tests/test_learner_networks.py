"""The networks' optimiser: FusedAdam must step exactly as torch's fused Adam does."""

import copy

import torch

from learner.networks import FusedAdam, QNetwork


def twin_nets():
    torch.manual_seed(0)
    net = QNetwork(31, (16, 8), 9)
    twin = QNetwork(31, (16, 8), 9)
    twin.load_state_dict(net.state_dict())
    return net, twin


def assert_same(net, opt, twin, twin_opt):
    for a, b in zip(net.parameters(), twin.parameters(), strict=True):
        assert torch.equal(a, b)
    ours, stock = opt.state_dict(), twin_opt.state_dict()
    assert ours["param_groups"] == stock["param_groups"]
    for i, state in stock["state"].items():
        for key, value in state.items():
            assert torch.equal(ours["state"][i][key], value), (i, key)


def test_fused_adam_matches_torch_fused_adam_bit_for_bit_and_resumes_from_its_state():
    net, twin = twin_nets()
    opt = FusedAdam(net.parameters(), 1e-3)
    twin_opt = torch.optim.Adam(twin.parameters(), lr=1e-3, fused=True)
    obs = torch.randn(100, 31)
    for step in range(30):
        for model, optimizer in ((net, opt), (twin, twin_opt)):
            optimizer.zero_grad(set_to_none=True)
            model(obs).square().mean().backward()
            if step == 5:  # a parameter without a gradient takes the stock path
                model.net[0].bias.grad = None
            optimizer.step()
        assert_same(net, opt, twin, twin_opt)
        if step == 10:  # resume into a fresh optimiser from the stock one's state
            opt = FusedAdam(net.parameters(), 1e-3)
            opt.load_state_dict(copy.deepcopy(twin_opt.state_dict()))  # not shared
    assert all(p.grad is not None for p in net.parameters())
    opt.zero_grad()
    assert all(p.grad is None for p in net.parameters())
