"""Protocol versions 2 and 3: a Step or an Act as one fixed header and its arrays as raw blobs.

Version 1 sends each array as a msgpack map of dtype, shape and bytes: a Step is 16 of them,
and most of what it costs is msgpack and numpy doing that 16 times. Here a Step is a 28-byte
little-endian header (its sizes and seq) followed by four sections, each the C-order bytes of
its arrays one after another: float32s, int32s, status bytes, bools. Every shape follows from
the header, so the frame's length is checked once; every value of a section is checked by one
scan (floats finite, counts non-negative, statuses known, bools 0 or 1); the arrays are views
of one numpy array per section. An Act is a 20-byte header, its actions and one record per
reset. The two versions differ in that record only: version 2's is a fixed 40 bytes that number
the built-in scenarios and hold their parameters, as it always has; version 3's is 27 fixed
bytes, then the scenario's name and its parameters as a small msgpack map, so a plug-in
scenario travels as a built-in does. The header's version picks the record (``RECORDS``); all
else is one code path. What version 1 checks is checked here, with the same codes; what has no
counterpart (keys, dtype strings, msgpack types) cannot go wrong. Byte for byte in
docs/protocol.md, "Version 2" and "Version 3".
"""

from __future__ import annotations

import dataclasses
import functools
import operator
import struct
from collections.abc import Callable
from itertools import compress
from typing import Any, NamedTuple

import msgpack
import numpy as np

from protocol.arrays import DTYPES, ArrayError, all_finite_f4, bools_ok, describe, pack_array
from protocol.errors import MAX_ENVS, MAX_SEQ, ProtocolError, check_int
from protocol.messages import OBS_SIZE, SPOKEN_VERSIONS, Act, EnvStatus, Step, filler
from protocol.scenarios import ScenarioParams, flat_values, from_flat
from protocol.world import MAX_ROBOTS_PER_ENV, EpisodeSpec

VERSIONS = (2, 3)
"""The versions written here; they differ only in an Act's reset records."""
STEP_KIND, ACT_KIND = 0x53, 0x41  # "S", "A"
STEP_HEADER = struct.Struct("<HHIQIII")
"""version, kind, envs E, seq, robot rows R, obstacles K, walls W."""
ACT_HEADER = struct.Struct("<HHIQI")
"""version, kind, action rows, seq, resets."""
BUILT_INS = ("open", "cylinders", "gate")
"""The scenarios version 2 can start, a name's place its number in the record."""
FIXED_RESET = struct.Struct("<QddIIII")
"""Version 2: seed, gate_opening_m, failure_max_fraction, env, robots, obstacles, scenario (its
place in BUILT_INS)."""
NAMED_RESET = struct.Struct("<QdIIBH")
"""Version 3: seed, failure_max_fraction, env, robots, then the bytes of the scenario's name
(UTF-8) and of its parameters (a msgpack map) that follow."""
MAX_NAME_BYTES = 64
MAX_PARAMS_BYTES = 1024
"""A reset's parameters, packed: a few numbers take tens of bytes."""

ENVS, ROWS, OBSTACLES, WALLS = range(4)
_F4, _I4, _U1, _B1 = (DTYPES[code] for code in ("<f4", "<i4", "|u1", "|b1"))
SECTIONS = (
    (_F4, (("goal", 2, ENVS), ("cylinder", 3, ENVS), ("obs", OBS_SIZE, ROWS), ("reward", 0, ROWS),
           ("robot_pose", 3, ROWS), ("obstacles", 3, OBSTACLES), ("walls", 5, WALLS))),
    (_I4, (("robots", 0, ENVS), ("tick", 0, ENVS), ("obstacle_counts", 0, ENVS),
           ("wall_counts", 0, ENVS))),
    (_U1, (("status", 0, ENVS),)),
    (_B1, (("terminated", 0, ENVS), ("truncated", 0, ENVS), ("success", 0, ENVS),
           ("alive", 0, ROWS))),
)
"""A Step's arrays in frame order, by section: (field, values per row or 0 for 1-D, what
counts its rows)."""
FIELDS = tuple((dtype, name, width, rows) for dtype, fields in SECTIONS for name, width, rows in fields)
_ARRAYS = operator.attrgetter(*(name for _, name, _, _ in FIELDS))
_INT_FIELDS = ("robots", "tick", "obstacle_counts", "wall_counts")
_NON_NEGATIVE = ("tick", "robots", "obstacle_counts", "wall_counts")
"""The int32 fields in the order a negative value is named (version 1's order)."""
_STATUS_BYTES = bytes(EnvStatus)
_IDLE_MASK = bytes(1 if s == EnvStatus.IDLE else 0 for s in range(256))
_NO_SIGN_BIT = bytes(range(0x80))


