"""Protocol versions 2 and 3 (protocol.binary): their frames byte for byte as docs/protocol.md
lays them out (version 2's as it was before version 3 existed), the same messages as version 1,
and the same verdicts as version 1 on the fuzz corpus. The two differ only in an Act's reset
records, so every test here runs over both.

Equivalence: a version-1 frame has a version-2 (or 3) counterpart when it can be said in that
layout: its msgpack reads, it has exactly its keys, every array has its dtype code, rank and a
data length that fits its declared shape, the per-env arrays agree on E and the per-robot ones
on R. That counterpart carries the same values (the same array bytes, the declared E, R, K, W
in the header, the same seq and version). What version 2 has no place for (keys, dtype strings,
msgpack types, a float where an int belongs) cannot be wrong there, so a defect of that kind
has no counterpart and is not compared.
"""

from __future__ import annotations

import dataclasses
import math
import struct

import msgpack
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from protocol.binary import BUILT_INS, FIELDS, STEP_HEADER
from protocol.codec import ProtocolError, ResetMap, decode, encode, frame_version
from protocol.messages import Act, Message, Step
from protocol.scenarios import FLAT_KEYS
from protocol.world import EpisodeSpec
from tests.fuzz_strategies import VALUE_DEFECTS, acts, messages, spoilt, steps, truncated
from tests.test_protocol_codec import BAD_FRAMES, BAD_OUTGOING, MESSAGES, assert_same, frame, set_key

ARRAY_MESSAGES = {name: m for name, m in MESSAGES.items() if isinstance(m, Step | Act)}
LEAN = (2, 3)
"""The versions whose Steps and Acts are blobs."""
by_version = pytest.mark.parametrize("version", LEAN, ids=("v2", "v3"))


def fuzzing(examples: int):
    return settings(max_examples=examples, database=None, deadline=None, derandomize=True,
                    suppress_health_check=list(HealthCheck))


@by_version
@pytest.mark.parametrize("msg", MESSAGES.values(), ids=MESSAGES.keys())
def test_round_trip_gives_the_same_message_as_version_1(msg: Message, version: int) -> None:
    frame = encode(msg, version)
    assert_same(decode(frame), msg)
    assert_same(decode(frame), decode(encode(msg)))
    assert frame_version(frame) == (version if isinstance(msg, Step | Act) else 1)


@by_version
def test_only_steps_and_acts_change_form(version: int) -> None:
    for name, msg in MESSAGES.items():
        same = encode(msg, version) == encode(msg)
        assert same != (name in ARRAY_MESSAGES), name


def test_version_3_differs_from_version_2_in_the_reset_records_only() -> None:
    for name, msg in ARRAY_MESSAGES.items():
        v2, v3 = encode(msg, 2), encode(msg, 3)
        same = v3 == b"\x03" + v2[1:]
        assert same == (not getattr(msg, "resets", ())), name


# --- byte for byte, as docs/protocol.md says -------------------------------------------------


def documented_step(step: Step, version: int) -> bytes:
    """Header <HHIQIII (version, kind 'S', E, seq, R, K, W), then the float32 section, the
    int32 section, the status bytes and the bools, each array C-order in the listed order."""
    header = struct.pack("<HHIQIII", version, ord("S"), len(step.status), step.seq, len(step.obs),
                         len(step.obstacles), len(step.walls))
    floats = ("goal", "cylinder", "obs", "reward", "robot_pose", "obstacles", "walls")
    ints = ("robots", "tick", "obstacle_counts", "wall_counts")
    rest = ("status", "terminated", "truncated", "success", "alive")
    return header + b"".join(getattr(step, name).tobytes() for name in (*floats, *ints, *rest))


def documented_reset(seed: int, fraction: float, env: int, robots: int, scenario: str,
                     params: dict) -> bytes:
    """Version 3's <QdIIBH: seed, failure_max_fraction, env, robots, the name's and the
    parameters' byte counts; then the name (UTF-8) and the parameters, a msgpack map of every one
    of them."""
    name, packed = scenario.encode(), msgpack.packb(params)
    return struct.pack("<QdIIBH", seed, fraction, env, robots, len(name), len(packed)) + name + packed


