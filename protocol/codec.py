"""Messages to bytes and back: the msgpack envelope and the checks that make decoding safe.

Every frame is one msgpack map ``{"v": 1, "type": "step", ...fields}`` whose
arrays are raw little-endian buffers (``protocol.arrays``) and whose settings are plain maps
(``protocol.schema``). ``decode`` reads untrusted bytes: it bounds every allocation, checks every
key, type, dtype, shape and value, and refuses with exactly one exception type,
``ProtocolError``, whose ``to_message()`` is the ``Error`` to answer with. ``encode`` runs the
same checks, so what one side sends the other side accepts. See docs/protocol.md.

That is version 1. ``encode(msg, version=2)`` (or 3) sends a Step or an Act in that version's
lean layout (``protocol.binary``) and every other message as in version 1; ``decode`` reads
all three, telling them apart by the first byte (a version-1 frame is a msgpack map, which never
starts below 0x80; a version-2 or -3 frame starts with its version number).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterator, Mapping
from typing import Any

import msgpack

from protocol import binary
from protocol.arrays import ArrayError, ArrayField, describe
from protocol.errors import (
    MAX_ENVS,
    MAX_MESSAGE_BYTES,
    MAX_SEQ,
    MAX_STR_LEN,
    TRANSPORT_LIMIT_BYTES,
    ProtocolError,
    check_int,
)
from protocol.messages import (
    ERROR_CODES,
    OBS_SIZE,
    PROTOCOL_VERSIONS,
    SPOKEN_VERSIONS,
    Act,
    Error,
    Goodbye,
    Hello,
    Message,
    Step,
    Welcome,
    filler,
)
from protocol.scenarios import FLAT_KEYS, flat_values, from_flat, other_values
from protocol.schema import SchemaError, from_dict, to_dict
from protocol.world import GATE_OPEN_M, EpisodeSpec, WorldSettings

__all__ = ["MAX_ENVS", "MAX_MESSAGE_BYTES", "MAX_SEQ", "MAX_STR_LEN", "TRANSPORT_LIMIT_BYTES",
           "ProtocolError", "decode", "encode", "frame_version"]

MAP_VERSION = 1
"""The ``v`` of every msgpack-map frame: version 1's messages, and in versions 2 and 3 the messages
without arrays (Hello, Welcome, Error, Goodbye), which travel as in version 1."""
_MAX_MAP_LEN = 32
"""Widest map on the wire is a Step's envelope, 19 keys."""
_MAX_VERSIONS = 16
"""Most versions one Hello may announce."""
_OPTIONAL = {"hello": {"versions": [1]}, "welcome": {"version": 1}}
"""Keys added after version 1, each with the value it takes when absent; a sender leaves a key
out when it has that value, so that a version-1 peer never reads it."""

# A Step's arrays, in wire order. Per-env arrays have one row per environment; per-row arrays
# are concatenated over the environments, and their first axis is the sum of the named per-env
# count array.
_STATUS = ArrayField("step.status", "|u1")
_ENV_FIELDS = tuple(
    (name, ArrayField(f"step.{name}", code, width))
    for name, code, width in (
        ("robots", "<i4", 0),
        ("tick", "<i4", 0),
        ("terminated", "|b1", 0),
        ("truncated", "|b1", 0),
        ("success", "|b1", 0),
        ("goal", "<f4", 2),
        ("cylinder", "<f4", 3),
        ("obstacle_counts", "<i4", 0),
        ("wall_counts", "<i4", 0),
    )
)
_ROW_FIELDS = tuple(
    (name, ArrayField(f"step.{name}", code, width), count)
    for name, code, count, width in (
        ("obs", "<f4", "robots", OBS_SIZE),
        ("reward", "<f4", "robots", 0),
        ("alive", "|b1", "robots", 0),
        ("robot_pose", "<f4", "robots", 3),
        ("obstacles", "<f4", "obstacle_counts", 3),
        ("walls", "<f4", "wall_counts", 5),
    )
)
_ACTIONS = ArrayField("act.actions", "<f4", 2)


def encode(msg: Message, version: int = 1) -> bytes:
    """The frame for ``msg`` in protocol ``version``; ``ProtocolError`` if ``decode`` would
    refuse it."""
    if version != 1:
        if version not in PROTOCOL_VERSIONS:
            raise ValueError(f"protocol version {version!r} is not one of {PROTOCOL_VERSIONS}")
        lean = binary.ENCODERS.get(type(msg))
        if lean is not None:
            return lean(msg, version)
    encoder = _ENCODERS.get(type(msg))
    if encoder is None:
        raise TypeError(f"not a protocol message: {type(msg).__name__}")
    try:
        data = msgpack.packb(encoder(msg))
    except (ArrayError, SchemaError) as err:
        raise ProtocolError("bad_field", str(err)) from None
    if len(data) > MAX_MESSAGE_BYTES:
        raise ProtocolError("too_large", f"message: {len(data)} bytes, limit {MAX_MESSAGE_BYTES}")
    return data


