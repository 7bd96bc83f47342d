"""Hypothesis strategies for bad messages: each one must be refused with a typed Error.

A ``BadMessage`` is the frames to send, the Error code the receiver must answer with, and the
seq that Error must echo. Each is wrong in one way, for the receiver's view of the sender:
- a structurally valid msgpack envelope of any message type with one defect: wrong version,
  type, key, value type, range, enum, dtype, shape, data length, NaN/inf, bool byte, status,
  count, or a msgpack trick (ext type, int key, deep nesting, too many items, trailing bytes);
- a valid message that is wrong for the session: out of turn, a Step with the wrong seq or
  number of envs, claiming an episode the learner never started or with other robots than
  it started, an Act the simulator's worlds cannot take;
- a truncated valid frame, bounded random bytes, or several frames where one belongs.
The expected code follows from how the message was built, not from the codec under test;
only random bytes take the local codec's verdict (the check there is that the receiver agrees
and answers). Frames over the size limits are too big to draw: ``oversized``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import msgpack
import numpy as np
import zmq
from hypothesis import strategies as st

from protocol.codec import (
    MAX_MESSAGE_BYTES,
    MAX_SEQ,
    MAX_STR_LEN,
    TRANSPORT_LIMIT_BYTES,
    ProtocolError,
    decode,
    encode,
)
from protocol.messages import ERROR_CODES, OBS_SIZE, Act, EnvStatus, Error, Goodbye, Hello, Step, Welcome
from protocol.world import EpisodeSpec, WorldSettings
from sim_server.physics import MAX_ATTACHED_ROBOTS


@dataclass(frozen=True)
class BadMessage:
    """Frames to send, and the Error they must be answered with."""

    what: str
    frames: tuple[bytes, ...]
    code: str
    echo: int = -1


@dataclass(frozen=True)
class LearnerView:
    """What the learner knows of the sender: nothing, or a session of ``n_envs`` envs whose next
    Step is ``next_seq`` and whose env 0 runs an episode of ``episode_robots`` (0: none)."""

    said_hello: bool
    n_envs: int = 1
    next_seq: int = 0
    episode_robots: int = 0


@dataclass(frozen=True)
class SimView:
    """What the simulator waits for: a Welcome, or the Act for its Step ``seq`` of ``rows``
    robot rows over ``n_envs`` envs."""

    handshake: bool
    seq: int = 0
    rows: int = 0
    n_envs: int = 1


# --- valid messages ---------------------------------------------------------------------------

KINDS = ("hello", "welcome", "step", "act", "error", "goodbye")
names = st.text(max_size=12)
wire_ints = st.integers(-(2**63), 2**64 - 1)
"""Every integer msgpack can carry."""
seqs = st.integers(0, MAX_SEQ)
statuses = st.sampled_from(list(EnvStatus))
env_counts = st.integers(1, 4)
robot_counts = st.integers(0, 4)
row_counts = st.integers(0, 8)
not_finite = st.sampled_from([math.nan, math.inf, -math.inf])


def make_step(seq: int, status: list[int], robots: list[int], counts: list[int], seed: int) -> Step:
    """A valid Step; ``counts`` obstacles and walls per env, values drawn from ``seed``."""
    rng = np.random.default_rng(seed)
    envs, rows, listed = len(status), sum(robots), sum(counts)

    def floats(*shape: int) -> np.ndarray:
        return rng.standard_normal(shape).astype(np.float32)

    def flags(n: int) -> np.ndarray:
        return rng.random(n) < 0.5

    return Step(seq=seq, status=np.array(status, np.uint8), robots=np.array(robots, np.int32),
                tick=rng.integers(0, 5000, envs).astype(np.int32), terminated=flags(envs),
                truncated=flags(envs), success=flags(envs), goal=floats(envs, 2),
                cylinder=floats(envs, 3), obs=floats(rows, OBS_SIZE), reward=floats(rows),
                alive=flags(rows), robot_pose=floats(rows, 3),
                obstacle_counts=np.array(counts, np.int32), obstacles=floats(listed, 3),
                wall_counts=np.array(counts, np.int32), walls=floats(listed, 5))


@st.composite
def steps(draw, seq=seqs, status=statuses, envs=env_counts, robots=robot_counts) -> Step:
    n = draw(envs)
    statuses = [int(draw(status)) for _ in range(n)]
    counts = [0 if s == EnvStatus.IDLE else draw(robots) for s in statuses]
    listed = draw(st.lists(st.integers(0, 2), min_size=n, max_size=n))
    return make_step(draw(seq), statuses, counts, listed, draw(st.integers(0, 2**32 - 1)))


worlds = st.builds(
    WorldSettings, proximity=st.sampled_from(["paper", "original"]),
    goal=st.sampled_from(["random", "fixed"]), proximity_penalty=st.sampled_from(["paper", "original"]),
    success_radius_m=st.floats(0.1, 19.9), max_ticks=st.integers(1, 10**6))
SCENARIO_PARAMS = {"open": st.just({}), "cylinders": st.fixed_dictionaries({"obstacles": st.integers(0, 64)}),
                   "gate": st.fixed_dictionaries({"gate_opening_m": st.floats(4.0, 10.0)})}
"""Each built-in scenario's parameters, drawn over their whole range."""
specs = st.sampled_from(sorted(SCENARIO_PARAMS)).flatmap(lambda scenario: st.builds(
    EpisodeSpec, env=st.integers(0, 3), seed=st.integers(0, 2**63 - 1), robots=st.integers(1, 8),
    scenario=st.just(scenario), params=SCENARIO_PARAMS[scenario], failure_max_fraction=st.floats(0.0, 1.0)))
