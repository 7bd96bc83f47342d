"""Codec unit tests: every message type round-trips, and every kind of bad frame is refused
with the right error code and a detail that names the field."""

from __future__ import annotations

import contextlib
import dataclasses
import math
from collections.abc import Callable
from typing import Any

import msgpack
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from protocol import EpisodeSpec, ProtocolError, WorldSettings, decode, encode
from protocol.arrays import ArrayError, ArrayField, pack_array, unpack_array
from protocol.messages import (
    OBS_SIZE,
    Act,
    EnvStatus,
    Error,
    Goodbye,
    Hello,
    Message,
    Step,
    Welcome,
    filler,
)
from protocol.schema import SchemaError, from_dict, to_dict


def make_step(robots: tuple[int, ...] = (4, 0, 2), seq: int = 7) -> Step:
    """A valid Step: env 0 just reset (lists its obstacles and walls), idle envs have 0 robots."""
    rng = np.random.default_rng(seq)
    counts = np.asarray(robots, np.int32)
    envs, rows = len(counts), int(counts.sum())
    status = np.where(counts > 0, EnvStatus.RUNNING, EnvStatus.IDLE).astype(np.uint8)
    obstacle_counts = np.zeros(envs, np.int32)
    wall_counts = np.zeros(envs, np.int32)
    if rows:
        status[0] = EnvStatus.FIRST
        obstacle_counts[0], wall_counts[0] = 2, 1

    def floats(*shape: int) -> np.ndarray:
        return rng.standard_normal(shape).astype(np.float32)

    return Step(
        seq=seq,
        status=status,
        robots=counts,
        tick=np.arange(envs, dtype=np.int32),
        terminated=np.zeros(envs, bool),
        truncated=np.arange(envs) % 2 == 1,
        success=np.zeros(envs, bool),
        goal=floats(envs, 2),
        cylinder=floats(envs, 3),
        obs=floats(rows, OBS_SIZE),
        reward=floats(rows),
        alive=np.arange(rows) % 3 != 0,
        robot_pose=floats(rows, 3),
        obstacle_counts=obstacle_counts,
        obstacles=floats(int(obstacle_counts.sum()), 3),
        wall_counts=wall_counts,
        walls=floats(int(wall_counts.sum()), 5),
    )


def make_act(rows: int = 6, seq: int = 7, resets: tuple[EpisodeSpec, ...] = ()) -> Act:
    actions = np.linspace(-0.1, 0.1, rows * 2, dtype=np.float32).reshape(rows, 2)
    return Act(seq=seq, actions=actions, resets=resets)


RESETS = (
    EpisodeSpec(env=1, seed=2**62, robots=8, scenario="cylinders", params={"obstacles": 4}),
    EpisodeSpec(env=2, seed=0, robots=2, scenario="gate", params={"gate_opening_m": 4.5}),
)


def reset_map(spec: EpisodeSpec) -> dict[str, Any]:
    """A reset as docs/protocol.md's version 1 lays it out: every built-in's parameter is a key of
    its own, at its default where the scenario has no such parameter."""
    return {"env": spec.env, "seed": spec.seed, "robots": spec.robots, "scenario": spec.scenario,
            "obstacles": getattr(spec.params, "obstacles", 0),
            "gate_opening_m": getattr(spec.params, "gate_opening_m", 10.0),
            "failure_max_fraction": spec.failure_max_fraction}

MESSAGES = {
    "hello": Hello(sim_name="sim-α", n_envs=3, pid=4242),
    "welcome": Welcome(run_id="run-1", world=WorldSettings(proximity="original", max_ticks=10)),
    "step": make_step(),
    "step_first_tick_all_idle": make_step(robots=(0, 0, 0, 0), seq=0),
    "step_many_envs": make_step(robots=tuple(range(1, 65))),
    "act": make_act(),
    "act_with_resets": make_act(resets=RESETS),
    "act_no_robots": make_act(rows=0, seq=0, resets=RESETS),
    "error": Error(code="out_of_turn", detail="act.seq: 3 does not echo Step seq 4", seq=3),
    "goodbye": Goodbye(reason="training done"),
}