def documented_v2_reset(seed: int, opening: float, fraction: float, env: int, robots: int,
                        obstacles: int, scenario: int) -> bytes:
    """Version 2's 40-byte <QddIIII: seed, gate_opening_m, failure_max_fraction, env, robots,
    obstacles, scenario (0 open, 1 cylinders, 2 gate)."""
    return struct.pack("<QddIIII", seed, opening, fraction, env, robots, obstacles, scenario)


def documented_act(act: Act, version: int) -> bytes:
    """Header <HHIQI (version, kind 'A', rows, seq, resets), the actions, then one record per
    reset."""
    header = struct.pack("<HHIQI", version, ord("A"), len(act.actions), act.seq, len(act.resets))
    if version == 2:
        records = [documented_v2_reset(s.seed, getattr(s.params, "gate_opening_m", 10.0),
                                       s.failure_max_fraction, s.env, s.robots,
                                       getattr(s.params, "obstacles", 0), BUILT_INS.index(s.scenario))
                   for s in act.resets]
    else:
        records = [documented_reset(s.seed, s.failure_max_fraction, s.env, s.robots, s.scenario,
                                    dataclasses.asdict(s.params)) for s in act.resets]
    return header + act.actions.tobytes() + b"".join(records)


@by_version
@pytest.mark.parametrize("msg", ARRAY_MESSAGES.values(), ids=ARRAY_MESSAGES.keys())
def test_frames_are_byte_for_byte_the_documented_layout(msg: Step | Act, version: int) -> None:
    documented = documented_step(msg, version) if isinstance(msg, Step) else documented_act(msg, version)
    assert encode(msg, version) == documented


V2_ACT_BEFORE_V3 = bytes.fromhex(
    "02004100030000000c0000000000000003000000000000000000803f0000004000004040000080400000a040"
    "ffffffffffffff7f0000000000002440000000000000e83f0000000004000000000000000000000007000000"
    "0000000000000000000024400000000000000000010000000800000004000000010000000000000000000000"
    "0000000000001240000000000000d03f02000000010000000000000002000000")
"""A version-2 Act as tether wrote it before version 3 existed (commit 933d2fd's codec, run once
on the Act below): 3 action rows, seq 12, resets of an open arena, 4 cylinders and a 4.5 m gate."""
V2_ACT_SPECS = (
    EpisodeSpec(env=0, seed=2**63 - 1, robots=4, scenario="open", failure_max_fraction=0.75),
    EpisodeSpec(env=1, seed=7, robots=8, scenario="cylinders", params={"obstacles": 4}),
    EpisodeSpec(env=2, seed=0, robots=1, scenario="gate", params={"gate_opening_m": 4.5},
                failure_max_fraction=0.25))


def test_a_version_2_act_from_before_version_3_reads_and_is_written_as_it_was() -> None:
    act = decode(V2_ACT_BEFORE_V3)
    assert act.seq == 12 and act.resets == V2_ACT_SPECS
    assert act.actions.tolist() == [[0.0, 1.0], [2.0, 3.0], [4.0, 5.0]]
    assert encode(act, 2) == V2_ACT_BEFORE_V3
    assert len(V2_ACT_BEFORE_V3) == 20 + 8 * 3 + 40 * 3  # exactly 20 + 8N + 40M bytes


def test_version_2_refuses_a_scenario_number_over_2_and_any_length_but_its_own() -> None:
    records = V2_ACT_BEFORE_V3[20 + 24:]
    unknown = V2_ACT_BEFORE_V3[:-4] + (3).to_bytes(4, "little")
    with pytest.raises(ProtocolError) as refused:
        decode(unknown)
    assert (refused.value.code, refused.value.detail, refused.value.seq) == (
        "bad_field", "act.resets[2].scenario: 3 is not one of 0 (open), 1 (cylinders), 2 (gate)", 12)
    for data in (V2_ACT_BEFORE_V3[:-1], V2_ACT_BEFORE_V3 + b"\x00", V2_ACT_BEFORE_V3[:-len(records)]):
        with pytest.raises(ProtocolError) as refused:
            decode(data)
        assert refused.value.code == "malformed" and "make 164" in refused.value.detail


def test_every_array_is_aligned_to_its_item_size_in_the_frame() -> None:
    step = MESSAGES["step"]
    frame = encode(step, 2)
    got = decode(frame)
    offset = STEP_HEADER.size
    for dtype, name, _, _ in FIELDS:
        assert frame.find(getattr(step, name).tobytes(), offset) == offset, name
        assert offset % dtype.itemsize == 0, name
        offset += getattr(got, name).nbytes
    assert offset == len(frame)


