"""The transport's own cap on an incoming frame, above the codec's message limit.

A frame up to ``codec.MAX_MESSAGE_BYTES`` is decoded; one a little larger still arrives and is
answered with a typed ``too_large`` error; past ``TRANSPORT_LIMIT_BYTES`` libzmq drops the
connection before buffering it, so no peer can make a process allocate without bound.
"""

from protocol.codec import MAX_MESSAGE_BYTES

TRANSPORT_LIMIT_BYTES = 2 * MAX_MESSAGE_BYTES