resets = st.lists(specs, max_size=3, unique_by=lambda spec: spec.env).map(tuple)


def acts(seq=seqs, rows=row_counts, reset=resets) -> st.SearchStrategy[Act]:
    return st.builds(lambda s, r, specs, seed: Act(seq=s, actions=_floats(seed, r, 2), resets=specs),
                     seq, rows, reset, st.integers(0, 2**32 - 1))


def _floats(seed: int, *shape: int) -> np.ndarray:
    return np.random.default_rng(seed).uniform(-1, 1, shape).astype(np.float32)


hellos = st.builds(Hello, sim_name=names, n_envs=st.integers(1, 8), pid=st.integers(0, 2**32 - 1))
welcomes = st.builds(Welcome, run_id=names, world=worlds)
errors = st.builds(Error, code=st.sampled_from(ERROR_CODES), detail=names, seq=st.integers(-1, MAX_SEQ))
goodbyes = st.builds(Goodbye, reason=names)
messages = st.one_of(hellos, welcomes, steps(), acts(), errors, goodbyes)


def body(message) -> dict:
    """The wire map of a valid message, to be spoilt."""
    return msgpack.unpackb(encode(message), raw=False)


# --- one defect in an otherwise valid envelope ------------------------------------------------

INT, STR, ARRAY, MAP, LIST = "int", "str", "array", "map", "list"
STEP_ARRAYS = ("status", "robots", "tick", "terminated", "truncated", "success", "goal", "cylinder",
               "obs", "reward", "alive", "robot_pose", "obstacle_counts", "obstacles", "wall_counts",
               "walls")
FIELDS = {
    "hello": {"sim_name": STR, "n_envs": INT, "pid": INT},
    "welcome": {"run_id": STR, "world": MAP},
    "step": {"seq": INT, **dict.fromkeys(STEP_ARRAYS, ARRAY)},
    "act": {"seq": INT, "actions": ARRAY, "resets": LIST},
    "error": {"code": STR, "detail": STR, "seq": INT},
    "goodbye": {"reason": STR},
}
WRONG_TYPE = {
    INT: st.one_of(st.text(max_size=4), st.floats(), st.booleans(), st.none(), st.binary(max_size=4)),
    STR: st.one_of(wire_ints, st.floats(), st.booleans(), st.none(), st.binary(max_size=4)),
    ARRAY: st.one_of(wire_ints, st.text(max_size=4), st.none(), st.lists(st.floats(), max_size=4),
                     st.binary(max_size=8)),
    MAP: st.one_of(wire_ints, st.text(max_size=4), st.none(), st.lists(wire_ints, max_size=3)),
    LIST: st.one_of(wire_ints, st.text(max_size=4), st.none(), st.just({"env": 0})),
}
_BELOW, _ABOVE = st.integers(-(2**63), -1), st.integers(MAX_SEQ + 1, 2**64 - 1)
OUT_OF_RANGE = {
    "n_envs": st.one_of(st.integers(-(2**63), 0), st.integers(65537, 2**64 - 1)),
    "pid": st.one_of(_BELOW, st.integers(2**32, 2**64 - 1)),
    "seq": st.one_of(_BELOW, _ABOVE),
}
FLOAT_ARRAYS = {"goal", "cylinder", "obs", "reward", "robot_pose", "obstacles", "walls", "actions"}
BOOL_ARRAYS = {"terminated", "truncated", "success", "alive"}
COUNTS = ("tick", "robots", "obstacle_counts", "wall_counts")
DTYPES = ("<f4", "<i4", "|u1", "|b1", "<f8", ">f4", "<i8", "float32", "")