# --- the same verdicts -----------------------------------------------------------------------

STEP_ROWS = {"obs": "R", "reward": "R", "alive": "R", "robot_pose": "R", "obstacles": "K", "walls": "W"}
WIDTHS = {"goal": 2, "cylinder": 3, "obs": 31, "robot_pose": 3, "obstacles": 3, "walls": 5, "actions": 2}
CODES = {name: dtype.str for dtype, name, _, _ in FIELDS} | {"actions": "<f4"}
INT_FIELDS = ("env", "seed", "robots", "obstacles")
SPEC_DEFAULTS = {f.name: f.default for f in dataclasses.fields(ResetMap)} | {"params": {}}


class NoCounterpart(Exception):
    """The version-1 frame cannot be said in version 2's layout."""


def counterpart(frame: bytes, lean: int) -> bytes:
    """The version-``lean`` frame that carries what version-1 ``frame`` carries (module
    docstring)."""
    try:
        body = msgpack.unpackb(frame, raw=False, strict_map_key=False)
    except Exception:  # noqa: BLE001 -- any frame msgpack cannot read has no counterpart
        raise NoCounterpart from None
    if type(body) is not dict or body.get("type") not in ("step", "act"):
        raise NoCounterpart
    kind = body["type"]
    keys = {"v", "type", "seq", *(CODES if kind == "step" else ("actions", "resets"))} - (
        {"actions"} if kind == "step" else set())
    version, seq = body.get("v"), body.get("seq")
    if set(body) != keys or type(seq) is not int or not 0 <= seq < 2**64:
        raise NoCounterpart
    if type(version) is not int or not 0 <= version < 0x80 or version in LEAN:
        raise NoCounterpart
    version = lean if version == 1 else version
    if kind == "act":
        rows, data = _array(body, "actions")
        resets = body["resets"]
        if type(resets) is not list:
            raise NoCounterpart
        records = b"".join(_record(spec, lean) for spec in resets)
        return struct.pack("<HHIQI", version, ord("A"), rows, seq, len(resets)) + data + records
    arrays = {name: _array(body, name) for name in CODES if name != "actions"}
    envs = {arrays[name][0] for name in CODES if name not in STEP_ROWS and name != "actions"}
    sizes = {size: {arrays[name][0] for name in STEP_ROWS if STEP_ROWS[name] == size} for size in "RKW"}
    if len(envs) != 1 or any(len(rows) != 1 for rows in sizes.values()):
        raise NoCounterpart
    (rows,), (obstacles,), (walls,) = sizes.values()
    header = struct.pack("<HHIQIII", version, ord("S"), envs.pop(), seq, rows, obstacles, walls)
    return header + b"".join(arrays[name][1] for _, name, _, _ in FIELDS)


def _array(body: dict, name: str) -> tuple[int, bytes]:
    """(rows, data) of a well-formed wire array of its dtype and rank."""
    wire = body[name]
    if type(wire) is not dict or set(wire) != {"dtype", "shape", "data"} or wire["dtype"] != CODES[name]:
        raise NoCounterpart
    shape, data = wire["shape"], wire["data"]
    rank = 2 if name in WIDTHS else 1
    if type(shape) is not list or len(shape) != rank or any(type(n) is not int or n < 0 for n in shape):
        raise NoCounterpart
    if (rank == 2 and shape[1] != WIDTHS[name]) or shape[0] >= 2**32 or type(data) is not bytes:
        raise NoCounterpart
    if len(data) != math.prod(shape) * (1 if CODES[name] in ("|u1", "|b1") else 4):
        raise NoCounterpart
    return shape[0], data


