"""What the wire protocol costs: the codec alone, the message log, and a real ZeroMQ round trip,
for both protocol versions side by side.

    python -m bench.protocol_bench [--quick]

Prints, as medians over interleaved rounds:
  * (a) µs to encode + decode one Step and its Act (and each part), at 4 robots in 1 env and in
    64, in version 1 (msgpack maps) and version 2 (a header and raw blobs, protocol.binary);
  * (b) µs per ``MessageLogWriter.write`` of that Step's frame;
  * (c) µs per round trip over DEALER -> ROUTER on loopback tcp, the ROUTER in another process:
    for each version once with the codec on both sides (the simulator encodes the Step and
    decodes the Act, the learner decodes the Step and encodes an Act), once as a bare echo of
    the same frames; the difference is what the codec adds to a round trip;
  * (d) the floor of version 1's format in Python: the same frames with no check at all
    (msgpack, one numpy array per field, the Step filled in), and msgpack alone;
  * (f) the same round trips with the sockets driven as sim_server/client.py and
    learner/server.py drive them (a Poller holding the socket and its connection monitor, the
    learner's non-blocking receive after its poll), against the bare echo: what polling costs;
  * (g) the same round trips with both sides spinning on non-blocking receives, so that neither
    process ever sleeps: what is left of the codec's overhead when no process has to wake up
    (it keeps both cores busy, so it is a measurement, not a way to run);
  * (h) the round trips of (c) over ipc:// (a Unix-domain socket) instead of tcp loopback, which
    ``endpoint: ipc://PATH`` in a run's config selects;
  * (i) the round trips of (c) with the ROUTER a thread of this process, over inproc://: no
    ZeroMQ I/O thread and no second process to wake, one GIL for both sides; what a simulator
    run inside the learner's process would pay.

``round_trip_figures()`` returns (c) as numbers, for bench/all.py's table.
"""

from __future__ import annotations

import argparse
import contextlib
import multiprocessing
import statistics
import tempfile
import threading
import time
from collections.abc import Callable
from functools import partial
from multiprocessing.connection import Connection
from multiprocessing.process import BaseProcess
from pathlib import Path
from typing import Any, Literal

import msgpack
import numpy as np
import zmq

from protocol import MessageLogWriter, decode, encode
from protocol.arrays import DTYPES
from protocol.messages import OBS_SIZE, Act, EnvStatus, Step

ROBOTS_PER_ENV = 4
ENV_COUNTS = (1, 64)
VERSIONS = (1, 2)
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


