"""tether: the wire protocol shared by the simulator and the learner (no Box2D, no torch)."""

from protocol import messages
from protocol.codec import MAX_MESSAGE_BYTES, ProtocolError, decode, encode
from protocol.log import LogRecord, MessageLogError, MessageLogReader, MessageLogWriter
from protocol.messages import PROTOCOL_VERSION
from protocol.world import EpisodeSpec, WorldSettings

__all__ = [
    "MAX_MESSAGE_BYTES",
    "PROTOCOL_VERSION",
    "EpisodeSpec",
    "LogRecord",
    "MessageLogError",
    "MessageLogReader",
    "MessageLogWriter",
    "ProtocolError",
    "WorldSettings",
    "decode",
    "encode",
    "messages",
]