def _field(draw, b: dict, kind: str | None = None) -> str:
    fields = [name for name, k in FIELDS[b["type"]].items() if kind in (None, k)]
    return draw(st.sampled_from(fields))


def _arrays(b: dict, want: set[str] | None = None, non_empty: bool = False) -> list[str]:
    return [name for name, k in FIELDS[b["type"]].items()
            if k == ARRAY and (want is None or name in want) and (not non_empty or b[name]["data"])]


# Each defect takes a valid body and a draw; it returns (frame, code, what, field_level):
# field_level says the codec reads the envelope before refusing, so a valid seq is echoed.

def _version(draw, b):
    b["v"] = draw(st.integers(-(2**63), 2**64 - 1).filter(lambda v: v != 1))
    return b, "version", "v: other protocol version", False


def _bad_envelope(draw, b):
    how = draw(st.sampled_from(["v type", "no v", "no type", "type", "not a map"]))
    if how == "v type":
        b["v"] = draw(st.one_of(st.just("1"), st.just(1.0), st.none(), st.booleans()))
    elif how.startswith("no "):
        del b[how[3:]]
    elif how == "type":
        b["type"] = draw(st.one_of(st.text(max_size=8).filter(lambda t: t not in KINDS), wire_ints))
    else:
        b = draw(st.one_of(st.lists(wire_ints, max_size=3), wire_ints, st.text(max_size=5)))
    return b, "malformed", f"envelope: {how}", False


def _missing(draw, b):
    name = _field(draw, b)
    del b[name]
    return b, "bad_field", f"{name} missing", True


OPTIONAL_KEYS = {"versions", "version"}
"""Keys of the handshake that a version-1 peer leaves out: not extra, when valid."""


def _extra(draw, b):
    name = draw(st.text(min_size=1, max_size=8).filter(lambda k: k not in b and k not in OPTIONAL_KEYS))
    b[name] = draw(wire_ints)
    return b, "bad_field", f"extra key {name!r}", True


def _wrong_type(draw, b):
    name = _field(draw, b)
    b[name] = draw(WRONG_TYPE[FIELDS[b["type"]][name]])
    return b, "bad_field", f"{name} of the wrong type", True


def _out_of_range(draw, b):
    name = draw(st.sampled_from([n for n in FIELDS[b["type"]] if n in OUT_OF_RANGE]))
    b[name] = draw(OUT_OF_RANGE[name])
    if b["type"] == "error" and name == "seq" and b[name] == -1:
        b[name] = -2  # -1 is an Error's "no seq"
    return b, "bad_field", f"{name} out of range", True


def _long_string(draw, b):
    name = _field(draw, b, STR)
    b[name] = draw(st.sampled_from("xé€")) * draw(st.integers(MAX_STR_LEN + 1, 6000))
    return b, "too_large", f"{name} too long", True


