"""What one learning step and one action cost, on one thread (docs/task.md, The learners: batch 100).

    python -m bench.update_bench [--quick]

Prints, as medians:
  * ms per update of DQN and TD3 with the learners' Adam (torch's ``Adam(fused=True)``) against
    the plain, unfused one (TD3 timed over whole policy cycles, so the delayed actor step is
    averaged in);
  * where a DQN update's time goes: replay sample, TD target, forward + loss, backward (timed as
    forward + loss + backward less forward + loss), optimiser step; and the 4-robot ``act``
    (paper mode's per-tick acting) against the bare no-grad forward of the same 4 rows, its floor;
  * a choice inside an update: replay sampling by fancy indexing (kept) against gathering
    into preallocated arrays;
  * µs per batch-1 ``act`` (one robot), greedy and exploring;
  * ms per update of TD3 and DDPG with their fast variants' settings (configs/*-fast.yaml: smaller
    networks) against the paper's, which says what the fast variants' extra updates cost.
Variants are timed in alternating rounds so that drift on a noisy machine hits them alike.
"""

from __future__ import annotations

import argparse
import statistics
import time
from collections.abc import Callable

import numpy as np
import torch
import torch.nn.functional as F

from learner.algorithms import make_algorithm
from learner.config import load_config
from learner.replay import Batch, ReplayBuffer

BATCH = 100
FILL = 100_000
"""Transitions in the benchmark replay memory (random data; the content does not matter)."""


def median_s(fn: Callable[[], object], calls: int) -> float:
    """Median wall time of one ``fn()`` in seconds."""
    times = []
    for _ in range(calls):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def alternate(variants: dict[str, Callable[[], object]], calls: int, rounds: int) -> dict:
    """Median seconds per call of each variant, over ``rounds`` interleaved rounds."""
    samples: dict[str, list[float]] = {name: [] for name in variants}
    for _ in range(rounds):
        for name, fn in variants.items():
            samples[name].append(median_s(fn, calls))
    return {name: statistics.median(values) for name, values in samples.items()}


def filled_replay(continuous: bool, rng: np.random.Generator) -> ReplayBuffer:
    if continuous:
        replay = ReplayBuffer(FILL, (2,), np.float32)
        actions = rng.uniform(-1, 1, (FILL, 2)).astype(np.float32)
    else:
        replay = ReplayBuffer(FILL, (), np.int64)
        actions = rng.integers(0, 9, FILL)
    replay.add_batch(rng.normal(size=(FILL, 31)).astype(np.float32), actions,
                     rng.normal(size=FILL).astype(np.float32),
                     rng.normal(size=(FILL, 31)).astype(np.float32),
                     rng.random(FILL) < 0.01, rng.random(FILL) < 0.01)
    return replay


def swap_adam(algo, **options) -> None:
    """Replace every optimiser of ``algo`` by torch's Adam(**options) over the same parameters."""
    for attr, opt in list(vars(algo).items()):
        if isinstance(opt, torch.optim.Optimizer):
            group = opt.param_groups[0]
            setattr(algo, attr, torch.optim.Adam(group["params"], lr=group["lr"], **options))


def ms_per_update(algos: dict, replay: ReplayBuffer, calls: int, rounds: int) -> dict[str, float]:
    """Median ms per ``update`` of each algorithm, timed over whole policy cycles (TD3's delayed
    actor step averaged in), in alternating rounds."""
    rng = np.random.default_rng(1)
    batches = [replay.sample(BATCH, rng) for _ in range(32)]
    cycle = getattr(next(iter(algos.values())).config, "policy_delay", 1)  # updates per call
    counter = iter(range(10**9))

    def steps(algo) -> Callable[[], None]:
        def run() -> None:
            for _ in range(cycle):
                algo.update(batches[next(counter) % len(batches)])
        return run

    for algo in algos.values():  # warm up allocator and kernels
        for _ in range(10):
            steps(algo)()
    result = alternate({k: steps(a) for k, a in algos.items()}, calls, rounds)
    return {k: v / cycle * 1e3 for k, v in result.items()}


def bench_updates(name: str, replay: ReplayBuffer, calls: int, rounds: int) -> None:
    algos = {"fused": make_algorithm(name, None, seed=0, device="cpu"),
             "plain": make_algorithm(name, None, seed=0, device="cpu")}
    swap_adam(algos["plain"], fused=False)
    ms = ms_per_update(algos, replay, calls, rounds)
    print(f"{name:5s} update  Adam(fused=True) {ms['fused']:6.3f} ms   Adam {ms['plain']:6.3f} ms")