class Layout(NamedTuple):
    """Where a Step of sizes (E, R, K, W) keeps everything in its frame."""

    size: int
    """The frame's length, header included."""
    sections: tuple[tuple[np.dtype, int, int], ...]
    """Each section's dtype, item count and byte offset."""
    views: tuple[tuple[str, int, int, int, tuple[int, int] | None], ...]
    """Each array: field, section, first and end item in the section, 2-D shape or None."""
    shapes: list[tuple[int, ...]]
    """Each array's shape, in frame order."""
    flat: tuple[tuple[str, int, slice], ...]
    """The 1-D arrays: field, section, items; and the 2-D ones, reshaped (a reshape costs as
    much as a slice, so the 1-D ones are built apart, in one comprehension):"""
    shaped: tuple[tuple[str, int, slice, tuple[int, int]], ...]


@functools.lru_cache(maxsize=256)
def layout(sizes: tuple[int, int, int, int]) -> Layout:
    """Worked out once per sizes: a run repeats a few."""
    offset, sections, views, shapes = STEP_HEADER.size, [], [], []
    for index, (dtype, fields) in enumerate(SECTIONS):
        items = 0
        for name, width, rows in fields:
            n = sizes[rows]
            shape = (n, width) if width else (n,)
            views.append((name, index, items, items + n * (width or 1), shape if width else None))
            shapes.append(shape)
            items += n * (width or 1)
        sections.append((dtype, items, offset))
        offset += items * dtype.itemsize
    flat = tuple((name, i, slice(a, b)) for name, i, a, b, shape in views if shape is None)
    shaped = tuple((name, i, slice(a, b), shape) for name, i, a, b, shape in views if shape)
    return Layout(offset, tuple(sections), tuple(views), shapes, flat, shaped)


def version_of(data: bytes) -> int:
    """The version a binary frame announces (its first two bytes, little-endian)."""
    return int.from_bytes(data[:2], "little")


# --- decoding --------------------------------------------------------------------------------


def decode(data: bytes) -> Step | Act:
    """The Step or Act in binary frame ``data`` (its first byte below 0x80)."""
    if len(data) < 4:
        raise ProtocolError("malformed", f"message: {len(data)} bytes, shorter than a header")
    version, kind = struct.unpack_from("<HH", data)
    if version not in VERSIONS:
        raise ProtocolError("version", f"version: protocol {version}, this side speaks {SPOKEN_VERSIONS} "
                            "(version 1 frames are msgpack maps)")
    if kind == STEP_KIND:
        return _decode_step(data)
    if kind == ACT_KIND:
        return _decode_act(data, RECORDS[version])
    raise ProtocolError("malformed", f"kind: {kind:#06x} is not a binary message (S or A)")


