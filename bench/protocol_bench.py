"""What the wire protocol costs: the codec alone, the message log, and a real ZeroMQ round trip.

    python -m bench.protocol_bench [--quick]

Prints, as medians over interleaved rounds:
  * µs to encode + decode one Step and its Act (and each part), at 4 robots in 1 env and in 64;
  * µs per ``MessageLogWriter.write`` of that Step's frame;
  * µs per round trip over DEALER -> ROUTER on loopback tcp, the ROUTER in another process:
    once with the codec on both sides (the simulator encodes the Step and decodes the Act, the
    learner decodes the Step and encodes an Act), once as a bare exchange of the same frames;
    the difference is what the codec adds to each message, and the ratio is with / without.
"""

from __future__ import annotations

import argparse
import contextlib
import multiprocessing
import statistics
import tempfile
import time
from collections.abc import Callable
from functools import partial
from multiprocessing.connection import Connection
from pathlib import Path
from typing import Any

import numpy as np
import zmq

from protocol import MessageLogWriter, decode, encode
from protocol.messages import OBS_SIZE, Act, EnvStatus, Step

ROBOTS_PER_ENV = 4
ENV_COUNTS = (1, 64)
TIMEOUT_MS = 10_000
"""A round trip that takes this long means the peer died: fail instead of hanging."""


def make_step(envs: int, seq: int = 1) -> Step:
    """A mid-episode Step: every env running with ROBOTS_PER_ENV robots, no layout listed."""
    rng = np.random.default_rng(0)
    rows = envs * ROBOTS_PER_ENV

    def floats(*shape: int) -> np.ndarray:
        return rng.standard_normal(shape).astype(np.float32)

    zeros = np.zeros(envs, np.int32)
    return Step(
        seq=seq,
        status=np.full(envs, EnvStatus.RUNNING, np.uint8),
        robots=np.full(envs, ROBOTS_PER_ENV, np.int32),
        tick=np.full(envs, 100, np.int32),
        terminated=np.zeros(envs, bool),
        truncated=np.zeros(envs, bool),
        success=np.zeros(envs, bool),
        goal=floats(envs, 2),
        cylinder=floats(envs, 3),
        obs=floats(rows, OBS_SIZE),
        reward=floats(rows),
        alive=np.ones(rows, bool),
        robot_pose=floats(rows, 3),
        obstacle_counts=zeros,
        obstacles=floats(0, 3),
        wall_counts=zeros,
        walls=floats(0, 5),
    )


def answer(step: Step) -> Act:
    """The learner's reply: one wheel-speed change per robot row."""
    return Act(seq=step.seq, actions=np.full((len(step.obs), 2), 0.1, np.float32))


def rounds_us(variants: dict[Any, Callable[[], object]], calls: int, rounds: int) -> dict:
    """Median µs per call of each variant; rounds alternate so drift hits all variants alike."""
    samples: dict[Any, list[float]] = {name: [] for name in variants}
    for _ in range(rounds):
        for name, fn in variants.items():
            start = time.perf_counter()
            for _ in range(calls):
                fn()
            samples[name].append((time.perf_counter() - start) / calls * 1e6)
    return {name: statistics.median(values) for name, values in samples.items()}


# --- (a) the codec alone and (b) the message log -------------------------------------------


def bench_codec(envs: int, calls: int, rounds: int) -> dict[str, float]:
    step = make_step(envs)
    act = answer(step)
    step_frame, act_frame = encode(step), encode(act)

    def pair() -> None:
        decode(encode(step))
        decode(encode(act))

    return rounds_us(
        {
            "pair": pair,
            "encode step": lambda: encode(step),
            "decode step": lambda: decode(step_frame),
            "encode act": lambda: encode(act),
            "decode act": lambda: decode(act_frame),
        },
        calls,
        rounds,
    )


def bench_log(calls: int, rounds: int) -> dict[int, float]:
    """µs per write of a 4-robot Step frame, by the writer's ``flush_every``."""
    frame = encode(make_step(1))
    with tempfile.TemporaryDirectory() as folder:
        logs = {n: MessageLogWriter(Path(folder) / f"{n}.log", {}, flush_every=n) for n in (8, 1)}
        us = rounds_us(
            {n: partial(log.write, "in", b"\x00sim-identity", frame) for n, log in logs.items()},
            calls,
            rounds,
        )
        for log in logs.values():
            log.close()
    return us