def assert_same(got: Message, want: Message) -> None:
    assert type(got) is type(want)
    for f in dataclasses.fields(want):
        a, b = getattr(got, f.name), getattr(want, f.name)
        if isinstance(b, np.ndarray):
            assert a.dtype == b.dtype and a.shape == b.shape, f.name
            np.testing.assert_array_equal(a, b, err_msg=f.name)
        else:
            assert a == b, f.name


@pytest.mark.parametrize("msg", MESSAGES.values(), ids=MESSAGES.keys())
def test_round_trip(msg: Message) -> None:
    assert_same(decode(encode(msg)), msg)


def test_big_endian_and_strided_arrays_travel_as_little_endian_c_order() -> None:
    step = make_step()
    obs = np.asfortranarray(step.obs).astype(">f4")
    got = decode(encode(dataclasses.replace(step, obs=obs)))
    assert got.obs.dtype.str == "<f4"
    np.testing.assert_array_equal(got.obs, step.obs)


# --- rejections: one frame per kind of bad input ------------------------------------------


def body(msg: Message) -> dict:
    return msgpack.unpackb(encode(msg))


def frame(msg: Message, change: Callable[[dict], None]) -> bytes:
    b = body(msg)
    change(b)
    return msgpack.packb(b)


def set_array(name: str, a: np.ndarray, dtype: str | None = None) -> Callable[[dict], None]:
    """Replace wire array ``name`` with ``a``'s bytes, declared as ``dtype`` (default a's)."""

    def change(b: dict) -> None:
        b[name] = {"dtype": dtype or a.dtype.str, "shape": list(a.shape), "data": a.tobytes()}

    return change


def set_key(key: str, value: object) -> Callable[[dict], None]:
    return lambda b: b.__setitem__(key, value)


STEP = make_step()
ROWS = int(STEP.robots.sum())


def set_value(name: str, value: float) -> Callable[[dict], None]:
    """Put ``value`` into one element of STEP's array ``name``."""
    bad = getattr(STEP, name).copy()
    bad.flat[3] = value
    return set_array(name, bad)