def _decode_step(data: bytes) -> Step:
    if len(data) < STEP_HEADER.size:
        raise ProtocolError("malformed", f"step: {len(data)} bytes, shorter than its header")
    _, _, envs, seq, rows, obstacles, walls = STEP_HEADER.unpack_from(data)
    check_int(seq, "step.seq", 0, MAX_SEQ)
    where = layout((envs, rows, obstacles, walls))
    if len(data) != where.size:
        raise ProtocolError("malformed", f"step: {len(data)} bytes, its header's sizes (E {envs}, "
                            f"R {rows}, K {obstacles}, W {walls}) make {where.size}")
    (_, _, floats_at), (_, _, ints_at), (_, _, status_at), (_, _, flags_at) = where.sections
    try:
        sums = check_envs(data[status_at:flags_at], data[ints_at:status_at], envs)
        if sums != (rows, obstacles, walls):
            _refuse_sizes(sums, (rows, obstacles, walls))
        _check_floats(data, floats_at, ints_at, where)
        _check_flags(data, flags_at, where)
    except ProtocolError as err:
        raise ProtocolError(err.code, err.detail, seq) from None
    sections = [np.frombuffer(data, dtype, n, at) for dtype, n, at in where.sections]
    fields: dict[str, Any] = {name: sections[i][items] for name, i, items in where.flat}
    for name, i, items, shape in where.shaped:
        fields[name] = sections[i][items].reshape(shape)
    fields["seq"] = seq
    return _STEP(fields)


class Records(NamedTuple):
    """How one version writes an Act's resets."""

    size: int
    """A record's fixed bytes."""
    fixed: bool
    """Every record is ``size`` bytes, so the header's sizes make the frame's length."""
    split: Callable[[bytes, int, int], list[Any]]
    """The ``n`` records from ``data[at:]``, which they fill exactly (``malformed`` otherwise)."""
    spec: Callable[[Any, int], EpisodeSpec]
    """The episode record ``i`` starts (a ValueError or ``ProtocolError`` when it is refused)."""
    record: Callable[[EpisodeSpec, int], bytes]
    """The record of reset ``i``, once its fields' types are checked."""


def _decode_act(data: bytes, records: Records) -> Act:
    if len(data) < ACT_HEADER.size:
        raise ProtocolError("malformed", f"act: {len(data)} bytes, shorter than its header")
    _, _, rows, seq, n_resets = ACT_HEADER.unpack_from(data)
    check_int(seq, "act.seq", 0, MAX_SEQ)
    if n_resets > MAX_ENVS:
        raise ProtocolError("too_large", f"act.resets: {n_resets} items, limit {MAX_ENVS}", seq)
    actions_end = ACT_HEADER.size + 8 * rows
    least = actions_end + records.size * n_resets
    if len(data) != least if records.fixed else len(data) < least:
        raise ProtocolError("malformed", f"act: {len(data)} bytes, its header's {rows} rows and "
                            f"{n_resets} resets make {'' if records.fixed else 'at least '}{least}")
    split = records.split(data, actions_end, n_resets)
    actions = np.ndarray((rows, 2), _F4, data, ACT_HEADER.size)
    try:
        _check_floats(data, ACT_HEADER.size, actions_end)
        resets = _read_resets(records, split) if split else ()
    except ProtocolError as err:
        raise ProtocolError(err.code, err.detail, seq) from None
    return _ACT({"seq": seq, "actions": actions, "resets": resets})


def _read_resets(records: Records, split: list[Any]) -> tuple[EpisodeSpec, ...]:
    specs = []
    for i, record in enumerate(split):
        try:
            specs.append(records.spec(record, i))
        except ValueError as err:
            raise ProtocolError("bad_field", f"act.resets[{i}]: {err}") from None
    return check_resets(tuple(specs))


def _split_fixed(data: bytes, at: int, n: int) -> list[tuple[Any, ...]]:
    return list(FIXED_RESET.iter_unpack(data[at:at + FIXED_RESET.size * n]))


def _fixed_spec(record: tuple[Any, ...], i: int) -> EpisodeSpec:
    seed, opening, fraction, env, robots, obstacles, number = record
    if number >= len(BUILT_INS):
        choices = ", ".join(f"{k} ({name})" for k, name in enumerate(BUILT_INS))
        raise ProtocolError("bad_field", f"act.resets[{i}].scenario: {number} is not one of {choices}")
    scenario = BUILT_INS[number]  # the other scenario's parameter is checked, not used (as in v1)
    params = from_flat(scenario, {"obstacles": obstacles, "gate_opening_m": opening}, {})
    return EpisodeSpec(env=env, seed=seed, robots=robots, scenario=scenario, params=params,
                       failure_max_fraction=fraction)


