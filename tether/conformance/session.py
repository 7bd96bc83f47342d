"""One scripted session with the simulator under test, the kit playing the learner's side.

A driver of its own on protocol/, rather than a LearnerServer with a scripted director and a
recording checker: the server accounts each episode's return by its plan's one team size, and
its director hands out the plan's episodes, all alike, where the script changes scenario, team
and failures from one episode to the next; it answers the first rule a Step breaks, where the
kit reports them all; it serves any number of simulators for as long as a run lasts, where the
kit serves one, gives up on silence after ``timeout_s`` and stops as soon as the simulator hangs
up. What decides is the learner's own, imported, not copied: the turn and rule checks and the
episode track (learner.step_checks), the version negotiation (learner.server.agreed_version),
the codec, and the actions (the baseline controller through learner.controller). So the kit
answers every message as the learner would: the same Welcome, the same Error for a refused
Step, the same Goodbye at the end.
"""

from __future__ import annotations

import time

import numpy as np
import zmq
from zmq.utils.monitor import recv_monitor_message

from learner.controller import ActRequest, PolicyController
from learner.policies import BaselinePolicy
from learner.server import agreed_version
from learner.step_checks import RULES, EnvTrack, check_every_rule, check_turn
from protocol.codec import TRANSPORT_LIMIT_BYTES, ProtocolError, decode, encode, frame_version
from protocol.messages import Act, EnvStatus, Error, Goodbye, Hello, Step, Welcome
from protocol.world import EpisodeSpec
from tether.conformance.report import Offence, Place, Report
from tether.conformance.script import ACTION_MAX_CM_S, SCRIPT, WORLD

RUN_ID = "conformance"
"""The Welcome's run_id."""
MAX_REFUSALS = 100
"""Refused messages after which the session stops: a simulator that sends a refused Step again
and again would otherwise be answered for ever."""
_RULES = tuple(rule for rule, _, _ in RULES)


class BindError(ValueError):
    """The endpoint cannot be bound (taken, or not a ZeroMQ endpoint)."""


class SessionOver(Exception):
    """The session ended before the script's end; ``check`` is the check it fails."""

    def __init__(self, check: str, why: str) -> None:
        super().__init__(why)
        self.check = check