BAD_FRAMES = {
    "not_msgpack": (b"\xc1\x00", "malformed", "message"),
    "not_a_map": (msgpack.packb([1, "step"]), "malformed", "message"),
    "unknown_type": (frame(STEP, set_key("type", "dance")), "malformed", "type"),
    "wrong_version": (frame(STEP, set_key("v", 2)), "version", "v"),
    "missing_key": (frame(STEP, lambda b: b.pop("obs")), "bad_field", "step.obs"),
    "extra_key": (frame(MESSAGES["hello"], set_key("colour", 1)), "bad_field", "hello.colour"),
    "seq_wrong_type": (frame(STEP, set_key("seq", "7")), "bad_field", "step.seq"),
    "seq_negative": (frame(STEP, set_key("seq", -1)), "bad_field", "step.seq"),
    "wrong_dtype": (
        frame(STEP, set_array("obs", STEP.obs, dtype="<i4")),
        "bad_field",
        "step.obs: expected dtype <f4",
    ),
    "wrong_shape_per_env": (
        frame(STEP, set_array("goal", np.zeros((3, 3), np.float32))),
        "bad_field",
        "step.goal: expected shape (3, 2), got (3, 3)",
    ),
    "wrong_per_robot_rows": (
        frame(STEP, set_array("obs", STEP.obs[:-1])),
        "bad_field",
        f"step.obs: expected shape ({ROWS}, {OBS_SIZE}), got ({ROWS - 1}, {OBS_SIZE})",
    ),
    "wrong_obstacle_rows": (
        frame(STEP, set_array("obstacles", STEP.obstacles[:1])),
        "bad_field",
        "step.obstacles: expected shape (2, 3)",
    ),
    "nan": (frame(STEP, set_value("obs", np.nan)), "bad_field", "step.obs"),
    "inf": (frame(STEP, set_value("reward", -np.inf)), "bad_field", "step.reward"),
    "bad_status": (
        frame(STEP, set_array("status", np.array([1, 9, 2], np.uint8))),
        "bad_field",
        "step.status[1]",
    ),
    "negative_robot_count": (
        frame(STEP, set_array("robots", np.array([4, -2, 4], np.int32))),
        "bad_field",
        "step.robots[1]",
    ),
    "idle_env_with_robots": (
        frame(STEP, set_array("status", np.array([1, 0, 0], np.uint8))),
        "bad_field",
        "step.robots",
    ),
    "bad_bool_byte": (
        frame(STEP, set_array("alive", np.full(ROWS, 2, np.uint8), dtype="|b1")),
        "bad_field",
        "step.alive",
    ),
    "episode_spec_robots_0": (
        frame(make_act(), set_key("resets", [{"env": 0, "seed": 1, "robots": 0}])),
        "bad_field",
        "act.resets[0]",
    ),
    "episode_spec_unknown_scenario": (
        frame(make_act(), set_key("resets", [{"env": 0, "seed": 1, "robots": 4, "scenario": "x"}])),
        "bad_field",
        "act.resets[0]: scenario: 'x' is not one of",
    ),
    "episode_spec_env_twice": (
        frame(make_act(), set_key("resets", [reset_map(RESETS[0])] * 2)),
        "bad_field",
        "act.resets[1].env",
    ),
    "actions_wrong_columns": (
        frame(make_act(), set_array("actions", np.zeros((6, 3), np.float32))),
        "bad_field",
        "act.actions: expected shape (N, 2)",
    ),
    "world_bad_setting": (
        frame(MESSAGES["welcome"], lambda b: b["world"].update(goal="moving")),
        "bad_field",
        "welcome.world.goal",
    ),
    "overlong_string": (
        frame(MESSAGES["hello"], set_key("sim_name", "x" * 5000)),
        "too_large",
        "hello.sim_name",
    ),
    "data_length_mismatch": (
        frame(STEP, lambda b: b["obs"].update(data=b["obs"]["data"][:-1])),
        "bad_field",
        "step.obs: data is",
    ),
    "shape_of_wrong_rank": (
        frame(STEP, set_key("walls", {"dtype": "<f4", "shape": [1, 5, 1], "data": bytes(20)})),
        "bad_field",
        "step.walls: expected shape (1, 5)",
    ),
    "array_not_a_map": (frame(STEP, set_key("reward", [0.5] * ROWS)), "bad_field", "step.reward"),
}


@pytest.mark.parametrize(("data", "code", "field"), BAD_FRAMES.values(), ids=BAD_FRAMES.keys())
def test_bad_frame_is_refused(data: bytes, code: str, field: str) -> None:
    with pytest.raises(ProtocolError) as caught:
        decode(data)
    assert caught.value.code == code
    assert field in caught.value.detail


def test_empty_array_with_a_huge_free_axis_is_refused_before_numpy_sees_it() -> None:
    wire = {"dtype": "<f4", "shape": [2**40, 0], "data": b""}
    with pytest.raises(ArrayError, match="more than"):
        unpack_array(wire, "x", "<f4", (None, 0))


def test_oversize_frame_is_refused_before_unpacking() -> None:
    data = encode(STEP)
    with pytest.raises(ProtocolError) as caught:
        decode(data, max_bytes=len(data) - 1)
    assert caught.value.code == "too_large"
    assert "message" in caught.value.detail


def test_refusal_echoes_seq_and_answers_with_an_error_message() -> None:
    with pytest.raises(ProtocolError) as caught:
        decode(BAD_FRAMES["nan"][0])
    answer = caught.value.to_message()
    assert answer == Error(code="bad_field", detail=caught.value.detail, seq=STEP.seq)
    assert decode(encode(answer)) == answer


BAD_OUTGOING = {
    "float64_obs": dataclasses.replace(STEP, obs=STEP.obs.astype(np.float64)),
    "nan_pose": dataclasses.replace(STEP, robot_pose=np.full_like(STEP.robot_pose, np.nan)),
    "rows_mismatch": dataclasses.replace(STEP, reward=STEP.reward[:-1]),
    "list_not_array": dataclasses.replace(STEP, tick=[0, 1, 2]),
    "numpy_int_seq": dataclasses.replace(STEP, seq=np.int64(3)),
    "actions_1d": dataclasses.replace(make_act(), actions=np.zeros(6, np.float32)),
    "hello_no_envs": Hello(sim_name="s", n_envs=0, pid=1),
    "error_unknown_code": Error(code="oops", detail=""),
}