def decode(data: bytes, max_bytes: int = MAX_MESSAGE_BYTES) -> Message:
    """The message in frame ``data``, of any version; ``ProtocolError`` for anything that
    breaks the protocol."""
    if len(data) > max_bytes:
        raise ProtocolError("too_large", f"message: {len(data)} bytes, limit {max_bytes}")
    if data and data[0] < 0x80:
        return binary.decode(data)
    body = _unpack(data, max_bytes)
    kind = _envelope(body)
    try:
        return _DECODERS[kind](body)
    except ProtocolError as err:
        raise ProtocolError(err.code, err.detail, _echo_seq(kind, body)) from None
    except (ArrayError, SchemaError) as err:
        raise ProtocolError("bad_field", str(err), _echo_seq(kind, body)) from None


# --- the envelope --------------------------------------------------------------------------


def frame_version(data: bytes) -> int:
    """The protocol version a frame is written in (that of a msgpack map is 1)."""
    return binary.version_of(data) if data and data[0] < 0x80 else MAP_VERSION


def _unpack(data: bytes, max_bytes: int) -> Any:
    """msgpack with every length bounded, so a hostile frame cannot allocate without limit."""
    try:
        return msgpack.unpackb(
            data,
            raw=False,
            strict_map_key=True,
            max_bin_len=max_bytes,
            max_str_len=4 * MAX_STR_LEN,  # UTF-8 takes at most 4 bytes per character
            max_array_len=MAX_ENVS,
            max_map_len=_MAX_MAP_LEN,
            max_ext_len=0,
        )
    except UnicodeDecodeError:
        raise ProtocolError("malformed", _not_utf8(data)) from None
    except ValueError as err:  # msgpack's errors (ExtraData, FormatError, ...) are ValueErrors
        text = str(err) or type(err).__name__
        over = "exceeds max_" in text and "max_ext_len" not in text
        raise ProtocolError(
            "too_large" if over else "malformed", f"message: not a valid msgpack frame ({text})"
        ) from None


def _not_utf8(data: bytes) -> str:
    """Name the field whose msgpack str is not UTF-8: most likely bytes packed without bin types
    (``use_bin_type=False``), so that an array's data arrives as a str. Runs only on refusal."""
    try:
        body = msgpack.unpackb(data, raw=True, max_bin_len=len(data), max_str_len=len(data),
                               max_array_len=MAX_ENVS, max_map_len=_MAX_MAP_LEN, max_ext_len=0)
    except ValueError:
        body = None
    kind = body.get(b"type") if type(body) is dict else None
    for key, value in body.items() if type(body) is dict else ():
        inner = value.get(b"data") if type(value) is dict else value
        if type(inner) is bytes:
            try:
                inner.decode()
            except UnicodeDecodeError:
                where = ".data" if inner is not value else ""
                name = f"{kind.decode(errors='replace') if type(kind) is bytes else 'message'}."
                field = key.decode(errors="replace") if type(key) is bytes else repr(key)
                return (f"{name}{field}{where}: a msgpack str that is not "
                        f"UTF-8; bytes travel as bin (pack with use_bin_type=True)")
    return "message: a msgpack str that is not UTF-8; bytes travel as bin (use_bin_type=True)"


def _envelope(body: Any) -> str:
    """The message type named by ``body``'s envelope, after checking its version."""
    if type(body) is not dict:
        raise ProtocolError("malformed", f"message: expected a map, got {type(body).__name__}")
    for key in ("v", "type"):
        if key not in body:
            raise ProtocolError("malformed", f"{key}: required envelope key is missing")
    version, kind = body["v"], body["type"]
    if type(version) is not int:
        raise ProtocolError("malformed", f"v: expected an integer, got {describe(version)}")
    if version != MAP_VERSION:
        raise ProtocolError("version", f"v: protocol {version} in a msgpack map, which is version "
                            f"{MAP_VERSION}'s format (this side speaks {SPOKEN_VERSIONS})")
    if type(kind) is not str or kind not in _DECODERS:
        raise ProtocolError("malformed", f"type: unknown message type {describe(kind)}")
    return kind


def _echo_seq(kind: str, body: dict) -> int:
    """The seq an Error should echo: the refused Step's or Act's, when it was valid."""
    seq = body.get("seq")
    valid = kind in ("step", "act") and type(seq) is int and 0 <= seq <= MAX_SEQ
    return seq if valid else -1