class ConformanceSession:
    """A ROUTER bound to one endpoint, serving the first simulator that says Hello."""

    def __init__(self, bind: str, timeout_s: float) -> None:
        self.timeout_s = timeout_s
        self.socket = zmq.Context.instance().socket(zmq.ROUTER)
        self.socket.setsockopt(zmq.LINGER, 0)
        self.socket.setsockopt(zmq.MAXMSGSIZE, TRANSPORT_LIMIT_BYTES)
        try:
            self.socket.bind(bind)
        except zmq.ZMQError as err:
            self.socket.close(linger=0)
            raise BindError(f"--bind {bind}: {err}") from None
        self.endpoint = self.socket.getsockopt_string(zmq.LAST_ENDPOINT)
        # The simulator hanging up ends its session at once, not after the timeout.
        self.monitor = self.socket.get_monitor_socket(zmq.EVENT_DISCONNECTED)
        self.poller = zmq.Poller()
        self.poller.register(self.socket, zmq.POLLIN)
        self.poller.register(self.monitor, zmq.POLLIN)
        self.report = Report(self.endpoint, len(SCRIPT))
        self.controller = PolicyController(BaselinePolicy(ACTION_MAX_CM_S))
        self._heard = False
        self._last_answer = "nothing yet"
        self._refusals = 0

    def run(self) -> Report:
        """Play the script with the first simulator that says Hello; the report of every check."""
        try:
            identity, hello = self._handshake()
            self._serve(identity, hello)
        except SessionOver as over:
            self.report.offend(over.check, Offence(str(over)))
        return self.report

    def close(self) -> None:
        self.socket.disable_monitor()
        self.monitor.close(linger=0)
        self.socket.close(linger=0)

    # -- the handshake ---------------------------------------------------------------------

    def _handshake(self) -> tuple[bytes, Hello]:
        """Answer messages as the learner does until one is a Hello it takes; then Welcome it."""
        while True:
            identity, frames = self._receive("hello")
            self.report.reach("hello")
            try:
                hello = _decode(frames)
                if not isinstance(hello, Hello):
                    raise ProtocolError("unknown_peer", f"{type(hello).__name__} before Hello")
                version = agreed_version(hello)
            except ProtocolError as err:
                self._refuse("hello", identity, err)
                continue
            self.report.simulator, self.report.version = hello, version
            self._send(identity, Welcome(run_id=RUN_ID, world=WORLD, version=version), "the Welcome")
            return identity, hello

    # -- the episodes ----------------------------------------------------------------------

    def _serve(self, sim: bytes, hello: Hello) -> None:
        """Check and answer the simulator's messages until the script's last episode is DONE."""
        self._track = EnvTrack.of(hello.n_envs)
        self._episodes: list[int | None] = [None] * hello.n_envs  # the script's episode of each env
        self._handed = self._next_seq = 0
        while True:
            identity, frames = self._receive("session")
            if identity != sim:
                self._send(identity, Goodbye(reason="tether conformance checks one simulator at a time"))
                continue
            self.report.reach("frames", "turns")
            try:
                message = _decode(frames)
            except ProtocolError as err:
                self._refuse("frames", identity, err)
                continue
            if not isinstance(message, Step):
                self._not_a_step(sim, message, len(SCRIPT) - self.report.episodes)
            elif self._take_step(sim, hello, message, frame_version(frames[0])):
                return

    def _take_step(self, sim: bytes, hello: Hello, step: Step, sent_in: int) -> bool:
        """Check a Step and answer it as the learner would; True once the Goodbye is sent."""
        version = self.report.version
        places = tuple(Place(env, episode, int(step.tick[env]))
                       for env, episode in enumerate(self._episodes) if episode is not None)
        if sent_in != version:  # the learner reads every version, so it refuses nothing
            self.report.offend("turns", Offence(
                f"a version-{sent_in} Step in a version-{version} session: both sides write the "
                f"version agreed in the handshake", step.seq, places))
        try:
            check_turn(step, self._next_seq, hello.n_envs)
        except ProtocolError as err:
            self._refuse("turns", sim, err, places)
            return False
        self.report.reach(*_RULES)
        self.report.steps += 1
        checked, broken = check_every_rule(step, self._track, WORLD)
        if broken:
            for refusal in broken:
                first = None if refusal is broken[0] else broken[0].rule
                self.report.offend(refusal.rule, Offence(
                    f"{refusal.code}: {refusal.detail}", step.seq, places, refused_as=first))
            self._answer_refused(sim, broken[0])
            return False
        self._next_seq += 1
        request = ActRequest.of(hello.sim_name, checked)
        self._note_endings(checked, request)
        resets = self._resets(checked)
        if self._handed == len(SCRIPT) and all(episode is None for episode in self._episodes):
            self._send(sim, Goodbye(reason="run complete"), "the Goodbye")
            self.report.reach("session")
            return True
        actions = self.controller.actions([request])[0]
        self._send(sim, Act(seq=step.seq, actions=actions, resets=resets),
                   f"the Act answering seq {step.seq}", version)
        return False

    def _resets(self, step: Step) -> tuple[EpisodeSpec, ...]:
        """Hand the script's next episodes to the envs without one, as the script allows."""
        resets = []
        for env in [env for env, episode in enumerate(self._episodes) if episode is None]:
            if self._handed == len(SCRIPT):
                break
            if SCRIPT[self._handed].after_idle and step.status[env] != EnvStatus.IDLE:
                continue
            spec = SCRIPT[self._handed].in_env(env)
            self._track.started(spec)
            self._episodes[env], self._handed = self._handed, self._handed + 1
            resets.append(spec)
        return tuple(resets)

    def _note_endings(self, step: Step, request: ActRequest) -> None:
        """Count the episodes this Step ends, their dead robots and successes; free their envs."""
        for env in np.flatnonzero(step.status == EnvStatus.DONE).tolist():
            self._episodes[env] = None
            self.report.episodes += 1
            self.report.failed_robots += int((~step.alive[request.starts[env]:request.starts[env + 1]]).sum())
            self.report.successes += bool(step.success[env])

    def _not_a_step(self, sim: bytes, message, left: int) -> None:
        """A Goodbye or Error ends the session, as at the learner; a Hello ends it too (the
        learner would start another); a Welcome or Act is out of turn."""
        if isinstance(message, Goodbye):
            self._send(sim, Goodbye(reason="bye"))
            raise SessionOver("session", f"the simulator said Goodbye ({message.reason!r}) after "
                              f"{self._last_answer}, with {left} episodes of the script not run")
        if isinstance(message, Error):
            self._send(sim, Goodbye(reason=f"learner error: {message.code}"))
            raise SessionOver("session", f"the simulator refused {self._last_answer}: "
                              f"{message.code}: {message.detail}")
        if isinstance(message, Hello):
            self._send(sim, Goodbye(reason="tether conformance checks one session"))
            raise SessionOver("session", f"the simulator said Hello again after {self._last_answer}")
        self._refuse("turns", sim, ProtocolError(
            "out_of_turn", f"a simulator does not send {type(message).__name__}"))

    def _answer_refused(self, identity: bytes, refusal: ProtocolError) -> None:
        self._refusals += 1
        refused = f"seq {refusal.seq}" if refusal.seq >= 0 else "its message"
        self._send(identity, refusal.to_message(), f"the Error refusing {refused}")
        if self._refusals >= MAX_REFUSALS:
            raise SessionOver("session", f"{MAX_REFUSALS} messages refused: the kit stops")

    def _refuse(self, check: str, identity: bytes, err: ProtocolError,
                places: tuple[Place, ...] = ()) -> None:
        """Answer a message with the Error the learner would send, and count it against ``check``."""
        seq = err.seq if err.seq >= 0 else None
        self.report.offend(check, Offence(f"{err.code}: {err.detail}", seq, places))
        self._answer_refused(identity, err)

    # -- the socket ------------------------------------------------------------------------

    def _receive(self, check: str) -> tuple[bytes, list[bytes]]:
        """The next message (the sender's identity, the frames it sent); SessionOver, failing
        ``check``, when none comes within the timeout or the simulator hangs up."""
        deadline = time.monotonic() + self.timeout_s
        while (left := deadline - time.monotonic()) > 0:
            ready = dict(self.poller.poll(left * 1000))
            if self.socket in ready:
                frames = self.socket.recv_multipart()
                self._heard = True
                return frames[0], frames[1:]
            if self.monitor in ready:
                recv_monitor_message(self.monitor)
                if self._heard:
                    raise SessionOver(check, f"the simulator closed the connection after {self._last_answer}")
        if not self._heard:
            raise SessionOver(check, f"no simulator said Hello at {self.endpoint} within "
                              f"{self.timeout_s:g} s (--timeout): start one pointed at it, e.g. "
                              f"`tether sim --endpoint {self.endpoint}`")
        raise SessionOver(check, f"no message from the simulator for {self.timeout_s:g} s "
                          f"(--timeout) after {self._last_answer}")

    def _send(self, identity: bytes, message, what: str | None = None, version: int = 1) -> None:
        self.socket.send_multipart([identity, encode(message, version)])
        if what is not None:
            self._last_answer = what


def _decode(frames: list[bytes]):
    """The message a DEALER sent (one frame), as the learner reads it."""
    if len(frames) != 1:
        raise ProtocolError("malformed", f"message: {len(frames)} frames, expected one")
    return decode(frames[0])