def bench_dqn_parts(replay: ReplayBuffer, calls: int, rounds: int) -> None:
    """The phases of ``DQN.update`` one by one, as it runs them, and acting against its floor."""
    rng = np.random.default_rng(4)
    dqn = make_algorithm("dqn", None, seed=0, device="cpu")
    batch = replay.sample(BATCH, rng)
    target = dqn.td_target(batch)

    def forward_loss() -> torch.Tensor:
        q = dqn.q(dqn.scale(batch.obs)).gather(1, batch.actions.unsqueeze(1)).squeeze(1)
        return F.smooth_l1_loss(q, target)

    def forward_loss_backward() -> None:
        dqn.optimizer.zero_grad(set_to_none=True)
        forward_loss().backward()

    forward_loss_backward()  # gradients for the optimiser step to apply
    parts = alternate({
        "sample": lambda: replay.sample(BATCH, rng),
        "target": lambda: dqn.td_target(batch),
        "forward+loss": forward_loss,
        "forward+loss+backward": forward_loss_backward,
        "step": dqn.optimizer.step,
        "update": lambda: dqn.update(batch),
    }, calls, rounds)
    us = {k: v * 1e6 for k, v in parts.items()}
    backward = us["forward+loss+backward"] - us["forward+loss"]
    print(f"DQN update, batch {BATCH}, µs: sample {us['sample']:5.0f} | target {us['target']:5.0f}"
          f" | forward+loss {us['forward+loss']:5.0f} | backward {backward:5.0f} | step "
          f"{us['step']:4.0f} | whole update {us['update']:5.0f} (sample not included)")

    obs = np.random.default_rng(5).normal(size=(4, 31)).astype(np.float32)
    scaled = torch.from_numpy(obs) * dqn.scale._inv_scale

    @torch.no_grad()
    def bare_forward() -> torch.Tensor:
        return dqn.q.forward(scaled)

    acting = alternate({"explore": lambda: dqn.act(obs, explore=True),
                        "greedy": lambda: dqn.act(obs, explore=False),
                        "bare": bare_forward}, calls, rounds)
    print(f"DQN act, 4 robots, µs: exploring {acting['explore'] * 1e6:5.0f}   greedy "
          f"{acting['greedy'] * 1e6:5.0f}   bare no-grad forward of the 4 rows "
          f"{acting['bare'] * 1e6:5.0f}")


def bench_choices(replay: ReplayBuffer, calls: int, rounds: int) -> None:
    rng = np.random.default_rng(2)
    fields = Batch._fields
    staging = {f: np.empty((BATCH, *getattr(replay, f).shape[1:]), getattr(replay, f).dtype)
               for f in fields}
    staged_tensors = Batch(*(torch.from_numpy(staging[f]) for f in fields))

    def sample_preallocated() -> Batch:
        index = rng.integers(0, len(replay), size=BATCH)
        for f in fields:
            np.take(getattr(replay, f), index, axis=0, out=staging[f])
        return staged_tensors  # aliased: the next call overwrites it

    result = alternate({"fancy": lambda: replay.sample(BATCH, rng),
                        "preallocated": sample_preallocated}, calls, rounds)
    print(f"replay sample, batch {BATCH}: fancy indexing {result['fancy'] * 1e6:5.1f} µs   "
          f"into preallocated arrays {result['preallocated'] * 1e6:5.1f} µs")


def bench_act(calls: int, rounds: int) -> None:
    obs = np.random.default_rng(3).normal(size=(1, 31)).astype(np.float32)
    for name in ("dqn", "td3"):
        algo = make_algorithm(name, None, seed=0, device="cpu")
        result = alternate({"greedy": lambda a=algo: a.act(obs, explore=False),
                            "explore": lambda a=algo: a.act(obs, explore=True)}, calls, rounds)
        print(f"{name:5s} act, batch 1: greedy {result['greedy'] * 1e6:5.1f} µs   "
              f"exploring {result['explore'] * 1e6:5.1f} µs")


def bench_fast_variants(replay: ReplayBuffer, calls: int, rounds: int) -> None:
    for name in ("td3", "ddpg"):
        fast = load_config(f"configs/{name}-fast.yaml")
        ms = ms_per_update({"paper": make_algorithm(name, None, seed=0, device="cpu"),
                            "fast": make_algorithm(name, fast.algorithm, seed=0, device="cpu")},
                           replay, calls, rounds)
        print(f"{name:5s} update  the paper's networks {ms['paper']:6.3f} ms   {fast.name} "
              f"{ms['fast']:6.3f} ms ({ms['fast'] / ms['paper']:.2f}x)")


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer repetitions (~10 s)")
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    calls, rounds = (20, 3) if args.quick else (100, 5)
    print(f"torch {torch.__version__}, {torch.get_num_threads()} thread, batch {BATCH}, "
          f"medians of {rounds} alternating rounds x {calls} calls")
    rng = np.random.default_rng(0)
    dqn_replay = filled_replay(False, rng)
    bench_updates("dqn", dqn_replay, calls * 4, rounds)
    bench_dqn_parts(dqn_replay, calls * 5, rounds)
    td3_replay = filled_replay(True, rng)
    bench_updates("td3", td3_replay, calls, rounds)
    bench_choices(td3_replay, calls * 10, rounds)
    bench_act(calls * 10, rounds)
    bench_fast_variants(td3_replay, calls, rounds)


if __name__ == "__main__":
    main()