# --- (c) a real round trip -----------------------------------------------------------------


def serve(conn: Connection) -> None:
    """The learner side, in its own process: answer each [mode, frame] from a DEALER.

    Mode b"codec" decodes the Step and encodes its Act; mode b"bare" sends back the Act frame
    that the codec path last produced for a Step frame of that size (so both modes move the
    same bytes); mode b"stop" ends the process.
    """
    context = zmq.Context()
    router = context.socket(zmq.ROUTER)
    router.linger = 0
    conn.send(router.bind_to_random_port("tcp://127.0.0.1"))
    replies: dict[int, bytes] = {}
    while True:
        identity, mode, frame = router.recv_multipart(copy=True)
        if mode == b"codec":
            replies[len(frame)] = encode(answer(decode(frame)))
        router.send_multipart([identity, replies.get(len(frame), b"")])
        if mode == b"stop":
            break
    router.close()
    context.term()


def bench_zmq(calls: int, rounds: int) -> dict[int, dict[str, float]]:
    spawn = multiprocessing.get_context("spawn")
    ours, theirs = spawn.Pipe()
    peer = spawn.Process(target=serve, args=(theirs,), daemon=True)
    peer.start()
    context = zmq.Context()
    dealer = context.socket(zmq.DEALER)
    dealer.linger = 0
    dealer.rcvtimeo = TIMEOUT_MS
    try:
        if not ours.poll(TIMEOUT_MS / 1000):
            raise RuntimeError("the ROUTER process did not start")
        dealer.connect(f"tcp://127.0.0.1:{ours.recv()}")
        return {envs: _round_trips(dealer, envs, calls, rounds) for envs in ENV_COUNTS}
    finally:
        with contextlib.suppress(zmq.Again):  # never connected: the peer is terminated below
            dealer.send_multipart([b"stop", b""], flags=zmq.NOBLOCK)
        peer.join(TIMEOUT_MS / 1000)
        if peer.is_alive():
            peer.terminate()
        dealer.close()
        context.term()


def _round_trips(dealer: zmq.Socket, envs: int, calls: int, rounds: int) -> dict[str, float]:
    step = make_step(envs)
    step_frame = encode(step)

    def with_codec() -> None:
        dealer.send_multipart([b"codec", encode(step)])
        decode(dealer.recv())

    def bare() -> None:
        dealer.send_multipart([b"bare", step_frame])
        dealer.recv()

    with_codec()  # the handshake: the peer is up, and it holds the Act frame for bare()
    return rounds_us({"bare": bare, "codec": with_codec}, calls, rounds)


# --- report --------------------------------------------------------------------------------


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="10x fewer calls, 3 rounds")
    args = parser.parse_args(argv)
    scale, rounds = (10, 3) if args.quick else (1, 7)

    print(f"tether protocol bench: medians of {rounds} rounds, µs")
    print("(a) codec, encode + decode of one Step and its Act")
    print(f"{'envs':>5} {'robots':>6} {'Step B':>7} {'Act B':>6} {'pair':>7}  "
          f"{'enc step':>8} {'dec step':>8} {'enc act':>8} {'dec act':>8}")
    for envs in ENV_COUNTS:
        step = make_step(envs)
        us = bench_codec(envs, 2000 // scale, rounds)
        print(f"{envs:>5} {len(step.obs):>6} {len(encode(step)):>7} "
              f"{len(encode(answer(step))):>6} {us['pair']:>7.1f}  {us['encode step']:>8.1f} "
              f"{us['decode step']:>8.1f} {us['encode act']:>8.1f} {us['decode act']:>8.1f}")
    log_us = bench_log(2000 // scale, rounds)
    print(f"(b) message log, µs per write of the {len(encode(make_step(1)))} B Step frame: "
          f"{log_us[8]:.2f} (flush every 8, the default), {log_us[1]:.2f} (flush every write)")
    print("(c) round trip, DEALER -> ROUTER (another process), tcp loopback")
    print(f"{'envs':>5} {'bare':>8} {'codec':>8} {'overhead':>9} {'ratio':>6}")
    for envs, us in bench_zmq(2000 // scale, rounds).items():
        print(f"{envs:>5} {us['bare']:>8.1f} {us['codec']:>8.1f} "
              f"{us['codec'] - us['bare']:>9.1f} {us['codec'] / us['bare']:>6.2f}")


if __name__ == "__main__":
    main()
