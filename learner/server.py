"""The learner server: binds the endpoint, serves simulators, directs episodes, answers ticks.

One ROUTER socket serves any number of simulator processes. Each simulator speaks in strict
turns (protocol.messages), so the server answers every message it receives with exactly one
message, right away; work that need not delay the simulator (learning updates) runs after the
answer is sent, while the simulator steps its physics.
"""

from __future__ import annotations

import json
import time
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import zmq
from zmq.utils.monitor import recv_monitor_message

from learner.config import CurveSettings
from learner.controller import ActRequest, Controller
from learner.director import Director
from learner.metrics import Sinks
from learner.records import EpisodeRecord, EventWriter
from learner.step_checks import EnvTrack, ImplausibleStep, check_step, check_turn
from protocol.binary import BUILT_INS, carries
from protocol.codec import TRANSPORT_LIMIT_BYTES, ProtocolError, decode, encode
from protocol.log import MessageLogWriter
from protocol.messages import (
    PROTOCOL_VERSIONS,
    SPOKEN_VERSIONS,
    Act,
    EnvStatus,
    Error,
    Goodbye,
    Hello,
    Step,
    Welcome,
)
from protocol.scenarios import flat_values
from protocol.security import secure_server
from protocol.world import EpisodeSpec, WorldSettings

POLL_MS = 200
DONE = int(EnvStatus.DONE)
NAME_REUSE_AFTER_S = 0.5
"""A Hello may take over the name of a session silent this long (a process that died and was
started again: `tether run` waits 1 s first); a live simulator's name is refused, so that two
of one name cannot evict each other in turn."""


@dataclass
class Episode:
    """An episode running in one environment of one simulator."""

    index: int
    spec: EpisodeSpec
    started: float


@dataclass
class SimSession:
    """What the server knows about one connected simulator process."""

    name: str
    n_envs: int
    pid: int
    version: int = 1
    """The protocol version agreed in the Hello: how its Acts are written."""
    next_seq: int = 0
    last_seen: float = 0.0
    episodes: list[Episode | None] = field(default_factory=list)
    track: EnvTrack = field(default_factory=lambda: EnvTrack.of(0))
    """What its envs' Steps said so far, for the meaning checks (learner.step_checks)."""
    running: np.ndarray = field(default_factory=lambda: np.zeros(0, bool))
    """bool (E,): which envs have an episode (``episodes``, as an array for per-tick checks)."""
    returns: np.ndarray = field(default_factory=lambda: np.zeros(0))
    """float (E,): each running episode's return so far (the sum of its ticks' mean rewards)."""

    @classmethod
    def of(cls, **fields) -> SimSession:
        """A session with no episode running in any of its ``n_envs`` envs."""
        n_envs = fields["n_envs"]
        return cls(**fields, episodes=[None] * n_envs, track=EnvTrack.of(n_envs),
                   running=np.zeros(n_envs, bool), returns=np.zeros(n_envs))