def _check_keys(body: dict, keys: frozenset[str], kind: str) -> None:
    if body.keys() == keys:
        return
    optional = _OPTIONAL.get(kind, {}).keys()
    if keys - optional <= body.keys() <= keys:
        return
    missing = sorted(keys - optional - body.keys())
    if missing:
        raise ProtocolError("bad_field", f"{kind}.{missing[0]}: required key is missing")
    extra = sorted(map(str, body.keys() - keys))
    allowed = ", ".join(sorted(keys))
    raise ProtocolError("bad_field", f"{kind}.{extra[0]}: unknown key (allowed: {allowed})")


def _keys(cls: type) -> frozenset[str]:
    return frozenset(("v", "type", *(f.name for f in dataclasses.fields(cls))))


# --- scalars -------------------------------------------------------------------------------


def _str(value: Any, name: str) -> str:
    if type(value) is not str:
        raise ProtocolError("bad_field", f"{name}: expected a string, got {describe(value)}")
    if len(value) > MAX_STR_LEN:
        raise ProtocolError(
            "too_large", f"{name}: {len(value)} characters, limit {MAX_STR_LEN}"
        )
    return value


# --- arrays --------------------------------------------------------------------------------


def _step_fields(wire: Mapping[str, Any]) -> Iterator[tuple[str, ArrayField, int | None]]:
    """A Step's array fields in wire order, each with the rows it must have (None: any).

    The one place that knows how a Step's shapes hang together, for both directions: before
    the caller takes the next field, it has checked this one's wire map in ``wire`` (the frame's
    body). The status array gives the number of envs E, and the per-env counts, once their
    values are checked, give the rows of the per-robot, obstacle and wall arrays. (A
    generator, not a callback: resuming one costs a third of a call.)
    """
    yield "status", _STATUS, None
    envs = len(wire["status"]["data"])
    for name, field in _ENV_FIELDS:
        yield name, field, envs
    rows = _check_env_values(wire)
    for name, field, count in _ROW_FIELDS:
        yield name, field, rows[count]


def _check_env_values(wire: Mapping[str, Any]) -> dict[str, int]:
    """Check status and count values (version 2's checks of the same bytes, in the same
    words); return each count array's sum (the rows it announces)."""
    status = wire["status"]["data"]
    ints = b"".join([wire[name]["data"] for name in ("robots", "tick", "obstacle_counts", "wall_counts")])
    rows, obstacles, walls = binary.check_envs(status, ints, len(status))
    return {"robots": rows, "obstacle_counts": obstacles, "wall_counts": walls}


# --- one encoder and one decoder per message type ------------------------------------------


def _encode_step(msg: Step) -> dict[str, Any]:
    body = {"v": MAP_VERSION, "type": "step", "seq": check_int(msg.seq, "step.seq", 0, MAX_SEQ)}
    arrays = vars(msg)
    for name, field, rows in _step_fields(body):
        body[name] = field.pack(arrays[name], rows)
    return body


def _decode_step(body: dict) -> Step:
    _check_keys(body, _KEYS[Step], "step")
    seq = check_int(body["seq"], "step.seq", 0, MAX_SEQ)
    arrays = {"seq": seq}
    for name, field, rows in _step_fields(body):
        arrays[name] = field.unpack(body[name], rows)
    return _STEP(arrays)


def _encode_act(msg: Act) -> dict[str, Any]:
    if type(msg.resets) is not tuple:
        raise ProtocolError("bad_field", f"act.resets: expected a tuple, got {describe(msg.resets)}")
    resets = [_reset_map(spec) if type(spec) is EpisodeSpec else to_dict(spec) for spec in msg.resets]
    _decode_resets(resets)
    return {
        "v": MAP_VERSION,
        "type": "act",
        "seq": check_int(msg.seq, "act.seq", 0, MAX_SEQ),
        "actions": _ACTIONS.pack(msg.actions),
        "resets": resets,
    }


def _decode_act(body: dict) -> Act:
    _check_keys(body, _KEYS[Act], "act")
    seq = check_int(body["seq"], "act.seq", 0, MAX_SEQ)
    actions = _ACTIONS.unpack(body["actions"])
    return _ACT({"seq": seq, "actions": actions, "resets": _decode_resets(body["resets"])})


def _decode_resets(resets: Any) -> tuple[EpisodeSpec, ...]:
    """EpisodeSpecs from plain maps, at most one per env."""
    if type(resets) is not list:
        raise ProtocolError("bad_field", f"act.resets: expected a list, got {describe(resets)}")
    if not resets:  # most Acts start nothing; building the empty tuple and set cost 1.2 us
        return ()
    return binary.check_resets(tuple(_reset_spec(m, f"act.resets[{i}]") for i, m in enumerate(resets)))


