"""What the wire protocol costs: the codec alone, the message log, and a real ZeroMQ round trip.

    python -m bench.protocol_bench [--quick]

Prints, as medians over interleaved rounds:
  * µs to encode + decode one Step and its Act (and each part), at 4 robots in 1 env and in 64;
  * µs per ``MessageLogWriter.write`` of that Step's frame;
  * µs per round trip over DEALER -> ROUTER on loopback tcp, the ROUTER in another process:
    once with the codec on both sides (the simulator encodes the Step and decodes the Act, the
    learner decodes the Step and encodes an Act), once as a bare exchange of the same frames;
    the difference is what the codec adds to each message, and the ratio is with / without;
  * (d) the floor of this format in Python: the same frames with no check at all (msgpack, one
    numpy array per field, the Step filled in), and msgpack alone;
  * (e) a prototype of a leaner format, NOT the protocol: the same Step, checked as fully, as a
    small header and one blob holding every array (floats, then ints, then bytes), so that each
    kind of value is checked by one scan and each array is a view; timed alone and in (c).
"""

from __future__ import annotations

import argparse
import contextlib
import functools
import multiprocessing
import operator
import statistics
import tempfile
import time
from collections.abc import Callable
from functools import partial
from itertools import compress
from multiprocessing.connection import Connection
from pathlib import Path
from typing import Any, NamedTuple

import msgpack
import numpy as np
import zmq

from protocol import MessageLogWriter, ProtocolError, decode, encode
from protocol.arrays import DTYPES
from protocol.codec import MAX_SEQ
from protocol.messages import OBS_SIZE, PROTOCOL_VERSION, Act, EnvStatus, Step
from protocol.world import MAX_ROBOTS_PER_ENV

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

    Mode b"codec" decodes the Step and encodes its Act; mode b"lean" does the same with a Step
    in the prototype format (e); mode b"bare" sends back the Act frame that one of those last
    produced for a Step frame of that size (so the modes move the same bytes); mode b"stop"
    ends the process.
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
        elif mode == b"lean":
            replies[len(frame)] = encode(answer(lean_decode(frame)))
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

    def with_codec(mode: bytes, encoder: Callable[[Step], bytes]) -> None:
        dealer.send_multipart([mode, encoder(step)])
        decode(dealer.recv())

    def bare(frame: bytes) -> None:
        dealer.send_multipart([b"bare", frame])
        dealer.recv()

    variants = {
        "bare": partial(bare, encode(step)),
        "codec": partial(with_codec, b"codec", encode),
        "bare lean": partial(bare, lean_encode(step)),
        "lean": partial(with_codec, b"lean", lean_encode),
    }
    variants["codec"]()  # the handshakes: the peer is up, and it holds the Act frames for bare
    variants["lean"]()
    return rounds_us(variants, calls, rounds)


# --- (d) the floor of this format, (e) a leaner format: prototypes, not the protocol ---------

STEP_ARRAYS = (
    ("status", "|u1", 0, "envs"),
    ("robots", "<i4", 0, "envs"),
    ("tick", "<i4", 0, "envs"),
    ("terminated", "|b1", 0, "envs"),
    ("truncated", "|b1", 0, "envs"),
    ("success", "|b1", 0, "envs"),
    ("goal", "<f4", 2, "envs"),
    ("cylinder", "<f4", 3, "envs"),
    ("obstacle_counts", "<i4", 0, "envs"),
    ("wall_counts", "<i4", 0, "envs"),
    ("obs", "<f4", OBS_SIZE, "robots"),
    ("reward", "<f4", 0, "robots"),
    ("alive", "|b1", 0, "robots"),
    ("robot_pose", "<f4", 3, "robots"),
    ("obstacles", "<f4", 3, "obstacle_counts"),
    ("walls", "<f4", 5, "wall_counts"),
)
"""A Step's arrays in wire order: (field, dtype code, values per row or 0, what counts the rows)."""


def floor_encode(step: Step) -> bytes:
    """The frame ``encode`` sends, built with no check at all."""
    body: dict[str, Any] = {"v": PROTOCOL_VERSION, "type": "step", "seq": step.seq}
    for name, code, _, _ in STEP_ARRAYS:
        array = getattr(step, name)
        body[name] = {"dtype": code, "shape": array.shape, "data": array.tobytes()}
    return msgpack.packb(body)


def floor_decode(frame: bytes) -> Step:
    """The Step in ``frame``, read with no check at all: msgpack, one array per field."""
    body = msgpack.unpackb(frame)
    fields = {"seq": body["seq"]}
    for name, code, _, _ in STEP_ARRAYS:
        wire = body[name]
        fields[name] = np.ndarray(wire["shape"], DTYPES[code], wire["data"])
    step = object.__new__(Step)
    step.__dict__.update(fields)
    return step