def _record(spec: object, lean: int) -> bytes:
    """A version-1 reset's record. Version 2's holds every flat key, and numbers the built-ins
    (any other name is a number over 2); it has no place for ``params``. In version 3's, the
    scenario's own flat keys become parameters; another scenario's, unless at its default, have
    no place."""
    if type(spec) is not dict or not set(spec) <= set(SPEC_DEFAULTS):
        raise NoCounterpart
    values = {**SPEC_DEFAULTS, **spec}
    if any(name not in values for name in ("env", "seed", "robots")):
        raise NoCounterpart
    ints = [values[name] for name in INT_FIELDS]
    floats = [values["gate_opening_m"], values["failure_max_fraction"]]
    if any(type(v) is not int for v in ints) or any(type(v) not in (int, float) for v in floats):
        raise NoCounterpart
    scenario, extra = values["scenario"], values["params"]
    if type(scenario) is not str or type(extra) is not dict:
        raise NoCounterpart
    env, seed, robots, obstacles = ints
    if lean == 2:
        if extra:
            raise NoCounterpart
        number = BUILT_INS.index(scenario) if scenario in BUILT_INS else len(BUILT_INS)
        try:
            return documented_v2_reset(seed, *floats, env, robots, obstacles, number)
        except struct.error:  # a value beyond its field's width: no counterpart
            raise NoCounterpart from None
    own = {key: values[key] for key, owner in FLAT_KEYS.items() if owner == scenario and key in spec}
    if any(values[key] != SPEC_DEFAULTS[key] for key in FLAT_KEYS if key not in own) or own.keys() & extra:
        raise NoCounterpart
    try:
        return documented_reset(seed, floats[1], env, robots, scenario, {**own, **extra})
    except (struct.error, OverflowError, TypeError, ValueError):  # beyond a field's width
        raise NoCounterpart from None


def verdict(frame: bytes) -> tuple[str, int] | Message:
    try:
        return decode(frame)
    except ProtocolError as err:
        return err.code, err.seq


def test_the_fuzz_corpus_gets_the_same_verdicts_in_every_version() -> None:
    compared: dict[int, dict[str, int]] = {version: {} for version in LEAN}

    # Half the corpus is any defect, half a defect of the values, so that each kind of the
    # latter is met whatever the draws (which depend on the modules loaded before).
    @fuzzing(1500)
    @given(st.one_of(spoilt(st.one_of(steps(), acts())), spoilt(st.one_of(steps(), acts()), VALUE_DEFECTS)))
    def same(bad):
        v1 = verdict(bad.frames[0])
        for version in LEAN:  # one corpus for both: the same draws as one version's
            try:
                lean = counterpart(bad.frames[0], version)
            except NoCounterpart:
                continue
            assert v1 == (bad.code, bad.echo), bad.what
            assert verdict(lean) == v1, f"{bad.what}: version 1 {v1}, version {version} {verdict(lean)}"
            defect = bad.what.split(": ", 1)[1]
            compared[version][defect] = compared[version].get(defect, 0) + 1

    same()
    # Every kind of defect that has a counterpart was met: version, seq, values, resets.
    for version, kinds in compared.items():
        for kind in ("v:", "seq out of range", "step.status", "step.negative", "step.robots",
                     "step.idle", "not finite", "bool byte", "resets["):
            assert any(kind in what for what in kinds), (version, kind, sorted(kinds))
        assert sum(kinds.values()) > 300, (version, kinds)


def _rows_short(b: dict) -> None:
    """Every per-robot array one row short of the robots the Step counts."""
    for name in ("obs", "reward", "alive", "robot_pose"):
        wire = b[name]
        row = len(wire["data"]) // wire["shape"][0]
        wire["shape"][0] -= 1
        wire["data"] = wire["data"][:-row]


SAME_VERDICT_FRAMES = {
    **{name: data for name, (data, _, _) in BAD_FRAMES.items()},
    "rows_short": frame(MESSAGES["step"], _rows_short),
}


COMPARABLE = {"wrong_obstacle_rows", "nan", "inf", "bad_status", "negative_robot_count",
              "idle_env_with_robots", "bad_bool_byte", "episode_spec_robots_0",
              "episode_spec_unknown_scenario", "episode_spec_env_twice", "rows_short"}
"""The frames above that have a version-2 and -3 counterpart (the others' defects have no place
there)."""


@by_version
@pytest.mark.parametrize("name", SAME_VERDICT_FRAMES)
def test_the_codec_tests_bad_frames_get_the_same_verdicts(name: str, version: int) -> None:
    data = SAME_VERDICT_FRAMES[name]
    try:
        lean = counterpart(data, version)
    except NoCounterpart:
        assert name not in COMPARABLE
        return
    assert name in COMPARABLE
    assert verdict(lean) == verdict(data)


