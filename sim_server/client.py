"""The simulator process: connect to the learner, build the world it names, run what it says.

The simulator never decides the experiment: it introduces itself (Hello), builds the world of
the Welcome, and then answers each Act with the next Step of all its environments, starting
whatever episodes the Act names, until the learner says Goodbye.
"""

from __future__ import annotations

import os
import sys
import time
from dataclasses import dataclass

import zmq

from protocol.codec import TRANSPORT_LIMIT_BYTES, ProtocolError, decode, encode
from protocol.log import MessageLogWriter
from protocol.messages import PROTOCOL_VERSION, Act, Error, Goodbye, Hello, Welcome
from protocol.security import CertificateError, secure_client
from sim_server.vec_env import BadAct, VecEnv

IDLE_POLL_S = 0.02
"""Pause before asking again while the learner has no episode for us (others still joining)."""


class LearnerLost(RuntimeError):
    """The learner did not answer in time or answered with something unusable."""


@dataclass(frozen=True)
class SimOptions:
    """How a simulator process connects and what it offers."""

    endpoint: str
    """The learner's ZeroMQ endpoint, e.g. tcp://127.0.0.1:5555."""
    name: str
    """Name shown in the learner's records and logs."""
    envs: int = 1
    """Environments stepped together in this process."""
    reply_timeout_s: float = 60.0
    """Give up when the learner has not answered for this long."""
    message_log: str | None = None
    """Write every message this process sends and receives to this file."""
    server_certificate: str | None = None
    """CURVE: the learner's public certificate; with ``certificate``, encrypts the link."""
    certificate: str | None = None
    """CURVE: this simulator's secret certificate, listed by the learner."""


class SimClient:
    """One DEALER socket in strict turns with the learner."""

    def __init__(self, options: SimOptions) -> None:
        self.options = options
        self._context = zmq.Context.instance()
        self.socket = self._context.socket(zmq.DEALER)
        self.socket.setsockopt(zmq.LINGER, 0)
        self.socket.setsockopt(zmq.MAXMSGSIZE, TRANSPORT_LIMIT_BYTES)
        if options.server_certificate or options.certificate:
            secure_client(self.socket, options.server_certificate, options.certificate)
        self.socket.connect(options.endpoint)
        self.log = None
        if options.message_log:
            header = {"role": "sim", "name": options.name, "endpoint": options.endpoint}
            self.log = MessageLogWriter(options.message_log, header)

    def run(self) -> str:
        """Serve the learner until it says Goodbye; returns its reason."""
        welcome = self._exchange(Hello(sim_name=self.options.name, n_envs=self.options.envs,
                                       pid=os.getpid()))
        if not isinstance(welcome, Welcome):
            raise LearnerLost(f"expected Welcome, got {type(welcome).__name__}")
        envs = VecEnv(self.options.envs, welcome.world)
        step = envs.initial()
        while True:
            reply = self._exchange(step)
            if isinstance(reply, Goodbye):
                return reply.reason
            if not isinstance(reply, Act) or reply.seq != step.seq:
                raise LearnerLost(f"expected Act for seq {step.seq}, got {_describe(reply)}")
            if not reply.resets and not step.status.any():
                time.sleep(IDLE_POLL_S)  # nothing to run yet: ask again soon, not in a busy loop
            try:
                step = envs.apply(reply)
            except BadAct as err:
                # Refuse it in words the learner understands; the worlds are left untouched.
                answer = self._exchange(Error(code=err.code, detail=str(err), seq=reply.seq))
                raise LearnerLost(f"learner sent an Act we cannot apply ({err}); "
                                  f"it answered {_describe(answer)}") from None

    def close(self) -> None:
        self.socket.close(linger=0)
        if self.log is not None:
            self.log.close()

    def _exchange(self, message):
        payload = encode(message)
        self.socket.send(payload)
        self._log("out", payload)
        if not self.socket.poll(int(self.options.reply_timeout_s * 1000)):
            raise LearnerLost(f"no answer from {self.options.endpoint} "
                              f"in {self.options.reply_timeout_s:.0f} s")
        answer = self.socket.recv()
        self._log("in", answer)
        try:
            reply = decode(answer)
        except ProtocolError as err:
            raise LearnerLost(f"unreadable answer from the learner: {err}") from None
        if isinstance(reply, Error):
            raise LearnerLost(f"learner refused our {type(message).__name__}: "
                              f"{reply.code}: {reply.detail}")
        return reply

    def _log(self, direction: str, payload: bytes) -> None:
        if self.log is not None:
            self.log.write(direction, b"learner", payload)


def _describe(message) -> str:
    seq = getattr(message, "seq", None)
    return type(message).__name__ + (f" seq {seq}" if seq is not None else "")


def run_simulator(options: SimOptions) -> int:
    """Entry point of `tether sim`: exit status 0 when the learner ended the run."""
    try:
        client = SimClient(options)
    except CertificateError as err:
        print(f"sim {options.name}: {err}", file=sys.stderr, flush=True)
        return 2
    try:
        reason = client.run()
    except LearnerLost as err:
        print(f"sim {options.name}: {err}", file=sys.stderr, flush=True)
        return 2
    finally:
        client.close()
    print(f"sim {options.name}: learner said goodbye ({reason}); protocol v{PROTOCOL_VERSION}",
          flush=True)
    return 0