def _array(draw, b):
    name = draw(st.sampled_from(_arrays(b)))
    a = b[name]
    how = draw(st.sampled_from(["dtype", "data length", "shape", "dims", "keys", "data type"]))
    if how == "dtype":
        a["dtype"] = draw(st.sampled_from(DTYPES).filter(lambda d: d != a["dtype"]))
    elif how == "data length":
        a["data"] = a["data"][:-1] if a["data"] and draw(st.booleans()) else a["data"] + b"\0" * draw(
            st.integers(1, 8))
    elif how == "shape":
        a["shape"] = draw(st.sampled_from([[*a["shape"], 1], [1, *a["shape"]], [math.prod(a["shape"])]])
                          .filter(lambda s: s != a["shape"]))
    elif how == "dims":
        a["shape"] = draw(st.sampled_from([[-1], ["2"], [1.0], 3, None, {"n": 1}]))
    elif how == "keys":
        del a[draw(st.sampled_from(sorted(a)))]
        if draw(st.booleans()):
            a["bytes"] = b""
    else:
        a["data"] = draw(st.one_of(st.text(max_size=4), st.lists(st.integers(0, 255), max_size=4)))
    return b, "bad_field", f"{name}: {how}", True


def _not_finite(draw, b):
    name = draw(st.sampled_from(_arrays(b, FLOAT_ARRAYS, non_empty=True)))
    b[name]["data"] = _set(b[name]["data"], "<f4", draw, draw(not_finite))
    return b, "bad_field", f"{name}: not finite", True


def _bool_byte(draw, b):
    name = draw(st.sampled_from(_arrays(b, BOOL_ARRAYS, non_empty=True)))
    b[name]["data"] = _set(b[name]["data"], "|u1", draw, draw(st.integers(2, 255)))
    return b, "bad_field", f"{name}: bool byte", True


def _step_values(draw, b):
    how = draw(st.sampled_from(["status", "negative", "robots", "idle with robots"]))
    if how == "status":
        b["status"]["data"] = _set(b["status"]["data"], "|u1", draw, draw(st.integers(4, 255)))
    elif how == "negative":
        name = draw(st.sampled_from(COUNTS))
        b[name]["data"] = _set(b[name]["data"], "<i4", draw, draw(st.integers(-(2**31), -1)))
    elif how == "robots":
        b["robots"]["data"] = _set(b["robots"]["data"], "<i4", draw, draw(st.integers(65, 2**31 - 1)))
    else:
        env = draw(st.integers(0, len(b["status"]["data"]) - 1))
        b["status"]["data"] = _set(b["status"]["data"], "|u1", draw, EnvStatus.IDLE, env)
        robots = np.frombuffer(b["robots"]["data"], "<i4")
        b["robots"]["data"] = _set(b["robots"]["data"], "<i4", draw, max(1, int(robots[env])), env)
    return b, "bad_field", f"step.{how}", True


WORLD_WRONG = {
    "proximity": st.text(max_size=6).filter(lambda v: v not in ("paper", "original")),
    "goal": st.one_of(wire_ints, st.text(max_size=6).filter(lambda v: v not in ("random", "fixed"))),
    "proximity_penalty": st.sampled_from(["", "Paper", "originals"]),
    "success_radius_m": st.sampled_from([0.0, -1.0, 20.0, 1e300, math.nan, math.inf, "1.5"]),
    "max_ticks": st.sampled_from([0, -5, 10**6 + 1, 2**63, 5.0, True]),
}
SPEC_WRONG = {
    "env": st.sampled_from([-1, 65536, 2**40, "0"]),
    "seed": st.sampled_from([-1, 2**63, 2**64 - 1, 1.5]),
    "robots": st.sampled_from([0, 65, -1, None]),
    "scenario": st.text(max_size=6).filter(lambda v: v not in ("open", "cylinders", "gate")),
    "obstacles": st.sampled_from([-1, 65, 2.0]),
    "gate_opening_m": st.sampled_from([3.99, 10.01, math.nan, math.inf, 0.0]),
    "failure_max_fraction": st.sampled_from([-0.01, 1.01, math.nan]),
}


def _world(draw, b):
    key = draw(st.sampled_from([*WORLD_WRONG, "extra"]))
    b["world"][key] = draw(WORLD_WRONG.get(key, wire_ints))
    return b, "bad_field", f"world.{key}", True