# The prototype's blob: each section one dtype, so one scan checks all its values.
LEAN_SECTIONS = (
    ("<f4", ("goal", "cylinder", "obs", "reward", "robot_pose", "obstacles", "walls")),
    ("<i4", ("robots", "tick", "obstacle_counts", "wall_counts")),
    ("|u1", ("status",)),
    ("|b1", ("terminated", "truncated", "success", "alive")),
)
LEAN_ORDER = tuple(name for _, names in LEAN_SECTIONS for name in names)
LEAN_KEYS = {"v", "type", "seq", "sizes", "data"}
_LEAN_ARRAYS = operator.attrgetter(*LEAN_ORDER)
_LEAN_TYPES = [np.ndarray] * len(LEAN_ORDER)
_LEAN_DTYPES = [DTYPES[code] for code, names in LEAN_SECTIONS for _ in names]
_STATUS_BYTES = bytes(EnvStatus)
_IDLE = bytes(1 if s == EnvStatus.IDLE else 0 for s in range(256))
_NO_SIGN_BIT = bytes(range(0x80))
F4 = DTYPES["<f4"]


class LeanLayout(NamedTuple):
    """Where everything lies in a prototype blob of given sizes (E, R, K, W)."""

    shapes: list[tuple[int, ...]]
    """Each array's shape, in blob order."""
    sections: list[tuple[np.dtype, int, int]]
    """Each section's dtype, item count and byte offset."""
    views: list[tuple[str, int, int, int, tuple[int, ...] | None]]
    """Each array: name, section, first and end item, 2-D shape or None."""
    ends: tuple[int, int, int, int]
    """Where the float, int, status and bool sections end, in bytes."""


@functools.lru_cache(maxsize=256)
def lean_layout(sizes: tuple[int, int, int, int]) -> LeanLayout:
    """Worked out once per sizes, as a real codec would: a run repeats a few sizes."""
    rows = dict(zip(("envs", "robots", "obstacle_counts", "wall_counts"), sizes, strict=True))
    layout = {name: (width, rows[count]) for name, _, width, count in STEP_ARRAYS}
    shapes, sections, views, ends, offset = [], [], [], [], 0
    for index, (code, names) in enumerate(LEAN_SECTIONS):
        items = 0
        for name in names:
            width, n = layout[name]
            shapes.append((n, width) if width else (n,))
            views.append((name, index, items, items + n * (width or 1), (n, width) if width else None))
            items += n * (width or 1)
        sections.append((DTYPES[code], items, offset))
        offset += items * DTYPES[code].itemsize
        ends.append(offset)
    return LeanLayout(shapes, sections, views, tuple(ends))


def lean_encode(step: Step) -> bytes:
    """``{"v", "type": "step", "seq", "sizes": [E, R, K, W], "data": blob}``, checked as
    ``encode`` checks (types, dtypes, shapes, values, counts); ``ValueError`` if refused."""
    arrays = _LEAN_ARRAYS(step)
    if list(map(type, arrays)) != _LEAN_TYPES or [a.dtype for a in arrays] != _LEAN_DTYPES:
        raise ValueError("step: an array is not a numpy array of its dtype")
    if step.status.ndim != 1:
        raise ValueError("step.status: not (E,)")
    sizes = (len(step.status), sum(step.robots.tolist()), sum(step.obstacle_counts.tolist()),
             sum(step.wall_counts.tolist()))
    layout = lean_layout(sizes)
    if [a.shape for a in arrays] != layout.shapes:
        raise ValueError("step: shapes do not match the counts")
    if type(step.seq) is not int or not 0 <= step.seq <= MAX_SEQ:
        raise ValueError("step.seq: not a seq")
    blob = b"".join([a.tobytes() for a in arrays])
    lean_check_values(blob, layout.ends)
    return msgpack.packb({"v": PROTOCOL_VERSION, "type": "step", "seq": step.seq, "sizes": sizes,
                          "data": blob})


def lean_decode(frame: bytes) -> Step:
    """The Step in a prototype frame, with every check ``decode`` makes; ``ProtocolError``."""
    try:
        body = msgpack.unpackb(frame, max_str_len=64, max_array_len=8, max_map_len=8, max_ext_len=0)
    except ValueError as err:
        raise ProtocolError("malformed", f"message: {err}") from None
    if type(body) is not dict or body.keys() != LEAN_KEYS or body["v"] != PROTOCOL_VERSION:
        raise ProtocolError("malformed", "message: not a version-1 prototype Step")
    seq, sizes, blob = body["seq"], body["sizes"], body["data"]
    if type(seq) is not int or not 0 <= seq <= MAX_SEQ:
        raise ProtocolError("bad_field", "step.seq: not a seq")
    if type(sizes) is not list or len(sizes) != 4 or any(type(n) is not int or n < 0 for n in sizes):
        raise ProtocolError("bad_field", "step.sizes: not four counts")
    layout = lean_layout(tuple(sizes))
    if type(blob) is not bytes or len(blob) != layout.ends[-1]:
        raise ProtocolError("bad_field", "step.data: length does not match the sizes")
    lean_check_values(blob, layout.ends)
    sections = [np.frombuffer(blob, dtype, n, offset) for dtype, n, offset in layout.sections]
    fields: dict[str, Any] = {
        name: sections[i][a:b] if shape is None else sections[i][a:b].reshape(shape)
        for name, i, a, b, shape in layout.views
    }
    counts = [sum(fields[name].tolist()) for name in ("robots", "obstacle_counts", "wall_counts")]
    if counts != sizes[1:]:
        raise ProtocolError("bad_field", "step.sizes: the counts do not sum to the sizes")
    fields["seq"] = seq
    step = object.__new__(Step)
    step.__dict__.update(fields)
    return step