@pytest.mark.parametrize("msg", BAD_OUTGOING.values(), ids=BAD_OUTGOING.keys())
def test_encode_refuses_what_decode_would_refuse(msg: Message) -> None:
    with pytest.raises(ProtocolError) as caught:
        encode(msg)
    assert caught.value.code == "bad_field"


# --- hostile input never escapes as anything but ProtocolError ----------------------------


def decode_or_refuse(data: bytes) -> None:
    with contextlib.suppress(ProtocolError):
        decode(data)


@settings(max_examples=300, deadline=None)
@given(st.binary(max_size=512))
def test_random_bytes_raise_only_protocol_error(data: bytes) -> None:
    decode_or_refuse(data)


VALID_FRAME = encode(STEP)


@settings(max_examples=300, deadline=None)
@given(st.lists(st.tuples(st.integers(0, len(VALID_FRAME) - 1), st.integers(0, 255)), max_size=4))
def test_corrupted_valid_frames_raise_only_protocol_error(flips: list[tuple[int, int]]) -> None:
    data = bytearray(VALID_FRAME)
    for index, value in flips:
        data[index] = value
    decode_or_refuse(bytes(data))


PLAIN = st.recursive(
    st.none() | st.booleans() | st.integers(-(2**63), 2**64 - 1) | st.floats() | st.text()
    | st.binary(),
    lambda inner: st.lists(inner, max_size=4) | st.dictionaries(st.text(), inner, max_size=4),
    max_leaves=8,
)


@settings(max_examples=200, deadline=None)
@given(st.sampled_from(sorted(MESSAGES)), st.data())
def test_any_value_in_any_field_raises_only_protocol_error(name: str, data: st.DataObject) -> None:
    b = body(MESSAGES[name])
    key = data.draw(st.sampled_from(sorted(b)))
    inner = b[key] if isinstance(b[key], dict) else None
    if inner and data.draw(st.booleans()):  # reach inside an array or settings map
        inner[data.draw(st.sampled_from(sorted(inner)))] = data.draw(PLAIN)
    else:
        b[key] = data.draw(PLAIN)
    decode_or_refuse(msgpack.packb(b))


# --- the fast paths change no byte and no verdict -------------------------------------------

STEP_WIRE_ORDER = ("status", "robots", "tick", "terminated", "truncated", "success", "goal", "cylinder",
                   "obstacle_counts", "wall_counts", "obs", "reward", "alive", "robot_pose", "obstacles",
                   "walls")


def wire_map(a: np.ndarray) -> dict:
    return {"dtype": a.dtype.str, "shape": list(a.shape), "data": a.tobytes()}


ABSENT = {"versions": (1,), "version": 1}


def reference_frame(msg: Message) -> bytes:
    """The frame as docs/protocol.md lays it out, packed by plain msgpack: what logs hold."""
    kind = type(msg).__name__.lower()
    body: dict = {"v": 1, "type": kind}
    if isinstance(msg, Step):
        body["seq"] = msg.seq
        body.update((name, wire_map(getattr(msg, name))) for name in STEP_WIRE_ORDER)
    elif isinstance(msg, Act):
        body.update(seq=msg.seq, actions=wire_map(msg.actions),
                    resets=[reset_map(spec) for spec in msg.resets])
    else:  # the handshake's version keys are left out at their version-1 values
        body.update((k, v) for k, v in dataclasses.asdict(msg).items() if ABSENT.get(k, ()) != v)
    return msgpack.packb(body)


@pytest.mark.parametrize("msg", MESSAGES.values(), ids=MESSAGES.keys())
def test_frames_are_byte_for_byte_the_documented_layout(msg: Message) -> None:
    assert encode(msg) == reference_frame(msg)