def _reset(draw, b):
    if not b["resets"]:
        b["resets"].append(body(Act(seq=0, actions=np.zeros((0, 2), np.float32),
                                    resets=(draw(specs),)))["resets"][0])
    i = draw(st.integers(0, len(b["resets"]) - 1))
    how = draw(st.sampled_from([*SPEC_WRONG, "missing", "extra", "not a map", "twice"]))
    spec = b["resets"][i]
    if how in SPEC_WRONG:
        spec[how] = draw(SPEC_WRONG[how])
    elif how == "missing":
        del spec[draw(st.sampled_from(["env", "seed", "robots"]))]
    elif how == "extra":
        spec["colour"] = "red"
    elif how == "not a map":
        b["resets"][i] = draw(st.one_of(wire_ints, st.text(max_size=3), st.none()))
    else:
        b["resets"].append(dict(spec))
    return b, "bad_field", f"resets[{i}]: {how}", True


def _versions(draw, b):
    """A handshake's protocol versions out of their bounds or of the wrong type."""
    if b["type"] == "hello":
        b["versions"] = draw(st.one_of(
            st.just([]), st.lists(st.integers(1, 3), min_size=17, max_size=20),
            st.lists(st.one_of(st.integers(-5, 0), st.integers(65536, 2**40), st.text(max_size=2),
                               st.floats()), min_size=1, max_size=3),
            wire_ints, st.text(max_size=3)))
    else:
        b["version"] = draw(st.one_of(st.integers(-(2**63), 0), st.integers(65536, 2**64 - 1),
                                      st.floats(), st.text(max_size=3), st.none()))
    return b, "bad_field", f"{b['type']}.version(s) out of bounds", True


def _error_code(draw, b):
    b["code"] = draw(st.text(max_size=12).filter(lambda c: c not in ERROR_CODES))
    return b, "bad_field", "error.code unknown", True


def _msgpack_trick(draw, b):
    """Frames msgpack itself refuses: they never reach the envelope."""
    how = draw(st.sampled_from(["ext", "int key", "deep", "wide map", "trailing"]))
    name = _field(draw, b)
    code = "too_large" if how == "wide map" else "malformed"
    if how == "ext":
        b[name] = draw(st.one_of(
            st.builds(msgpack.ExtType, st.integers(0, 127), st.binary(min_size=1, max_size=4)),
            st.builds(msgpack.Timestamp, st.integers(0, 2**34), st.integers(0, 999_999_999))))
    elif how == "int key":
        b[name] = {draw(wire_ints): 1}
    elif how == "wide map":
        b.update({f"k{i}": i for i in range(33 - len(b) + draw(st.integers(0, 3)))})
    elif how == "deep":
        return _with_raw(b, name, b"\x91" * draw(st.integers(1100, 3000)) + b"\xc0"), code, how, False
    else:
        return msgpack.packb(b) + draw(st.binary(min_size=1, max_size=8)), code, how, False
    return msgpack.packb(b), code, how, False


def _wide_list(draw, b):
    b["resets"] = [0] * draw(st.integers(65537, 70000))
    return msgpack.packb(b), "too_large", "resets: too many items", False


def _set(data: bytes, dtype: str, draw, value, index: int | None = None) -> bytes:
    """``data`` (an array of ``dtype``) with one element, drawn or given, set to ``value``."""
    a = np.frombuffer(data, dtype).copy()
    a[draw(st.integers(0, len(a) - 1)) if index is None else index] = value
    return a.tobytes()


def _with_raw(b: dict, name: str, raw: bytes) -> bytes:
    """The frame of ``b`` with field ``name`` replaced by ``raw`` msgpack bytes."""
    rest = {k: v for k, v in b.items() if k != name}
    pairs = b"".join(msgpack.packb(k) + msgpack.packb(v) for k, v in rest.items())
    return b"\xde" + (len(rest) + 1).to_bytes(2, "big") + pairs + msgpack.packb(name) + raw


DEFECTS = {
    kind: [_version, _bad_envelope, _missing, _extra, _wrong_type, _msgpack_trick]
    for kind in KINDS
}
for _kind in ("hello", "step", "act", "error"):
    DEFECTS[_kind].append(_out_of_range)
for _kind in ("hello", "welcome", "error", "goodbye"):
    DEFECTS[_kind].append(_long_string)
