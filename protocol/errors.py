"""The limits every frame is held to, the one exception a refused frame raises, and the
bounded-integer check every version holds its integers to.

Every wire version (``protocol.codec`` for version 1's msgpack maps, ``protocol.binary`` for
versions 2 and 3's blobs) refuses with ``ProtocolError`` under the same limits; see docs/protocol.md.
"""

from __future__ import annotations

from typing import Any

from protocol.arrays import describe
from protocol.messages import ERROR_CODES, Error

MAX_MESSAGE_BYTES = 64 * 2**20
"""Largest frame ``decode`` accepts unless told otherwise; checked before unpacking."""
TRANSPORT_LIMIT_BYTES = 2 * MAX_MESSAGE_BYTES
"""libzmq's cap on an incoming frame (ZMQ_MAXMSGSIZE on both sockets): a frame a little over
MAX_MESSAGE_BYTES is still answered with ``too_large``; past this the connection is dropped
before the frame is buffered, so no peer can make a process allocate without bound."""
MAX_STR_LEN = 4096
"""Longest string field, in characters."""
MAX_ENVS = 65536
"""Most environments in one simulator process (``EpisodeSpec.env`` < 65536), and most items
in one list (an Act's resets)."""
MAX_SEQ = 2**63 - 1


class ProtocolError(Exception):
    """A frame that ``decode`` (or a message that ``encode``) refuses.

    ``code`` is one of ``ERROR_CODES``; ``detail`` names the offending field; ``seq`` is the
    refused message's seq when it had a valid one, else -1.
    """

    def __init__(self, code: str, detail: str, seq: int = -1) -> None:
        if code not in ERROR_CODES:
            raise ValueError(f"unknown error code {code!r}")
        super().__init__(code, detail, seq)
        self.code = code
        self.detail = detail
        self.seq = seq

    def __str__(self) -> str:
        return f"{self.code}: {self.detail}"

    def to_message(self) -> Error:
        """The ``Error`` that answers the refused message (detail cut to the string limit)."""
        return Error(code=self.code, detail=self.detail[:MAX_STR_LEN], seq=self.seq)


def check_int(value: Any, name: str, lo: int, hi: int) -> int:
    """``value``, once it is an int in [lo, hi]; every version checks its integers with it."""
    if type(value) is not int:
        raise ProtocolError("bad_field", f"{name}: expected an integer, got {describe(value)}")
    if not lo <= value <= hi:
        raise ProtocolError("bad_field", f"{name}: {value} is outside [{lo}, {hi}]")
    return value