def _fixed_record(spec: EpisodeSpec, i: int) -> bytes:
    if spec.scenario not in BUILT_INS:
        raise ProtocolError("bad_field", f"act.resets[{i}].scenario: {spec.scenario!r} is a plug-in "
                            f"scenario, which needs protocol version 3 (version 2 numbers only "
                            f"{', '.join(BUILT_INS)})")
    flat = flat_values(spec.params)
    return FIXED_RESET.pack(spec.seed, flat["gate_opening_m"], spec.failure_max_fraction, spec.env,
                            spec.robots, flat["obstacles"], BUILT_INS.index(spec.scenario))


def _split_named(data: bytes, at: int, n: int) -> list[tuple[tuple[int, ...], bytes, bytes]]:
    """Each record's fixed fields, its name's bytes and its parameters' bytes."""
    records = []
    for i in range(n):
        if len(data) < at + NAMED_RESET.size:
            raise ProtocolError("malformed", f"act.resets[{i}]: {len(data) - at} bytes left, "
                                f"shorter than a reset's {NAMED_RESET.size}")
        *fixed, name_bytes, params_bytes = NAMED_RESET.unpack_from(data, at)
        at += NAMED_RESET.size
        end = at + name_bytes + params_bytes
        if len(data) < end:
            raise ProtocolError("malformed", f"act.resets[{i}]: its name and parameters need "
                                f"{name_bytes + params_bytes} bytes, {len(data) - at} are left")
        records.append((tuple(fixed), data[at:at + name_bytes], data[at + name_bytes:end]))
        at = end
    if at != len(data):
        raise ProtocolError("malformed", f"act: {len(data) - at} bytes after its "
                            f"{'last reset' if n else 'actions'}")
    return records


def _named_spec(record: tuple[tuple[int, ...], bytes, bytes], i: int) -> EpisodeSpec:
    (seed, fraction, env, robots), name, packed = record
    _check_sizes(name, packed, i)
    try:  # msgpack's errors, and a bad UTF-8 name, are ValueErrors; an unhashable key a TypeError
        params = msgpack.unpackb(packed, use_list=False, max_ext_len=0)
        scenario = name.decode("utf-8")
    except (ValueError, TypeError) as err:
        raise ProtocolError("malformed", f"act.resets[{i}]: its name or parameters do not decode "
                            f"({type(err).__name__})") from None
    if type(params) is not dict or not all(type(k) is str for k in params):
        raise ProtocolError("bad_field", f"act.resets[{i}].params: expected a map with string "
                            f"keys, got {describe(params)}")
    return EpisodeSpec(env=env, seed=seed, robots=robots, scenario=scenario, params=params,
                       failure_max_fraction=fraction)


def _named_record(spec: EpisodeSpec, i: int) -> bytes:
    name, params = spec.scenario.encode(), msgpack.packb(dataclasses.asdict(spec.params))
    _check_sizes(name, params, i)
    return NAMED_RESET.pack(spec.seed, spec.failure_max_fraction, spec.env, spec.robots, len(name),
                            len(params)) + name + params


def _check_sizes(name: bytes, params: bytes, i: int) -> None:
    if len(name) > MAX_NAME_BYTES or len(params) > MAX_PARAMS_BYTES:
        raise ProtocolError("too_large", f"act.resets[{i}]: a {len(name)}-byte name and {len(params)} "
                            f"bytes of parameters, limits {MAX_NAME_BYTES} and {MAX_PARAMS_BYTES}")


RECORDS = {2: Records(FIXED_RESET.size, True, _split_fixed, _fixed_spec, _fixed_record),
           3: Records(NAMED_RESET.size, False, _split_named, _named_spec, _named_record)}