DEFECTS["step"] += [_array, _not_finite, _bool_byte, _step_values]
DEFECTS["act"] += [_array, _reset, _wide_list]
DEFECTS["welcome"] += [_world, _versions]
DEFECTS["hello"].append(_versions)
DEFECTS["error"].append(_error_code)
VALUE_DEFECTS = (_not_finite, _bool_byte, _step_values, _reset)
"""The defects of a Step's or an Act's values, which every version of the wire can carry: for a
corpus that must meet each of them whatever else it draws."""


@st.composite
def spoilt(draw, message=messages, only=None) -> BadMessage:
    """A valid message of any type with one defect that the codec must refuse; ``only``: one of
    these defects (the message strategy must then draw Steps or Acts)."""
    b = body(draw(message))
    kind = b["type"]
    defects = [d for d in DEFECTS[kind] if only is None or d in only]
    defects = [d for d in defects if d is not _not_finite or _arrays(b, FLOAT_ARRAYS, True)]
    defects = [d for d in defects if d is not _bool_byte or _arrays(b, BOOL_ARRAYS, True)]
    b, code, what, field_level = draw(st.sampled_from(defects))(draw, b)
    frame = b if isinstance(b, bytes) else msgpack.packb(b)
    echo = _echo(b) if field_level else -1
    return BadMessage(f"{kind}: {what}", (frame,), code, echo)


def _echo(b: dict) -> int:
    """The seq a refusal must echo: a Step's or Act's, when it is a valid one (protocol docs)."""
    seq = b.get("seq")
    valid = b.get("type") in ("step", "act") and type(seq) is int and 0 <= seq <= MAX_SEQ
    return seq if valid else -1


# --- frames that are not one message ----------------------------------------------------------


@st.composite
def truncated(draw, message=messages) -> BadMessage:
    frame = encode(draw(message))
    cut = draw(st.integers(0, len(frame) - 1))
    return BadMessage(f"first {cut} of {len(frame)} bytes", (frame[:cut],), "malformed")


def _verdict(frame: bytes) -> ProtocolError | None:
    try:
        decode(frame)
    except ProtocolError as err:
        return err
    return None


random_bytes = (st.binary(max_size=512).map(lambda frame: (frame, _verdict(frame)))
                .filter(lambda pair: pair[1] is not None)
                .map(lambda pair: BadMessage("random bytes", (pair[0],), pair[1].code, pair[1].seq)))
several_frames = st.lists(st.one_of(messages.map(encode), st.binary(max_size=16)), min_size=2,
                          max_size=3).map(lambda frames: BadMessage("several frames", tuple(frames),
                                                                    "malformed"))


def oversized(extra: int = 1) -> BadMessage:
    """A frame ``extra`` bytes over the codec's limit (within the transport's)."""
    return BadMessage("frame over MAX_MESSAGE_BYTES", (b"\0" * (MAX_MESSAGE_BYTES + extra),),
                      "too_large")


# --- valid messages that are wrong for the receiver -------------------------------------------


def _refused(code: str, what: str, echo_seq: bool = False):
    return lambda m: BadMessage(what, (encode(m),), code, m.seq if echo_seq else -1)


def wrong_for_learner(view: LearnerView) -> st.SearchStrategy[BadMessage]:
    """Valid messages that the learner must refuse from this sender (never a valid Hello,
    Goodbye or Error from a session: those are turns, not mistakes)."""
    if not view.said_hello:
        return st.one_of(welcomes, steps(), acts(), errors, goodbyes).map(
            lambda m: BadMessage(f"{type(m).__name__} before Hello", (encode(m),), "unknown_peer"))
    seq = view.next_seq
    return st.one_of(
        st.one_of(welcomes, acts()).map(_refused("out_of_turn", "not a simulator's message")),
        steps(seq=seqs.filter(lambda s: s != seq)).map(_refused("out_of_turn", "wrong seq", True)),
        steps(seq=st.just(seq), envs=st.integers(1, 6).filter(lambda n: n != view.n_envs)).map(
            _refused("bad_field", "wrong number of envs", True)),
        _layout_mistakes(view).map(_refused("bad_episode", "episodes the learner did not start", True)),
    )


LIVE = st.sampled_from([EnvStatus.FIRST, EnvStatus.RUNNING, EnvStatus.DONE])