@dataclasses.dataclass(frozen=True)
class ResetMap:
    """An EpisodeSpec as version 1 spells it: the built-in scenarios' parameters are keys of
    their own (``protocol.scenarios.FLAT_KEYS``), sent whatever the scenario, as before scenarios
    were plug-ins; a plug-in's travel under ``params``."""

    env: int
    seed: int
    robots: int
    scenario: str = "open"
    obstacles: int = 0
    gate_opening_m: float = GATE_OPEN_M
    failure_max_fraction: float = 0.0
    params: dict[str, Any] = dataclasses.field(default_factory=dict)


def _reset_map(spec: EpisodeSpec) -> dict[str, Any]:
    """The version-1 map of ``spec``, key for key what it was before plug-ins for a built-in."""
    plain = {"env": spec.env, "seed": spec.seed, "robots": spec.robots, "scenario": spec.scenario,
             **flat_values(spec.params), "failure_max_fraction": spec.failure_max_fraction}
    others = other_values(spec.params)
    return {**plain, "params": others} if others else plain


def _reset_spec(data: Any, path: str) -> EpisodeSpec:
    m = from_dict(ResetMap, data, path)
    try:
        params = from_flat(m.scenario, {key: getattr(m, key) for key in FLAT_KEYS if key in data}, m.params)
        return EpisodeSpec(env=m.env, seed=m.seed, robots=m.robots, scenario=m.scenario, params=params,
                           failure_max_fraction=m.failure_max_fraction)
    except ValueError as err:
        raise SchemaError(f"{path}: {err}") from None


def _plain_body(msg: Hello | Welcome | Error | Goodbye) -> dict[str, Any]:
    """The wire map of a message without arrays; it is checked by decoding it."""
    kind = _KIND[type(msg)]
    body = {"v": MAP_VERSION, "type": kind, **to_dict(msg)}
    for key, absent in _OPTIONAL.get(kind, {}).items():
        if body[key] == absent:
            del body[key]
    _DECODERS[kind](body)
    return body


def _decode_hello(body: dict) -> Hello:
    _check_keys(body, _KEYS[Hello], "hello")
    return Hello(
        sim_name=_str(body["sim_name"], "hello.sim_name"),
        n_envs=check_int(body["n_envs"], "hello.n_envs", 1, MAX_ENVS),
        pid=check_int(body["pid"], "hello.pid", 0, 2**32 - 1),
        versions=_versions(body.get("versions", _OPTIONAL["hello"]["versions"])),
    )


def _versions(value: Any) -> tuple[int, ...]:
    if type(value) is not list or not 1 <= len(value) <= _MAX_VERSIONS:
        raise ProtocolError("bad_field", f"hello.versions: expected a list of 1 to {_MAX_VERSIONS} "
                            f"versions, got {describe(value)}")
    return tuple(check_int(v, f"hello.versions[{i}]", 1, 65535) for i, v in enumerate(value))


def _decode_welcome(body: dict) -> Welcome:
    _check_keys(body, _KEYS[Welcome], "welcome")
    return Welcome(
        run_id=_str(body["run_id"], "welcome.run_id"),
        world=from_dict(WorldSettings, body["world"], "welcome.world"),
        version=check_int(body.get("version", _OPTIONAL["welcome"]["version"]), "welcome.version", 1, 65535),
    )


def _decode_error(body: dict) -> Error:
    _check_keys(body, _KEYS[Error], "error")
    code = _str(body["code"], "error.code")
    if code not in ERROR_CODES:
        raise ProtocolError("bad_field", f"error.code: {code!r} is not one of {ERROR_CODES}")
    return Error(
        code=code,
        detail=_str(body["detail"], "error.detail"),
        seq=check_int(body["seq"], "error.seq", -1, MAX_SEQ),
    )


def _decode_goodbye(body: dict) -> Goodbye:
    _check_keys(body, _KEYS[Goodbye], "goodbye")
    return Goodbye(reason=_str(body["reason"], "goodbye.reason"))


_KIND = {
    Hello: "hello",
    Welcome: "welcome",
    Step: "step",
    Act: "act",
    Error: "error",
    Goodbye: "goodbye",
}
_KEYS = {cls: _keys(cls) for cls in _KIND}


_STEP = filler(Step)
_ACT = filler(Act)
_ENCODERS = {
    Hello: _plain_body,
    Welcome: _plain_body,
    Step: _encode_step,
    Act: _encode_act,
    Error: _plain_body,
    Goodbye: _plain_body,
}
_DECODERS = {
    "hello": _decode_hello,
    "welcome": _decode_welcome,
    "step": _decode_step,
    "act": _decode_act,
    "error": _decode_error,
    "goodbye": _decode_goodbye,
}