class LearnerServer:
    """Serves simulators until the director's plan is complete."""

    def __init__(
        self,
        *,
        endpoints: tuple[str, ...],
        run_id: str,
        world: WorldSettings,
        director: Director,
        controller: Controller,
        records: Sinks,
        idle_timeout_s: float,
        expected_sims: int = 1,
        message_log: MessageLogWriter | None = None,
        curve: CurveSettings | None = None,
        stats: Counter[str] | None = None,
        events: EventWriter | None = None,
        on_episode_recorded: Callable[[], None] | None = None,
        batch_steps: bool = True,
    ) -> None:
        self.run_id = run_id
        self.world = world
        self.director = director
        self.controller = controller
        self.records = records
        self.idle_timeout_s = idle_timeout_s
        self.expected_sims = expected_sims
        self._joined: set[str] = set()
        self._dismissed: set[str] = set()
        """Simulators whose Hello came after the last episode: told Goodbye at once."""
        self.message_log = message_log
        self.sessions: dict[bytes, SimSession] = {}
        self.stats: Counter[str] = Counter() if stats is None else stats
        self.events = events
        self.on_episode_recorded = on_episode_recorded
        self.batch_steps = batch_steps
        self._waiting: list[tuple[bytes, SimSession, Step]] = []  # checked Steps, to answer
        self._context = zmq.Context.instance()
        self.socket = self._context.socket(zmq.ROUTER)
        self.socket.setsockopt(zmq.LINGER, 0)
        self.socket.setsockopt(zmq.ROUTER_MANDATORY, 1)
        self.socket.setsockopt(zmq.MAXMSGSIZE, TRANSPORT_LIMIT_BYTES)
        self._authenticator = None
        self._monitor = None
        if curve is not None and curve.enabled:
            self._authenticator = secure_server(
                self.socket, curve.server_certificate, curve.allowed_clients)
            self._monitor = self.socket.get_monitor_socket(
                zmq.EVENT_HANDSHAKE_FAILED_AUTH | zmq.EVENT_HANDSHAKE_FAILED_PROTOCOL)
        self.endpoint = _bind_first(self.socket, endpoints)

    def serve(self) -> None:
        """Answer simulators until every episode has finished and every simulator has left.

        A run resumed after its last episode (killed between its last resume point and its
        summary) has nobody to serve, but its simulators are still trying to rejoin: it waits
        up to ``idle_timeout_s`` for the expected ones, to tell each the run is complete,
        rather than leave them retrying into nothing and failing."""
        poller = zmq.Poller()
        poller.register(self.socket, zmq.POLLIN)
        if self._monitor is not None:
            poller.register(self._monitor, zmq.POLLIN)
        dismiss_until = time.monotonic() + self.idle_timeout_s if self.director.complete else None
        started = time.perf_counter()
        try:
            while not self._finished(dismiss_until):
                polled = time.perf_counter()
                ready = dict(poller.poll(POLL_MS))
                self.stats["waiting_s"] += time.perf_counter() - polled
                if self.socket in ready:
                    self._serve_waiting()
                if self._monitor in ready:
                    self._note_refused_client()
                self._drop_silent_sessions()
        finally:
            self.stats["serving_s"] += time.perf_counter() - started

    def _finished(self, dismiss_until: float | None) -> bool:
        if not self.director.complete or self.sessions:
            return False
        return (dismiss_until is None or len(self._dismissed) >= self.expected_sims
                or time.monotonic() > dismiss_until)

    def close(self) -> None:
        if self._monitor is not None:
            self.socket.disable_monitor()
            self._monitor.close(linger=0)
        self.socket.close(linger=0)
        if self._authenticator is not None:
            self._authenticator.stop()
        if self.message_log is not None:
            self.message_log.close()
        if self.events is not None:
            self.events.close()

    def write_stats(self, path: Path) -> None:
        """The counts, and two clocks: ``serving_s``, the wall time in serve(), and
        ``waiting_s``, the part of it spent waiting for a message. Their difference is the
        learner's own work; mostly waiting means the simulators set the pace."""
        stats = {key: round(value, 3) if isinstance(value, float) else value
                 for key, value in sorted(self.stats.items())}
        path.write_text(json.dumps(stats, indent=2) + "\n")

    # -- every message in gets one message out ---------------------------------------------

    def _serve_waiting(self) -> None:
        """Answer the messages waiting, up to one per simulator. The Steps among them are
        answered together, in one call to the controller: one forward pass for all the
        simulators (``batch_steps``; off, each message is answered on its own)."""
        for _ in range(max(1, len(self.sessions)) if self.batch_steps else 1):
            try:
                frames = self.socket.recv_multipart(zmq.NOBLOCK)
            except zmq.Again:
                break
            self._take(frames)
        self._answer_steps()

    def _take(self, frames: list[bytes]) -> None:
        """Check one message: a simulator's Step waits to be answered with the others; anything
        else is answered now, after the waiting Steps, so each peer's turns keep their order."""
        self.stats["messages_in"] += 1
        if any(frames[0] == waiting for waiting, _, _ in self._waiting):
            self._answer_steps()  # a second message from one peer: its first turn comes first
        if len(frames) != 2:
            # A DEALER sends one frame; the ROUTER puts the sender's identity before what it sent.
            self.stats["errors.malformed"] += 1
            self._send(frames[0], Error(code="malformed",
                                        detail=f"message: {len(frames) - 1} frames, expected one"))
            return
        identity, payload = frames
        self._log("in", identity, payload)
        try:
            message = decode(payload)
            session = self.sessions.get(identity)
            if isinstance(message, Step) and session is not None:
                session.last_seen = time.monotonic()
                self._waiting.append((identity, session, self._check_step(session, message)))
                return
            self._answer_steps()  # a Hello, Goodbye or Error may change the sessions
            reply = self._handle(identity, message)
        except ProtocolError as err:
            self.stats[f"errors.{err.code}"] += 1
            if isinstance(err, ImplausibleStep):
                self.stats[f"step_checks.{err.rule}"] += 1
            reply = err.to_message()
        self._send(identity, reply)

    def _answer_steps(self) -> None:
        if not self._waiting:
            return
        waiting, self._waiting = self._waiting, []
        # Act first: the controller stores the transitions that end in these Steps, so that an
        # episode's last transition is in memory before its end may trigger a checkpoint.
        requests = [ActRequest.of(session.name, step) for _, session, step in waiting]
        acted = False
        for (identity, session, _), request, actions in zip(
                waiting, requests, self.controller.actions(requests), strict=True):
            reply = self._conclude_step(identity, session, request, actions)
            self._send(identity, reply, session.version)
            acted = acted or isinstance(reply, Act)
        if acted:
            self.controller.after_reply()

    def _send(self, identity: bytes, message, version: int = 1) -> None:
        payload = encode(message, version)
        try:
            self.socket.send_multipart([identity, payload])
        except zmq.ZMQError:  # the peer is gone (ROUTER_MANDATORY); its session times out
            self.stats["send_failures"] += 1
            return
        self.stats["messages_out"] += 1
        self._log("out", identity, payload)

    def _log(self, direction: str, identity: bytes, payload: bytes) -> None:
        if self.message_log is not None:
            self.message_log.write(direction, identity, payload)

    def _handle(self, identity: bytes, message):
        now = time.monotonic()
        session = self.sessions.get(identity)
        if isinstance(message, Hello):
            version = agreed_version(message, self.director.plan.scenario)
            if session is not None:
                self._abort_session(identity, "said Hello again")
            self._take_over_name(message, now)
            self._joined.add(message.sim_name)
            self._event("joined", sim=message.sim_name, pid=message.pid, envs=message.n_envs)
            if self.director.complete:
                self._dismissed.add(message.sim_name)
                self._event("left", sim=message.sim_name, why="run complete")
                return Goodbye(reason="run complete")
            self.sessions[identity] = SimSession.of(
                name=message.sim_name,
                n_envs=message.n_envs,
                pid=message.pid,
                version=version,
                last_seen=now,
            )
            return Welcome(run_id=self.run_id, world=self.world, version=version)
        if session is None:
            raise ProtocolError("unknown_peer", f"{type(message).__name__} before Hello")
        session.last_seen = now
        if isinstance(message, Goodbye):
            self._abort_session(identity, f"left: {message.reason}")
            return Goodbye(reason="bye")
        if isinstance(message, Error):
            # The simulator refused our last Act: a learner bug. Release it; its episodes go
            # back to the director rather than run on from a state we got wrong.
            self.stats[f"refused_by_sim.{message.code}"] += 1
            self._abort_session(identity, f"refused our Act: {message.code}: {message.detail}")
            return Goodbye(reason=f"learner error: {message.code}")
        raise ProtocolError("out_of_turn", f"a simulator does not send {type(message).__name__}")

    def _take_over_name(self, hello: Hello, now: float) -> None:
        """End the session of a dead process whose name a new one takes; refuse a live one's."""
        for identity, known in list(self.sessions.items()):
            if known.name != hello.sim_name:
                continue
            if known.pid != hello.pid and now - known.last_seen < NAME_REUSE_AFTER_S:
                raise ProtocolError("bad_field", f"hello.sim_name: {hello.sim_name!r} is the name of "
                                    f"a live simulator (pid {known.pid}); give each its own --name")
            self._abort_session(identity, "replaced by a new process of the same name")

    def _check_step(self, session: SimSession, step: Step) -> Step:
        """Refuse a Step out of turn, of the wrong shape or saying what no world does, before
        anything acts on it; a refused Step leaves the session as it was (its seq is still due).
        Returns the Step to act on: the one sent, its angles in (-π, π]."""
        check_turn(step, session.next_seq, session.n_envs)
        checked = check_step(step, session.track, self.world)
        session.next_seq = step.seq + 1
        return checked

    def _conclude_step(self, identity: bytes, session: SimSession, request: ActRequest,
                       actions: np.ndarray):
        """Account the Step's rewards and endings, start new episodes: the answer to send."""
        step = request.step
        self._account(session, step)
        if len(self._joined) < self.expected_sims:
            # Hold the episodes until every expected simulator is in, so they share the work.
            return Act(seq=step.seq, actions=actions)
        resets = self._resets(session)
        if self.director.complete and (self.director.stopped or not any(session.episodes)):
            # Only when every episode has finished (or the run stopped early, dropping the
            # episodes in flight): until then an idle simulator stays, to take over the
            # episodes of one that fails.
            del self.sessions[identity]
            self.controller.forget(session.name)
            self._event("left", sim=session.name, why="run complete")
            return Goodbye(reason="run complete")
        return Act(seq=step.seq, actions=actions, resets=tuple(resets))

    def _account(self, session: SimSession, step: Step) -> None:
        """Add the tick's mean rewards to each episode and record the episodes that ended.

        The rows are those of the running envs, in env order, each with its episode's robots
        (step_checks' status_transition and robot_count): the mean over each env's rows is its
        episode's. A FIRST's rewards are 0 (first_reward), so the sum is that of the Steps
        after it.
        """
        if self.director.stopped or not session.running.any():
            return
        session.returns[session.running] += per_env_means(step.reward, step.robots[session.running])
        for env in (step.status == DONE).nonzero()[0].tolist():
            if self.director.stopped:  # an episode's end stopped the run: the others are dropped
                return
            self._finish(session, env, session.episodes[env], step)

    def _finish(self, session: SimSession, env: int, episode: Episode, step: Step) -> None:
        spec = episode.spec
        record = EpisodeRecord(
            episode=episode.index,
            seed=spec.seed,
            scenario=spec.scenario,
            robots=spec.robots,
            **flat_values(spec.params),
            failure_max_fraction=spec.failure_max_fraction,
            sim=session.name,
            env=env,
            ticks=int(step.tick[env]),
            success=bool(step.success[env]),
            return_mean=float(session.returns[env]),
            wall_s=time.monotonic() - episode.started,
        )
        self.records.write(record, self.controller.episode_finished(record))
        self.director.episode_finished(episode.index, record.success)
        self._set_episode(session, env, None)
        self.stats["episodes_finished"] += 1
        if self.on_episode_recorded is not None:
            began = time.monotonic()
            self.on_episode_recorded()
            # The hook's time (a checkpoint, a validation) was the learner's, while the
            # simulators waited for it: it does not count as their silence.
            for waiting in self.sessions.values():
                waiting.last_seen += time.monotonic() - began

    def _resets(self, session: SimSession) -> list[EpisodeSpec]:
        """Start the director's next episodes in this simulator's free environments."""
        resets = []
        for env in (~session.running).nonzero()[0].tolist():
            handed = self.director.next_episode(env)
            if handed is None:
                break
            index, spec = handed
            self._set_episode(session, env, Episode(index=index, spec=spec, started=time.monotonic()))
            session.track.started(spec)
            resets.append(spec)
        return resets

    @staticmethod
    def _set_episode(session: SimSession, env: int, episode: Episode | None) -> None:
        """Start or end the episode of ``env``, keeping the session's per-env arrays in step."""
        session.episodes[env] = episode
        session.running[env] = episode is not None
        session.returns[env] = 0.0

    def _note_refused_client(self) -> None:
        event = recv_monitor_message(self._monitor)
        self.stats["auth_refused"] += 1
        print(f"learner: refused a simulator that failed the CURVE handshake "
              f"(endpoint {event['endpoint'].decode(errors='replace')})", flush=True)

    # -- simulators that leave or fall silent ---------------------------------------------

    def _abort_session(self, identity: bytes, why: str) -> None:
        session = self.sessions.pop(identity)
        for env, episode in enumerate(session.episodes):
            if episode is not None:
                self.director.episode_aborted(episode.index)
                self.stats["episodes_aborted"] += 1
                self._event("episode_aborted", sim=session.name, env=env, episode=episode.index,
                            seed=episode.spec.seed, why=why)
        self.controller.forget(session.name)  # its half-written transitions are never stored
        self.stats["sessions_ended"] += 1
        self._event("left", sim=session.name, why=why)
        print(f"learner: simulator {session.name} {why}", flush=True)

    def _event(self, event: str, **details) -> None:
        if self.events is not None:
            self.events.write(event, **details)

    def _drop_silent_sessions(self) -> None:
        deadline = time.monotonic() - self.idle_timeout_s
        for identity in [i for i, s in self.sessions.items() if s.last_seen < deadline]:
            self._abort_session(identity, f"silent for {self.idle_timeout_s:.0f} s, dropped")