@st.composite
def _layout_mistakes(draw, view: LearnerView) -> Step:
    """A Step of the right seq and envs that claims episodes the learner did not start: an env
    running that it never reset, its episode's env idle, or other robots than it started."""
    status, robots = [EnvStatus.IDLE] * view.n_envs, [0] * view.n_envs
    if view.episode_robots:
        status[0], robots[0] = EnvStatus.RUNNING, view.episode_robots
    mistakes = ["unstarted"] if view.n_envs > 1 or not view.episode_robots else []
    if view.episode_robots:
        mistakes += ["idle mid-episode", "other robots"]
    mistake = draw(st.sampled_from(mistakes))
    if mistake == "unstarted":
        env = draw(st.integers(1 if view.episode_robots else 0, view.n_envs - 1))
        status[env], robots[env] = draw(LIVE), draw(st.integers(0, 4))
    elif mistake == "idle mid-episode":
        status[0], robots[0] = EnvStatus.IDLE, 0
    else:
        status[0] = draw(LIVE)
        robots[0] = draw(st.integers(0, 64).filter(lambda r: r != view.episode_robots))
    return make_step(view.next_seq, status, robots, [0] * view.n_envs, draw(st.integers(0, 2**32 - 1)))


def wrong_for_simulator(view: SimView) -> st.SearchStrategy[BadMessage]:
    """Valid messages that the simulator must refuse now (never a Welcome in the handshake, a
    good Act mid-run, a Goodbye or an Error: those are answers, not mistakes)."""
    other = st.one_of(steps().map(_refused("out_of_turn", "a Step to the simulator", True)),
                      hellos.map(_refused("out_of_turn", "a Hello to the simulator")))
    if view.handshake:
        return st.one_of(other, acts().map(_refused("out_of_turn", "Act before Welcome", True)))
    seq, rows = view.seq, view.rows
    return st.one_of(
        other,
        welcomes.map(_refused("out_of_turn", "Welcome mid-run")),
        acts(seq=seqs.filter(lambda s: s != seq)).map(_refused("out_of_turn", "stale Act", True)),
        acts(seq=st.just(seq), rows=st.integers(0, 8).filter(lambda r: r != rows)).map(
            _refused("bad_field", "wrong action rows", True)),
        acts(seq=st.just(seq), rows=st.just(rows), reset=_unusable_resets(view)).map(
            _refused("bad_field", "resets the worlds cannot take", True)),
    )


def _unusable_resets(view: SimView) -> st.SearchStrategy[tuple[EpisodeSpec, ...]]:
    """Resets naming an env this simulator lacks, or more robots than fit on the cylinder."""
    missing_env = st.builds(EpisodeSpec, env=st.integers(view.n_envs, 65535), seed=st.integers(0, 99),
                            robots=st.integers(1, 4))
    crowded = st.builds(EpisodeSpec, env=st.integers(0, view.n_envs - 1), seed=st.integers(0, 99),
                        robots=st.integers(MAX_ATTACHED_ROBOTS + 1, 64))
    return st.one_of(missing_env, crowded).map(lambda spec: (spec,))


def bad_for_learner(view: LearnerView) -> st.SearchStrategy[BadMessage]:
    return st.one_of(spoilt(), truncated(), random_bytes, several_frames, wrong_for_learner(view))


def bad_for_simulator(view: SimView) -> st.SearchStrategy[BadMessage]:
    return st.one_of(spoilt(), truncated(), random_bytes, several_frames, wrong_for_simulator(view))


def overwhelm(endpoint: str, wait_ms: int) -> bool:
    """Send a frame over the transport limit, which libzmq drops with the connection, unanswered;
    returns whether the receiver hung up within ``wait_ms``."""
    dealer = zmq.Context.instance().socket(zmq.DEALER)
    dealer.setsockopt(zmq.LINGER, 0)
    monitor = dealer.get_monitor_socket(zmq.EVENT_DISCONNECTED)
    dealer.connect(endpoint)
    dealer.send(b"\0" * (TRANSPORT_LIMIT_BYTES + 1), copy=False)
    hung_up = bool(monitor.poll(wait_ms))
    dealer.disable_monitor()
    monitor.close(linger=0)
    dealer.close(linger=0)
    return hung_up