def lean_check_values(blob: bytes, ends: tuple[int, int, int, int]) -> None:
    """One scan per section: floats finite, counts non-negative, statuses known, bools 0/1;
    then at most 64 robots an env, none in an idle one."""
    floats, ints, statuses, _ = ends
    high = blob[3:floats:4] if floats <= 4096 else b"\x7f"  # large: numpy decides, as in the codec
    if (0x7F in high or 0xFF in high) and not np.isfinite(np.frombuffer(blob, F4, floats // 4)).all():
        raise ProtocolError("bad_field", "step.data: a float is not finite")
    if blob[floats + 3:ints:4].translate(None, _NO_SIGN_BIT):
        raise ProtocolError("bad_field", "step.data: a count is negative")
    status = blob[ints:statuses]
    if status.translate(None, _STATUS_BYTES) or blob[statuses:].translate(None, b"\x00\x01"):
        raise ProtocolError("bad_field", "step.data: a status or bool byte is out of range")
    robots = np.frombuffer(blob, DTYPES["<i4"], len(status), floats).tolist()
    if status and max(robots) > MAX_ROBOTS_PER_ENV or any(compress(robots, status.translate(_IDLE))):
        raise ProtocolError("bad_field", "step.robots: over 64, or robots in an idle env")


def bench_floor(envs: int, calls: int, rounds: int) -> dict[str, float]:
    """µs of the unchecked floor and of the checked prototype, beside the codec."""
    step = make_step(envs)
    frame, lean = encode(step), lean_encode(step)
    if floor_encode(step) != frame:
        raise AssertionError("floor_encode does not make the codec's bytes")
    pairs = zip(_LEAN_ARRAYS(lean_decode(lean)), _LEAN_ARRAYS(step), strict=True)
    if not all(got.dtype == want.dtype and np.array_equal(got, want) for got, want in pairs):
        raise AssertionError("the prototype does not give back the Step")
    body = msgpack.unpackb(frame)
    return rounds_us(
        {
            "packb": partial(msgpack.packb, body),
            "unpackb": partial(msgpack.unpackb, frame),
            "floor enc": partial(floor_encode, step),
            "floor dec": partial(floor_decode, frame),
            "lean enc": partial(lean_encode, step),
            "lean dec": partial(lean_decode, lean),
        },
        calls,
        rounds,
    )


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
    print("(c) round trip, DEALER -> ROUTER (another process), tcp loopback; lean: prototype (e)")
    print(f"{'envs':>5} {'bare':>8} {'codec':>8} {'overhead':>9} {'ratio':>6}  "
          f"{'bare lean':>9} {'lean':>8} {'overhead':>9}")
    for envs, us in bench_zmq(2000 // scale, rounds).items():
        print(f"{envs:>5} {us['bare']:>8.1f} {us['codec']:>8.1f} "
              f"{us['codec'] - us['bare']:>9.1f} {us['codec'] / us['bare']:>6.2f}  "
              f"{us['bare lean']:>9.1f} {us['lean']:>8.1f} {us['lean'] - us['bare lean']:>9.1f}")
    print("(d) floor of this format, no checks: msgpack alone, and frames built/read unchecked")
    print("(e) prototype, not the protocol: one header + one blob, checked like the codec")
    print(f"{'envs':>5} {'Step B':>7} {'packb':>7} {'unpackb':>8} {'floor enc':>9} {'floor dec':>9}  "
          f"{'lean B':>6} {'lean enc':>8} {'lean dec':>8}")
    for envs in ENV_COUNTS:
        step = make_step(envs)
        us = bench_floor(envs, 2000 // scale, rounds)
        print(f"{envs:>5} {len(encode(step)):>7} {us['packb']:>7.1f} {us['unpackb']:>8.1f} "
              f"{us['floor enc']:>9.1f} {us['floor dec']:>9.1f}  {len(lean_encode(step)):>6} "
              f"{us['lean enc']:>8.1f} {us['lean dec']:>8.1f}")


if __name__ == "__main__":
    main()