def per_env_means(values: np.ndarray, robots: np.ndarray) -> np.ndarray:
    """The mean of each env's rows of ``values``, the envs' rows one after another, ``robots``
    rows each: as each env's own slice's mean, bit for bit, also where team sizes differ
    (``episodes.robots_cycle``): one row-wise mean per team size."""
    if (robots == robots[0]).all():  # one team size, as in every run without a cycle: per tick
        return values.reshape(-1, robots[0]).mean(axis=1)
    means = np.empty(len(robots))
    starts = np.cumsum(robots) - robots
    for size in np.unique(robots):
        envs = np.flatnonzero(robots == size)
        means[envs] = values[starts[envs, None] + np.arange(size)].mean(axis=1)
    return means


def agreed_version(hello: Hello, scenario: str = "open") -> int:
    """The highest protocol version both sides speak that can start the run's ``scenario`` (a
    version-1 simulator announces none: it is served version 1). ``version`` when they share
    none, or when only version 2 is shared and the scenario is a plug-in, which version 2 cannot
    name: the simulator is refused at the handshake rather than handed an Act it cannot read.
    Public for `tether conformance`, which negotiates as the learner does."""
    common = set(hello.versions) & set(PROTOCOL_VERSIONS)
    if not common:
        raise ProtocolError("version", f"hello.versions: {list(hello.versions)} has none of the "
                            f"versions this learner speaks ({SPOKEN_VERSIONS})")
    fit = [v for v in common if carries(v, scenario)]
    if not fit:
        raise ProtocolError("version", f"hello.versions: {list(hello.versions)}: this run's scenario "
                            f"{scenario!r} is a plug-in, which needs protocol version 3 (or 1); "
                            f"version 2 carries only {', '.join(BUILT_INS)}")
    return max(fit)


def _bind_first(socket: zmq.Socket, endpoints: tuple[str, ...]) -> str:
    """Bind the first endpoint that is free (a resumed run tries its old port first); returns
    the endpoint bound, with the port the system picked for port 0."""
    for endpoint in endpoints[:-1]:
        try:
            socket.bind(endpoint)
        except zmq.ZMQError:
            continue
        return socket.getsockopt_string(zmq.LAST_ENDPOINT)
    socket.bind(endpoints[-1])
    return socket.getsockopt_string(zmq.LAST_ENDPOINT)
