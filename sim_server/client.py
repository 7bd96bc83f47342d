"""The simulator process: connect to the learner, build the world it names, run what it says.

The simulator never decides the experiment: it introduces itself (Hello), builds the world of
the Welcome, and then answers each Act with the next Step of all its environments, starting
whatever episodes the Act names, until the learner says Goodbye.

It survives a learner that misbehaves or goes away (docs/protocol.md, "A simulator with a
misbehaving or lost learner"):
- a reply it cannot use (unreadable, out of turn, an Act that ``VecEnv.apply`` refuses) is
  answered with a typed ``Error`` and counted; the worlds are untouched and the simulator
  waits for another answer to the same turn;
- a learner that falls silent, drops the connection or no longer knows us (``unknown_peer``)
  is rejoined Lazy-Pirate style: close the socket, open a fresh one, say Hello again, with
  exponential backoff, for at most ``rejoin_s``; the episodes in flight are dropped (the
  learner hands them out again).
"""

from __future__ import annotations

import os
import socket
import sys
import time
from collections import Counter
from dataclasses import dataclass, field

import zmq
from zmq.utils.monitor import recv_monitor_message

from protocol.codec import MAX_STR_LEN, TRANSPORT_LIMIT_BYTES, ProtocolError, decode, encode
from protocol.log import MessageLogWriter
from protocol.messages import PROTOCOL_VERSIONS, Act, Error, Goodbye, Hello, Welcome
from protocol.security import CertificateError, secure_client
from sim_server.vec_env import BadAct, VecEnv

IDLE_POLL_S = 0.02
"""Pause before asking again while the learner has no episode for us (others still joining)."""
BACKOFF_FIRST_S = 0.25
"""Wait before the first attempt to rejoin a lost learner; doubled after every attempt ..."""
BACKOFF_CAP_S = 5.0
"""... up to this (the ZeroMQ guide's Paranoid Pirate backoff)."""
HANDSHAKE_FAILURES = {
    zmq.EVENT_HANDSHAKE_FAILED_AUTH: "our key is not allowed",
    zmq.EVENT_HANDSHAKE_FAILED_PROTOCOL: "security mechanism or protocol mismatch",
}


class LearnerLost(RuntimeError):
    """The learner fell silent, closed the connection, or no longer knows us: rejoin it."""


class LearnerRefused(RuntimeError):
    """The learner refused us (an Error to what we sent, or our keys): trying again cannot help."""


class GaveUp(RuntimeError):
    """The learner stayed lost for the whole rejoin budget."""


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
    """The learner is lost when it has not answered for this long."""
    rejoin_s: float = 60.0
    """Keep trying to rejoin a lost learner for this long, s; 0 never rejoins."""
    message_log: str | None = None
    """Write every message this process sends and receives to this file."""
    server_certificate: str | None = None
    """CURVE: the learner's public certificate; with ``certificate``, encrypts the link."""
    certificate: str | None = None
    """CURVE: this simulator's secret certificate, listed by the learner."""
    protocol_versions: tuple[int, ...] = PROTOCOL_VERSIONS
    """The protocol versions offered in the Hello; (1,) makes a version-1 simulator."""


@dataclass(frozen=True)
class Farewell:
    """How a run with the learner ended: its Goodbye, and our refusal that it answered, if any."""

    reason: str
    after_refusal: str | None = None


@dataclass
class Rejoining:
    """Attempts to rejoin a lost learner: exponential backoff inside a total budget."""

    budget_s: float
    why: str
    started: float = field(default_factory=time.monotonic)
    attempts: int = 0

    def remaining_s(self) -> float:
        return self.started + self.budget_s - time.monotonic()

    def next_delay_s(self) -> float | None:
        """Seconds to wait before the next attempt, None when the budget is spent."""
        remaining = self.remaining_s()
        if remaining <= 0:
            return None
        self.attempts += 1
        return min(BACKOFF_FIRST_S * 2 ** (self.attempts - 1), BACKOFF_CAP_S, remaining)