"""Each version's reset records, by the version its header names."""


def carries(version: int, scenario: str) -> bool:
    """Whether an Act of protocol ``version`` can start an episode of ``scenario``: version 1's
    maps and version 3's records name any scenario, version 2's number the built-ins."""
    return version != 2 or scenario in BUILT_INS


# --- the checks both directions make ---------------------------------------------------------


def check_resets(specs: tuple[EpisodeSpec, ...]) -> tuple[EpisodeSpec, ...]:
    """``specs``, once no env is reset twice: checked after every spec is read, as version 1
    reads them, so that both refuse the same reset first."""
    seen: set[int] = set()
    for i, spec in enumerate(specs):
        if spec.env in seen:
            raise ProtocolError("bad_field", f"act.resets[{i}].env: env {spec.env} reset twice")
        seen.add(spec.env)
    return specs


def check_envs(status: bytes, ints: bytes, envs: int) -> tuple[int, int, int]:
    """Check the per-env values (statuses known, counts and ticks non-negative, at most 64
    robots, none in an idle env); return the rows the counts announce: R, K and W.

    Bytes methods and ``struct`` rather than numpy: a few dozen values cost less than one numpy
    call. Layout counts are zero on every Step but a FIRST, which one count of zero bytes tells.
    """
    if status.translate(None, _STATUS_BYTES):
        bad = next(i for i, s in enumerate(status) if s not in _STATUS_BYTES)
        raise ProtocolError("bad_field", f"step.status[{bad}]: {status[bad]} is no EnvStatus")
    if ints[3::4].translate(None, _NO_SIGN_BIT):
        for name in _NON_NEGATIVE:
            column = _column(ints, name, envs)
            if min(column) < 0:
                bad = column.index(min(column))
                raise ProtocolError("bad_field", f"step.{name}[{bad}]: {column[bad]} is negative")
    robots = _column(ints, "robots", envs)
    if envs and max(robots) > MAX_ROBOTS_PER_ENV:
        bad = robots.index(max(robots))
        raise ProtocolError("bad_field", f"step.robots[{bad}]: {robots[bad]} is over {MAX_ROBOTS_PER_ENV}")
    if any(compress(robots, status.translate(_IDLE_MASK))):
        raise ProtocolError("bad_field", "step.robots: an IDLE env has robots")
    if ints.count(0, 8 * envs) == 8 * envs:
        return sum(robots), 0, 0
    return sum(robots), sum(_column(ints, "obstacle_counts", envs)), sum(_column(ints, "wall_counts", envs))


def _column(ints: bytes, name: str, envs: int) -> tuple[int, ...]:
    """An int32 field's values out of the int section's bytes."""
    return _int32s(envs).unpack_from(ints, 4 * envs * _INT_FIELDS.index(name))


@functools.lru_cache(maxsize=64)
def _int32s(n: int) -> struct.Struct:
    return struct.Struct(f"<{n}i")


def _refuse_sizes(sums: tuple[int, int, int], header: tuple[int, int, int]) -> None:
    for (counts, what), got, want in zip(
            (("robots", "robot rows R"), ("obstacle_counts", "obstacles K"), ("wall_counts", "walls W")),
            sums, header, strict=True):
        if got != want:
            raise ProtocolError("bad_field", f"step.{counts}: sum to {got}, the header's {what} is {want}")