def bench_codec(envs: int, version: int, calls: int, rounds: int) -> dict[str, float]:
    step = make_step(envs)
    act = answer(step)
    step_frame, act_frame = encode(step, version), encode(act, version)

    def pair() -> None:
        decode(encode(step, version))
        decode(encode(act, version))

    return rounds_us(
        {
            "pair": pair,
            "encode step": lambda: encode(step, version),
            "decode step": lambda: decode(step_frame),
            "encode act": lambda: encode(act, version),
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


# --- (c) a real round trip, (f) with the sockets driven as the processes drive them ----------


Waiting = Literal["block", "poll", "spin"]
"""How each side waits for the other's message: a blocking receive, a Poller as the project's
processes use, or a loop of non-blocking receives that never sleeps."""

Transport = Literal["tcp", "ipc", "inproc"]


def _bind(router: zmq.Socket, transport: Transport, folder: str) -> str:
    """Bind to a free loopback port, a socket file in ``folder`` or an in-process name; the
    endpoint to connect to."""
    if transport == "tcp":
        return f"tcp://127.0.0.1:{router.bind_to_random_port('tcp://127.0.0.1')}"
    endpoint = f"ipc://{folder}/bench.sock" if transport == "ipc" else "inproc://bench"
    router.bind(endpoint)
    return endpoint


def serve(conn: Connection, waiting: Waiting, transport: Transport = "tcp", folder: str = "",
          context: zmq.Context | None = None) -> None:
    """The learner side, in its own process (or a thread sharing the DEALER's ``context``, for
    inproc): answer each [mode, frame] from a DEALER.

    Mode b"1" or b"2" decodes the Step and encodes its Act in that version; mode b"bare" sends
    back the Act frame that one of those last produced for a Step frame of that size (so bare
    and codec move the same bytes); mode b"stop" ends the process. ``waiting``: "poll" waits in
    a Poller and receives without blocking, as learner/server.py does; ``folder`` holds the
    socket file of an ipc ``transport``.
    """
    own_context = context is None
    context = context or zmq.Context()
    router = context.socket(zmq.ROUTER)
    router.linger = 0
    conn.send(_bind(router, transport, folder))
    poller = zmq.Poller()
    poller.register(router, zmq.POLLIN)
    replies: dict[int, bytes] = {}
    while True:
        if waiting == "poll":
            ready = dict(poller.poll(TIMEOUT_MS))
            if router not in ready:
                continue
            identity, mode, frame = router.recv_multipart(zmq.NOBLOCK)
        elif waiting == "spin":
            identity, mode, frame = _spin(partial(router.recv_multipart, zmq.NOBLOCK))
        else:
            identity, mode, frame = router.recv_multipart()
        if mode in (b"1", b"2"):
            replies[len(frame)] = encode(answer(decode(frame)), int(mode))
        router.send_multipart([identity, replies.get(len(frame), b"")])
        if mode == b"stop":
            break
    router.close()
    if own_context:
        context.term()


def _spin(receive: Callable[[], Any]) -> Any:
    """Call a non-blocking ``receive`` until it returns, for at most TIMEOUT_MS."""
    deadline = time.monotonic() + TIMEOUT_MS / 1000
    while time.monotonic() < deadline:
        with contextlib.suppress(zmq.Again):
            return receive()
    raise RuntimeError("no answer")


def bench_zmq(calls: int, rounds: int, waiting: Waiting = "block",
              transport: Transport = "tcp") -> dict[int, dict[str, float]]:
    with tempfile.TemporaryDirectory() as folder:
        return _bench_zmq_in(folder, calls, rounds, waiting, transport)


def _bench_zmq_in(folder: str, calls: int, rounds: int, waiting: Waiting,
                  transport: Transport) -> dict[int, dict[str, float]]:
    spawn = multiprocessing.get_context("spawn")
    ours, theirs = spawn.Pipe()
    context = zmq.Context()
    peer: threading.Thread | BaseProcess
    if transport == "inproc":
        peer = threading.Thread(target=serve, args=(theirs, waiting, transport, folder, context),
                                daemon=True)
    else:
        peer = spawn.Process(target=serve, args=(theirs, waiting, transport, folder), daemon=True)
    peer.start()
    dealer = context.socket(zmq.DEALER)
    dealer.linger = 0
    dealer.rcvtimeo = TIMEOUT_MS
    monitor = None
    try:
        if not ours.poll(TIMEOUT_MS / 1000):
            raise RuntimeError("the ROUTER process did not start")
        dealer.connect(ours.recv())
        receive: Callable[[], bytes] = dealer.recv
        if waiting == "poll":
            monitor = dealer.get_monitor_socket(zmq.EVENT_DISCONNECTED)
            receive = _polled_receiver(dealer, monitor)
        elif waiting == "spin":
            receive = partial(_spin, partial(dealer.recv, zmq.NOBLOCK))
        return {envs: _round_trips(dealer, receive, envs, calls, rounds) for envs in ENV_COUNTS}
    finally:
        with contextlib.suppress(zmq.Again):  # never connected: the peer is terminated below
            dealer.send_multipart([b"stop", b""], flags=zmq.NOBLOCK)
        peer.join(TIMEOUT_MS / 1000)
        stuck_thread = peer.is_alive() and not isinstance(peer, BaseProcess)
        if peer.is_alive() and not stuck_thread:
            peer.terminate()
        if monitor is not None:
            dealer.disable_monitor()
            monitor.close(linger=0)
        dealer.close()
        if not stuck_thread:  # a thread's socket still open in this context would hold term() forever
            context.term()


def _polled_receiver(dealer: zmq.Socket, monitor: zmq.Socket) -> Callable[[], bytes]:
    """A receive as sim_server/client.py's: a Poller of the socket and its connection monitor,
    a deadline, ``recv_multipart`` once the poll says so."""
    poller = zmq.Poller()
    poller.register(dealer, zmq.POLLIN)
    poller.register(monitor, zmq.POLLIN)

    def receive() -> bytes:
        deadline = time.monotonic() + TIMEOUT_MS / 1000
        while (remaining := deadline - time.monotonic()) > 0:
            if dealer in dict(poller.poll(remaining * 1000)):
                return dealer.recv_multipart()[0]
        raise RuntimeError("no answer")

    return receive


def _round_trips(dealer: zmq.Socket, receive: Callable[[], bytes], envs: int, calls: int,
                 rounds: int) -> dict[str, float]:
    step = make_step(envs)

    def with_codec(version: int) -> None:
        dealer.send_multipart([b"%d" % version, encode(step, version)])
        decode(receive())

    def bare(frame: bytes) -> None:
        dealer.send_multipart([b"bare", frame])
        receive()

    variants: dict[str, Callable[[], None]] = {}
    for version in VERSIONS:
        variants[f"bare v{version}"] = partial(bare, encode(step, version))
        variants[f"v{version}"] = partial(with_codec, version)
        variants[f"v{version}"]()  # the handshake: the peer is up, and holds the Act for bare
    return rounds_us(variants, calls, rounds)


def round_trip_figures(quick: bool = False) -> dict[int, dict[str, float]]:
    """(c) by envs per message: µs per round trip bare and with each version's codec, and the
    overhead of each version over the bare echo of its own frames (medians)."""
    scale, rounds = (10, 3) if quick else (1, 7)
    return _with_overheads(bench_zmq(2000 // scale, rounds))


def _with_overheads(figures: dict[int, dict[str, float]]) -> dict[int, dict[str, float]]:
    for us in figures.values():
        for version in VERSIONS:
            us[f"v{version} overhead"] = us[f"v{version}"] - us[f"bare v{version}"]
    return figures


# --- (d) the floor of version 1's format -----------------------------------------------------

STEP_ARRAYS = ("status", "robots", "tick", "terminated", "truncated", "success", "goal", "cylinder",
               "obstacle_counts", "wall_counts", "obs", "reward", "alive", "robot_pose", "obstacles",
               "walls")
"""A Step's arrays in version 1's wire order."""
CODES = {"status": "|u1", "robots": "<i4", "tick": "<i4", "obstacle_counts": "<i4", "wall_counts": "<i4",
         "terminated": "|b1", "truncated": "|b1", "success": "|b1", "alive": "|b1"}
"""Each array's dtype code, where it is not float32."""


def floor_encode(step: Step) -> bytes:
    """The frame ``encode`` sends, built with no check at all."""
    body: dict[str, Any] = {"v": 1, "type": "step", "seq": step.seq}
    for name in STEP_ARRAYS:
        array = getattr(step, name)
        body[name] = {"dtype": CODES.get(name, "<f4"), "shape": array.shape, "data": array.tobytes()}
    return msgpack.packb(body)


def floor_decode(frame: bytes) -> Step:
    """The Step in ``frame``, read with no check at all: msgpack, one array per field."""
    body = msgpack.unpackb(frame)
    fields = {"seq": body["seq"]}
    for name in STEP_ARRAYS:
        wire = body[name]
        fields[name] = np.ndarray(wire["shape"], DTYPES[CODES.get(name, "<f4")], wire["data"])
    step = object.__new__(Step)
    step.__dict__.update(fields)
    return step


def bench_floor(envs: int, calls: int, rounds: int) -> dict[str, float]:
    """µs of the unchecked floor, beside the codec."""
    step = make_step(envs)
    frame = encode(step)
    if floor_encode(step) != frame:
        raise AssertionError("floor_encode does not make the codec's bytes")
    body = msgpack.unpackb(frame)
    return rounds_us(
        {
            "packb": partial(msgpack.packb, body),
            "unpackb": partial(msgpack.unpackb, frame),
            "floor enc": partial(floor_encode, step),
            "floor dec": partial(floor_decode, frame),
        },
        calls,
        rounds,
    )


# --- report --------------------------------------------------------------------------------


def main(argv: list[str] | None = None) -> dict[int, dict[str, float]]:
    """Print (a)-(i); return (c) (``round_trip_figures``), for bench.all."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="10x fewer calls, 3 rounds")
    args = parser.parse_args(argv)
    scale, rounds = (10, 3) if args.quick else (1, 7)

    print(f"tether protocol bench: medians of {rounds} rounds, µs")
    print("(a) codec, encode + decode of one Step and its Act")
    print(f"{'envs':>5} {'robots':>6} {'ver':>3} {'Step B':>7} {'Act B':>6} {'pair':>7}  "
          f"{'enc step':>8} {'dec step':>8} {'enc act':>8} {'dec act':>8}")
    for envs in ENV_COUNTS:
        step = make_step(envs)
        pairs = {}
        for version in VERSIONS:
            us = bench_codec(envs, version, 2000 // scale, rounds)
            pairs[version] = us["pair"]
            print(f"{envs:>5} {len(step.obs):>6} {version:>3} {len(encode(step, version)):>7} "
                  f"{len(encode(answer(step), version)):>6} {us['pair']:>7.1f}  "
                  f"{us['encode step']:>8.1f} {us['decode step']:>8.1f} {us['encode act']:>8.1f} "
                  f"{us['decode act']:>8.1f}")
        print(f"{'':>5} v2 / v1 pair: {pairs[2] / pairs[1]:.2f}")
    log_us = bench_log(2000 // scale, rounds)
    print(f"(b) message log, µs per write of the {len(encode(make_step(1)))} B Step frame: "
          f"{log_us[8]:.2f} (flush every 8, the default), {log_us[1]:.2f} (flush every write)")
    print("(c) round trip, DEALER -> ROUTER (another process), tcp loopback, blocking receives")
    trips = round_trip_figures(args.quick)
    _print_round_trips(trips)
    print("(d) floor of version 1's format, no checks: msgpack alone, and frames built/read unchecked")
    print(f"{'envs':>5} {'Step B':>7} {'packb':>7} {'unpackb':>8} {'floor enc':>9} {'floor dec':>9}")
    for envs in ENV_COUNTS:
        us = bench_floor(envs, 2000 // scale, rounds)
        print(f"{envs:>5} {len(encode(make_step(envs))):>7} {us['packb']:>7.1f} {us['unpackb']:>8.1f} "
              f"{us['floor enc']:>9.1f} {us['floor dec']:>9.1f}")
    print("(f) round trip as (c), the sockets polled as sim_server/client.py and learner/server.py do")
    _print_round_trips(_with_overheads(bench_zmq(2000 // scale, rounds, waiting="poll")))
    print("(g) round trip as (c), both sides spinning on non-blocking receives: no process sleeps")
    _print_round_trips(_with_overheads(bench_zmq(2000 // scale, rounds, waiting="spin")))
    print("(h) round trip as (c) over ipc:// (a Unix-domain socket) instead of tcp loopback")
    _print_round_trips(_with_overheads(bench_zmq(2000 // scale, rounds, transport="ipc")))
    print("(i) round trip as (c), the ROUTER a thread of this process over inproc://")
    _print_round_trips(_with_overheads(bench_zmq(2000 // scale, rounds, transport="inproc")))
    return trips


def _print_round_trips(figures: dict[int, dict[str, float]]) -> None:
    print(f"{'envs':>5} {'ver':>3} {'bare':>8} {'codec':>8} {'overhead':>9} {'ratio':>6}")
    for envs, us in figures.items():
        for version in VERSIONS:
            bare, codec = us[f"bare v{version}"], us[f"v{version}"]
            print(f"{envs:>5} {version:>3} {bare:>8.1f} {codec:>8.1f} {us[f'v{version} overhead']:>9.1f} "
                  f"{codec / bare:>6.2f}")
        print(f"{'':>5} overhead v2 / v1: {us['v2 overhead'] / us['v1 overhead']:.2f}")


if __name__ == "__main__":
    main()