class SimClient:
    """One DEALER socket at a time in strict turns with the learner."""

    def __init__(self, options: SimOptions) -> None:
        self.options = options
        self.stats: Counter[str] = Counter()
        self._context = zmq.Context.instance()
        self._poller = zmq.Poller()
        self._refusal: str | None = None
        self.version = 1
        """The protocol version of the session, once a Welcome has said it."""
        self.socket, self._monitor = self._open_socket()
        self.log = None
        if options.message_log:
            header = {"role": "sim", "name": options.name, "endpoint": options.endpoint}
            self.log = MessageLogWriter(options.message_log, header)

    def run(self) -> Farewell:
        """Serve the learner, rejoining it when it is lost, until it says Goodbye."""
        rejoining = None
        while True:
            try:
                welcome = self._join(rejoining)
                if rejoining is not None:
                    self._note_rejoined()
                    rejoining = None
                if isinstance(welcome, Goodbye):
                    return self._farewell(welcome)
                return self._serve(welcome)
            except LearnerLost as lost:
                rejoining = rejoining or Rejoining(self.options.rejoin_s, str(lost))
                self._rejoin(rejoining)

    def close(self) -> None:
        self._close_socket()
        if self.log is not None:
            self.log.close()

    def summary(self) -> str:
        """The counts for the exit line, e.g. '; 2 bad messages from the learner answered ...'."""
        text = ""
        errors = {k.removeprefix("errors."): n for k, n in self.stats.items() if k.startswith("errors.")}
        if errors:
            counts = ", ".join(f"{code} {n}" for code, n in sorted(errors.items()))
            text += (f"; {_count(sum(errors.values()), 'bad message')} from the learner answered "
                     f"with errors ({counts})")
        if self.stats["rejoins"]:
            text += f"; rejoined the learner {_count(self.stats['rejoins'], 'time')}"
        return text

    # --- one session: Hello, Welcome, then Steps and Acts -------------------------------------

    def _join(self, rejoining: Rejoining | None) -> Welcome | Goodbye:
        """Say Hello; while rejoining, wait no longer than the budget has left."""
        wait_s = self.options.reply_timeout_s
        if rejoining is not None:
            wait_s = max(0.0, min(wait_s, rejoining.remaining_s()))
        offered = self.options.protocol_versions
        self._send(Hello(sim_name=self.options.name, n_envs=self.options.envs, pid=os.getpid(),
                         versions=offered))
        while True:
            welcome = self._answer(Welcome, wait_s)
            if isinstance(welcome, Goodbye):
                return welcome
            if welcome.version in offered:
                self.version = welcome.version
                return welcome
            self._refuse("version", f"welcome.version: {welcome.version} is not one of the versions "
                         f"offered ({', '.join(map(str, offered))})", -1)

    def _note_rejoined(self) -> None:
        self.stats["rejoins"] += 1
        print(f"sim {self.options.name}: rejoined the learner at {self.options.endpoint}",
              file=sys.stderr, flush=True)

    def _serve(self, welcome: Welcome) -> Farewell:
        """Step the Welcome's world as the Acts say; a fresh VecEnv per session."""
        envs = VecEnv(self.options.envs, welcome.world)
        step = envs.initial()
        self._send(step)
        while True:
            act = self._answer(Act, self.options.reply_timeout_s)
            if isinstance(act, Goodbye):
                return self._farewell(act)
            try:
                next_step = envs.apply(act)
            except BadAct as err:
                self._refuse(err.code, str(err), act.seq)  # the worlds are left as they were
                continue
            if not act.resets and not step.status.any():
                time.sleep(IDLE_POLL_S)  # nothing to run yet: ask again soon, not in a busy loop
            step = next_step
            self._send(step)

    def _answer(self, expected: type, wait_s: float) -> Welcome | Act | Goodbye:
        """The learner's answer to what we sent last: an ``expected`` message or Goodbye.

        Anything else is refused with a typed Error, and we wait for another answer to the
        same turn; an Error from the learner ends the session (LearnerLost or LearnerRefused).
        """
        while True:
            frames = self._receive(wait_s)
            try:
                if len(frames) != 1:
                    raise ProtocolError("malformed", f"message: {len(frames)} frames, expected one")
                reply = decode(frames[0])
            except ProtocolError as err:
                self._refuse(err.code, err.detail, err.seq)
                continue
            if isinstance(reply, expected | Goodbye):
                return reply
            if isinstance(reply, Error):
                raise self._refused_by_learner(reply)
            self._refuse("out_of_turn", f"expected {expected.__name__} or Goodbye, got "
                                        f"{_describe(reply)}", getattr(reply, "seq", -1))

    def _refused_by_learner(self, error: Error) -> Exception:
        words = f"{error.code}: {error.detail}"
        if error.code == "unknown_peer":
            return LearnerLost(f"learner at {self.options.endpoint} no longer knows us ({words})")
        return LearnerRefused(f"learner refused our message ({words})")

    def _refuse(self, code: str, detail: str, seq: int) -> None:
        """Answer a bad message from the learner with a typed Error, and count it."""
        self.stats[f"errors.{code}"] += 1
        self._send(Error(code=code, detail=detail[:MAX_STR_LEN], seq=seq))
        self._refusal = f"{code}: {detail}"

    def _farewell(self, goodbye: Goodbye) -> Farewell:
        return Farewell(goodbye.reason, after_refusal=self._refusal)

    # --- the socket ---------------------------------------------------------------------------

    def _send(self, message) -> None:
        payload = encode(message, self.version)
        self.socket.send(payload)
        self._log("out", payload)
        self._refusal = None

    def _receive(self, wait_s: float) -> list[bytes]:
        """The learner's next message (one frame, unless it misbehaves); LearnerLost if none
        comes in ``wait_s`` or the connection drops."""
        deadline = time.monotonic() + wait_s
        while (remaining := deadline - time.monotonic()) > 0:
            ready = dict(self._poller.poll(remaining * 1000))
            if self.socket in ready:
                frames = self.socket.recv_multipart()
                for frame in frames:
                    self._log("in", frame)
                return frames
            if self._monitor in ready:
                self._connection_event(recv_monitor_message(self._monitor)["event"])
        raise LearnerLost(f"no answer from {self.options.endpoint} in {wait_s:g} s")

    def _connection_event(self, event: int) -> None:
        """A connection closed after its handshake loses the learner; one refused in the
        handshake (CURVE keys, or none where the learner wants them) will not mend by itself,
        so it ends the run. libzmq does not always report why before it hangs up."""
        if event == zmq.EVENT_HANDSHAKE_SUCCEEDED:
            self._handshaken = True
            return
        endpoint = self.options.endpoint
        if event == zmq.EVENT_DISCONNECTED and self._handshaken:
            raise LearnerLost(f"learner at {endpoint} closed the connection")
        why = HANDSHAKE_FAILURES.get(event, "it hung up before the handshake completed")
        raise LearnerRefused(f"learner at {endpoint} refused the connection in the handshake "
                             f"({why}): check --server-key and --key, and that the learner "
                             "allows this simulator's public key")

    def _rejoin(self, rejoining: Rejoining) -> None:
        """Drop the socket (and with it any late answer), wait, and open a fresh one."""
        self._close_socket()
        delay = rejoining.next_delay_s()
        if delay is None:
            raise GaveUp(self._gave_up(rejoining))
        time.sleep(delay)
        self.socket, self._monitor = self._open_socket()

    def _gave_up(self, rejoining: Rejoining) -> str:
        if rejoining.budget_s <= 0:
            return f"{rejoining.why}; not rejoining (--rejoin 0)"
        waited = time.monotonic() - rejoining.started
        return (f"{rejoining.why}; gave up after {waited:.1f} s and "
                f"{_count(rejoining.attempts, 'attempt')} to rejoin (--rejoin {rejoining.budget_s:g})")

    def _open_socket(self) -> tuple[zmq.Socket, zmq.Socket]:
        """A fresh DEALER, and a monitor that tells at once when the learner's end closes or
        refuses the handshake."""
        dealer = self._context.socket(zmq.DEALER)
        dealer.setsockopt(zmq.LINGER, 0)
        dealer.setsockopt(zmq.MAXMSGSIZE, TRANSPORT_LIMIT_BYTES)
        if self.options.server_certificate or self.options.certificate:
            secure_client(dealer, self.options.server_certificate, self.options.certificate)
        monitor = dealer.get_monitor_socket(zmq.EVENT_DISCONNECTED | zmq.EVENT_HANDSHAKE_SUCCEEDED
                                            | zmq.EVENT_HANDSHAKE_FAILED_AUTH
                                            | zmq.EVENT_HANDSHAKE_FAILED_PROTOCOL)
        self._handshaken = False
        dealer.connect(self.options.endpoint)
        self._poller.register(dealer, zmq.POLLIN)
        self._poller.register(monitor, zmq.POLLIN)
        return dealer, monitor

    def _close_socket(self) -> None:
        if self.socket.closed:
            return
        for sock in (self.socket, self._monitor):
            self._poller.unregister(sock)
        self.socket.disable_monitor()
        self._monitor.close(linger=0)
        self.socket.close(linger=0)

    def _log(self, direction: str, payload: bytes) -> None:
        if self.log is not None:
            self.log.write(direction, b"learner", payload)