def _check_floats(data: bytes, start: int, end: int, where: Layout | None = None) -> None:
    """Every float32 of ``data[start:end]`` is finite (version 1's test, in place). The refusal
    names the field: a Step's, found in ``where``, or the Act's actions."""
    if all_finite_f4(data, start, end):
        return
    flat = np.frombuffer(data, _F4, (end - start) // 4, start)
    index = int(np.flatnonzero(~np.isfinite(flat))[0])
    name, at = "act.actions", index
    for field, section, first, last, _ in where.views if where is not None else ():
        if section == 0 and first <= index < last:
            name, at = f"step.{field}", index - first
            break
    raise ProtocolError("bad_field", f"{name}: value {flat[index]} at flat index {at} is not finite")


def _check_flags(data: bytes, flags_at: int, where: Layout) -> None:
    if not bools_ok(data[flags_at:]):
        for name, index, start, end, _ in where.views:
            if index == 3 and not bools_ok(data[flags_at + start:flags_at + end]):
                raise ProtocolError("bad_field", f"step.{name}: bool bytes must be 0 or 1")


# --- encoding --------------------------------------------------------------------------------


def encode_step(msg: Step, version: int) -> bytes:
    """The frame of ``msg`` in ``version`` (2 or 3: the same bytes but the header's version);
    ``ProtocolError`` where ``decode`` would refuse it."""
    check_int(msg.seq, "step.seq", 0, MAX_SEQ)
    arrays = _ARRAYS(msg)
    status = msg.status
    if list(map(type, arrays)) == _NDARRAYS and list(map(_DTYPE_OF, arrays)) == _DTYPES and status.ndim == 1:
        # The common case, each part checked for all 16 arrays at once: C loops, not Python.
        envs = len(status)
        shapes = list(map(_SHAPE_OF, arrays))
        if [shapes[i] for i in _ENV_FIELDS] == _env_shapes(envs):
            ints = b"".join(map(_TOBYTES, arrays[_INTS]))
            sizes = (envs, *check_envs(status.tobytes(), ints, envs))
            where = layout(sizes)
            if shapes == where.shapes:
                header = STEP_HEADER.pack(version, STEP_KIND, envs, msg.seq, *sizes[1:])
                try:  # a C-contiguous array is its own bytes: joined without a copy of its own
                    frame = b"".join([header, *arrays])
                except TypeError:  # another memory layout
                    frame = b"".join([header, *map(_TOBYTES, arrays)])
                return _checked(frame, where)
    return _encode_step_slowly(msg, arrays, version)


def _encode_step_slowly(msg: Step, arrays: tuple[Any, ...], version: int) -> bytes:
    """A Step whose arrays are not all of their dtype and shape: other byte orders and layouts
    are converted, the rest refused in version 1's words."""
    status = msg.status
    if type(status) is np.ndarray and status.ndim == 1:
        envs = len(status)
    else:  # refused, unless it is a sequence that numpy takes as 1-D
        envs = len(_blob(status, _U1, "status", 0, None))
    blobs = [_blob(a, dtype, name, width, envs) if rows == ENVS else b""
             for a, (dtype, name, width, rows) in zip(arrays, FIELDS, strict=True)]
    sizes = (envs, *check_envs(blobs[_FIELD_INDEX["status"]], b"".join(blobs[_INTS]), envs))
    for i, (a, (dtype, name, width, rows)) in enumerate(zip(arrays, FIELDS, strict=True)):
        if rows != ENVS:
            blobs[i] = _blob(a, dtype, name, width, sizes[rows])
    header = STEP_HEADER.pack(version, STEP_KIND, envs, msg.seq, *sizes[1:])
    return _checked(b"".join([header, *blobs]), layout(sizes))


def _checked(frame: bytes, where: Layout) -> bytes:
    """``frame`` once its floats and bools pass decoding's checks."""
    (_, _, floats_at), (_, _, ints_at), _, (_, _, flags_at) = where.sections
    _check_floats(frame, floats_at, ints_at, where)
    _check_flags(frame, flags_at, where)
    return frame


@functools.lru_cache(maxsize=64)
def _env_shapes(envs: int) -> list[tuple[int, ...]]:
    return [shape for shape, (_, _, _, rows) in zip(layout((envs, 0, 0, 0)).shapes, FIELDS, strict=True)
            if rows == ENVS]


def _blob(a: Any, dtype: np.dtype, name: str, width: int, rows: int | None) -> bytes:
    """The little-endian C-order bytes of array field ``name``, checked for its dtype and
    shape (``rows`` long, any length if None) as version 1 checks them, in its words."""
    if type(a) is np.ndarray and a.dtype is dtype and a.shape == ((rows, width) if width else (rows,)):
        return a.tobytes()
    shape = (rows, width) if width else (rows,)
    try:
        return pack_array(a, f"step.{name}", dtype.str, shape)["data"]
    except ArrayError as err:
        raise ProtocolError("bad_field", str(err)) from None


def encode_act(msg: Act, version: int) -> bytes:
    """The frame of ``msg`` in ``version``, its resets in that version's records; ``ProtocolError``
    where ``decode`` would refuse it."""
    check_int(msg.seq, "act.seq", 0, MAX_SEQ)
    actions = msg.actions
    if type(actions) is np.ndarray and actions.dtype is _F4 and actions.ndim == 2 and actions.shape[1] == 2:
        data = actions.tobytes()
    else:
        try:
            data = pack_array(actions, "act.actions", "<f4", (None, 2))["data"]
        except ArrayError as err:
            raise ProtocolError("bad_field", str(err)) from None
    rows = len(data) // 8
    if type(msg.resets) is not tuple:
        raise ProtocolError("bad_field", f"act.resets: expected a tuple, got {describe(msg.resets)}")
    form = RECORDS[version]
    records = [_record(spec, i, form) for i, spec in enumerate(msg.resets)]
    if len(records) > MAX_ENVS:
        raise ProtocolError("too_large", f"act.resets: {len(records)} items, limit {MAX_ENVS}")
    frame = b"".join([ACT_HEADER.pack(version, ACT_KIND, rows, msg.seq, len(records)), data, *records])
    _check_floats(frame, ACT_HEADER.size, ACT_HEADER.size + len(data))
    if records:
        _read_resets(form, form.split(frame, ACT_HEADER.size + len(data), len(records)))
    return frame


def _record(spec: Any, i: int, form: Records) -> bytes:
    """One reset's record; its values' types are checked here, their ranges by decoding it."""
    if type(spec) is not EpisodeSpec:
        raise ProtocolError("bad_field", f"act.resets[{i}]: expected an EpisodeSpec, got "
                            f"{describe(spec)}")
    for name in ("env", "seed", "robots"):
        if type(getattr(spec, name)) is not int:
            raise ProtocolError("bad_field", f"act.resets[{i}].{name}: expected an integer, got "
                                f"{describe(getattr(spec, name))}")
    if type(spec.failure_max_fraction) not in (int, float):
        raise ProtocolError("bad_field", f"act.resets[{i}].failure_max_fraction: expected a number, "
                            f"got {describe(spec.failure_max_fraction)}")
    if type(spec.scenario) is not str or not isinstance(spec.params, ScenarioParams):
        raise ProtocolError("bad_field", f"act.resets[{i}]: scenario {describe(spec.scenario)} with "
                            f"parameters {describe(spec.params)}")
    try:
        return form.record(spec, i)
    except struct.error:  # a value beyond its field's width: out of range
        raise ProtocolError("bad_field", f"act.resets[{i}]: a value is outside its range "
                            f"({spec})") from None


_FIELD_INDEX = {name: i for i, (_, name, _, _) in enumerate(FIELDS)}
_INTS = slice(_FIELD_INDEX["robots"], _FIELD_INDEX["status"])
_ENV_FIELDS = [i for i, (_, _, _, rows) in enumerate(FIELDS) if rows == ENVS]
_NDARRAYS = [np.ndarray] * len(FIELDS)
_DTYPES = [dtype for dtype, _, _, _ in FIELDS]
_DTYPE_OF = operator.attrgetter("dtype")
_SHAPE_OF = operator.attrgetter("shape")
_TOBYTES = np.ndarray.tobytes
_STEP = filler(Step)
_ACT = filler(Act)
ENCODERS = {Step: encode_step, Act: encode_act}
"""The messages versions 2 and 3 write their own way; the others travel as in version 1."""