def test_a_step_with_big_endian_counts_is_sent_as_little_endian_and_checked() -> None:
    big = dataclasses.replace(STEP, robots=STEP.robots.astype(">i4"), tick=STEP.tick.astype(">i4"))
    assert encode(big) == encode(STEP)
    with pytest.raises(ProtocolError, match=r"step\.tick\[1\]: -1 is negative"):
        encode(dataclasses.replace(big, tick=np.array([0, -1, 2], ">i4")))


def test_the_first_negative_count_is_named() -> None:
    step = dataclasses.replace(STEP, obstacle_counts=np.array([2, -5, 0], np.int32),
                               wall_counts=np.array([1, 0, -7], np.int32))
    with pytest.raises(ProtocolError, match=r"step\.obstacle_counts\[1\]: -5 is negative"):
        encode(step)


WIRE_VALUES = st.one_of(
    st.integers(-2, 9), st.floats(-1, 9), st.booleans(), st.none(), st.text(max_size=3), st.binary(max_size=3)
)


@st.composite
def array_maps(draw: st.DrawFn) -> tuple[object, ArrayField, int | None]:
    """A wire array for a field, mostly well formed, with one part at a time spoilt."""
    code = draw(st.sampled_from(["<f4", "<i4", "|u1", "|b1"]))
    width = draw(st.sampled_from([0, 2, 3]))
    field = ArrayField("x.y", code, width)
    rows = draw(st.integers(0, 5))
    dims = [rows, width] if width else [rows]
    raw = bytearray(draw(st.binary(min_size=rows * field.row_bytes, max_size=rows * field.row_bytes)))
    if code == "|b1":
        raw = bytearray(b % 2 for b in raw)
    if code == "<f4" and draw(st.booleans()):
        raw[3::4] = bytes(len(raw) // 4)  # small finite floats, or zeros
    wire = {"dtype": code, "shape": dims, "data": bytes(raw)}
    spoil = draw(st.sampled_from(["none", "dtype", "shape", "dim", "data", "key", "extra", "whole"]))
    if spoil == "dtype":
        wire["dtype"] = draw(st.sampled_from(["<f4", "<i4", "|u1", "|b1", "<f8", 4]))
    elif spoil == "shape":
        wire["shape"] = draw(st.lists(WIRE_VALUES, max_size=3) | WIRE_VALUES)
    elif spoil == "dim":  # a dimension that compares equal, or nearly, but is no such int
        axis = draw(st.integers(0, len(dims) - 1))
        n = dims[axis]
        dims[axis] = draw(st.sampled_from([float(n), n == 1, n + 1, -n - 1, str(n), None, [n]]))
    elif spoil == "data":
        wire["data"] = draw(st.binary(max_size=24) | WIRE_VALUES)
    elif spoil == "key":
        del wire[draw(st.sampled_from(sorted(wire)))]
    elif spoil == "extra":
        wire["more"] = 1
    elif spoil == "whole":
        return draw(WIRE_VALUES | st.lists(WIRE_VALUES, max_size=3)), field, rows
    free = draw(st.booleans())
    return wire, field, None if free else rows


def verdict(fn: Callable[[], np.ndarray | dict]) -> object:
    """What a call gives: its array (dtype, shape, bytes), its map, or its error's text."""
    try:
        out = fn()
    except ArrayError as err:
        return ("error", str(err))
    if isinstance(out, np.ndarray):
        return ("array", out.dtype.str, out.shape, out.flags.writeable, out.tobytes())
    return ("map", out)


@settings(max_examples=500, deadline=None)
@given(array_maps())
def test_array_field_reads_as_unpack_array_does(case: tuple[object, ArrayField, int | None]) -> None:
    obj, field, rows = case
    want = verdict(lambda: unpack_array(obj, field.label, field.code, field.shape(rows)))
    assert verdict(lambda: field.unpack(obj, rows)) == want


@st.composite
def outgoing_arrays(draw: st.DrawFn) -> tuple[object, ArrayField, int | None]:
    """An array for a field: of its dtype or not, any byte order, layout and shape, bad values."""
    code = draw(st.sampled_from(["<f4", "<i4", "|u1", "|b1"]))
    field = ArrayField("x.y", code, draw(st.sampled_from([0, 2])))
    shape = tuple(draw(st.lists(st.integers(0, 3), max_size=3)))
    values = st.sampled_from([0, 1, 2, 0.5, np.inf, np.nan])
    flat = draw(st.lists(values, min_size=math.prod(shape), max_size=math.prod(shape)))
    dtype = draw(st.sampled_from(["<f4", ">f4", "<f8", "<i4", ">i4", "|u1", "|b1"]))
    with np.errstate(invalid="ignore"):
        a = np.asarray(flat, np.float64).reshape(shape).astype(dtype)
    if dtype == "|b1" and draw(st.booleans()):
        a = (a.view(np.uint8) * 2).view(bool)  # bool bytes of 2: numpy reads them as True
    if draw(st.booleans()):
        a = np.asfortranarray(a)
    rows = draw(st.none() | st.integers(0, 3) | st.just(shape[0] if shape else 0))
    return (a.tolist() if draw(st.integers(0, 9)) == 0 else a), field, rows


@settings(max_examples=500, deadline=None)
@given(outgoing_arrays())
def test_array_field_packs_as_pack_array_does(case: tuple[object, ArrayField, int | None]) -> None:
    a, field, rows = case
    want = verdict(lambda: pack_array(a, field.label, field.code, field.shape(rows)))
    assert verdict(lambda: field.pack(a, rows)) == want


# --- the schema's compiled converters say what its hint walker said ------------------------


@dataclasses.dataclass(frozen=True)
class Shapes:
    pair: tuple[int, str] = (1, "a")
    many: tuple[float, ...] = ()
    maybe: int | str | None = None
    worlds: tuple[WorldSettings, ...] = ()
    table: dict[str, Any] = dataclasses.field(default_factory=dict)
    odd: list[int] = dataclasses.field(default_factory=list)


@pytest.mark.parametrize(
    ("data", "error"),
    [
        ({"pair": [1]}, "x.pair: expected 2 values, got 1"),
        ({"pair": [1, 2]}, "x.pair[1]: expected str, got int 2"),
        ({"pair": "ab"}, "x.pair: expected a list, got str 'ab'"),
        ({"many": [1, "x"]}, "x.many[1]: expected a number, got str 'x'"),
        ({"many": [1, True]}, "x.many[1]: expected a number, got bool True"),
        ({"maybe": 1.5}, "x.maybe: expected an integer, got float 1.5; or expected str, got float 1.5"),
        ({"worlds": [{}, {"goal": "moving"}]}, "x.worlds[1].goal: 'moving' is not one of 'random', 'fixed'"),
        ({"table": {1: 2}}, "x.table: expected a mapping with string keys, got dict ..."),
    ],
)
def test_schema_names_the_bad_value_inside_tuples_unions_and_maps(data: dict, error: str) -> None:
    with pytest.raises(SchemaError) as caught:
        from_dict(Shapes, data, "x")
    assert str(caught.value) == error


def test_schema_converts_tuples_unions_and_maps_and_refuses_unknown_hints_when_used() -> None:
    data = {"many": [1, 2.5], "pair": (3, "b"), "maybe": "s", "table": {"k": [1]}, "worlds": [{}]}
    assert from_dict(Shapes, data) == Shapes(pair=(3, "b"), many=(1.0, 2.5), maybe="s",
                                             worlds=(WorldSettings(),), table={"k": [1]})
    assert from_dict(Shapes, {"maybe": None}).maybe is None
    with pytest.raises(TypeError, match=r"x\.odd: schema type list\[int\] is not supported"):
        from_dict(Shapes, {"odd": [1]}, "x")
    assert to_dict(Shapes(worlds=(WorldSettings(),)))["worlds"] == [to_dict(WorldSettings())]


def test_messages_are_built_without_init_only_where_init_only_sets_fields() -> None:
    with pytest.raises(TypeError, match="does more than set fields"):
        filler(EpisodeSpec)
    step = decode(encode(STEP))
    assert vars(step).keys() == {f.name for f in dataclasses.fields(Step)}