def default_name() -> str:
    """A name no other simulator has: the learner takes a Hello from a name it knows for that
    simulator restarted, and drops the old session."""
    return f"sim-{socket.gethostname()}-{os.getpid()}"


def _count(n: int, noun: str) -> str:
    return f"{n} {noun}" + ("" if n == 1 else "s")


def _describe(message) -> str:
    seq = getattr(message, "seq", None)
    return type(message).__name__ + (f" seq {seq}" if seq is not None else "")


def run_simulator(options: SimOptions) -> int:
    """Entry point of `tether sim`. Exit status 0 when the learner ended the run; 2 when it
    was lost past the rejoin budget, refused what we sent, or said Goodbye to our refusal."""
    try:
        client = SimClient(options)
    except CertificateError as err:
        print(f"sim {options.name}: {err}", file=sys.stderr, flush=True)
        return 2
    try:
        farewell = client.run()
    except (GaveUp, LearnerRefused, CertificateError) as err:
        print(f"sim {options.name}: {err}{client.summary()}", file=sys.stderr, flush=True)
        return 2
    finally:
        client.close()
    said = f"learner said goodbye ({farewell.reason})"
    if farewell.after_refusal is not None:
        print(f"sim {options.name}: {said} after we refused its message "
              f"({farewell.after_refusal}){client.summary()}", file=sys.stderr, flush=True)
        return 2
    print(f"sim {options.name}: {said}; protocol v{client.version}{client.summary()}", flush=True)
    return 0