@fuzzing(300)
@given(messages, st.sampled_from(LEAN))
def test_valid_messages_are_accepted_alike(msg: Message, version: int) -> None:
    if isinstance(msg, Step | Act):
        assert counterpart(encode(msg), version) == encode(msg, version)
        assert_same(decode(encode(msg, version)), decode(encode(msg)))


@fuzzing(300)
@given(truncated(st.one_of(steps(), acts())), st.data())
def test_a_cut_or_lengthened_frame_is_malformed_in_both(bad, data: st.DataObject) -> None:
    v1_frame = bad.frames[0]
    assert verdict(v1_frame) == ("malformed", -1)
    msg = data.draw(st.one_of(steps(), acts()))
    frame = encode(msg, data.draw(st.sampled_from(LEAN)))
    cut = data.draw(st.integers(0, len(frame) - 1))
    assert verdict(frame[:cut]) == ("malformed", -1)
    assert verdict(frame + data.draw(st.binary(min_size=1, max_size=8))) == ("malformed", -1)


@fuzzing(400)
@given(st.sampled_from([b"\x02\x00S\x00", b"\x02\x00A\x00", b"\x03\x00A\x00"]), st.binary(max_size=400))
def test_random_bytes_after_a_binary_header_raise_only_protocol_error(head: bytes, tail: bytes) -> None:
    with pytest.raises(ProtocolError):
        decode(head + tail)


@by_version
@pytest.mark.parametrize("msg", BAD_OUTGOING.values(), ids=BAD_OUTGOING.keys())
def test_encode_refuses_what_version_1_refuses(msg: Message, version: int) -> None:
    with pytest.raises(ProtocolError) as v1:
        encode(msg)
    with pytest.raises(ProtocolError) as v2:
        encode(msg, version)
    assert (v2.value.code, v2.value.detail) == (v1.value.code, v1.value.detail)


def test_refusals_name_the_field() -> None:
    step = MESSAGES["step"]
    frame = bytearray(encode(step, 2))
    at = STEP_HEADER.size + 4 * (len(step.goal.reshape(-1)) + len(step.cylinder.reshape(-1)) + 3)
    frame[at:at + 4] = struct.pack("<f", math.nan)
    with pytest.raises(ProtocolError, match=r"step\.obs: value nan at flat index 3 is not finite") as err:
        decode(bytes(frame))
    assert (err.value.code, err.value.seq) == ("bad_field", step.seq)
    wide = dataclasses.replace(step, obs=step.obs[:-1])
    with pytest.raises(ProtocolError, match=r"step\.obs: expected shape \(6, 31\), got \(5, 31\)"):
        encode(wide, 2)
    lying = bytearray(encode(step, 2))
    lying[16:20] = struct.pack("<I", 5)  # R: one row fewer than the robots (and one obs row)
    with pytest.raises(ProtocolError, match=r"step: \d+ bytes, its header's sizes"):
        decode(bytes(lying))


def test_strided_and_big_endian_arrays_travel_as_little_endian_c_order() -> None:
    step = MESSAGES["step"]
    odd = dataclasses.replace(step, obs=np.asfortranarray(step.obs), goal=step.goal.astype(">f4"),
                              robot_pose=np.repeat(step.robot_pose, 2, axis=0)[::2])
    assert encode(odd, 2) == encode(step, 2)


@by_version
def test_an_act_with_several_bad_resets_is_refused_for_the_same_one_in_both(version: int) -> None:
    twice_then_no_robots = [{"env": 0, "seed": 1, "robots": 4}] * 2 + [{"env": 1, "seed": 1, "robots": 0}]
    v1_frame = frame(MESSAGES["act"], set_key("resets", twice_then_no_robots))
    with pytest.raises(ProtocolError) as v1:
        decode(v1_frame)
    with pytest.raises(ProtocolError) as v2:
        decode(counterpart(v1_frame, version))
    assert (v2.value.code, v2.value.detail, v2.value.seq) == (v1.value.code, v1.value.detail, v1.value.seq)
    assert v1.value.detail.startswith("act.resets[2]: robots must be in")


@pytest.mark.parametrize("msg", MESSAGES.values(), ids=MESSAGES.keys())
def test_encode_refuses_a_version_it_does_not_speak(msg: Message) -> None:
    for version in (0, 4):
        with pytest.raises(ValueError, match=rf"protocol version {version} is not one of \(1, 2, 3\)"):
            encode(msg, version)
