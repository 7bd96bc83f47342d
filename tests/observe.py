"""Waiting for what a running learner has observably done, with a deadline — never a fixed
sleep that guesses how fast a loaded machine is."""

from __future__ import annotations

import subprocess
import time
from pathlib import Path
from typing import Any

import msgpack

from learner.records import read_events
from protocol.codec import ProtocolError, decode
from protocol.log import MAGIC
from protocol.messages import Act, EnvStatus, Hello, Step
from protocol.world import EpisodeSpec


def _alive(processes: tuple[subprocess.Popen, ...], what: str) -> None:
    for process in processes:
        if process.poll() is not None:
            raise AssertionError(f"{process.args!r} exited {process.returncode} before {what}")


def wait_for_event(run_dir: Path, event: str, *processes: subprocess.Popen, timeout: float = 60.0,
                   **details: Any) -> dict[str, Any]:
    """The first line of ``RUN_DIR/events.jsonl`` of kind ``event`` whose fields include
    ``details``; fails at the deadline or when one of ``processes`` exits first."""
    deadline = time.monotonic() + timeout
    while True:
        for line in read_events(run_dir):
            if line["event"] == event and all(line.get(k) == v for k, v in details.items()):
                return line
        _alive(processes, f"event {event} {details}")
        if time.monotonic() > deadline:
            raise AssertionError(f"no {event} {details} in {run_dir}/events.jsonl in {timeout} s")
        time.sleep(0.02)


def wait_for_path(path: Path, *processes: subprocess.Popen, timeout: float = 60.0) -> None:
    """Return once ``path`` exists (the learner writes its files whole, by rename)."""
    deadline = time.monotonic() + timeout
    while not path.exists():
        _alive(processes, f"{path} was written")
        if time.monotonic() > deadline:
            raise AssertionError(f"{path} not written in {timeout} s")
        time.sleep(0.02)


class LiveMessageLog:
    """Follows a learner's message log (protocol.log) while the learner writes it: each
    ``records()`` call returns the whole records flushed since the last one."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self._file = None
        self._unpacker = msgpack.Unpacker(raw=False)
        self._header_read = False

    def records(self) -> list[tuple[str, bytes, object]]:
        """(direction, peer, decoded message) of each new record; frames the learner refused
        to decode are skipped."""
        if self._file is None:
            if not self.path.exists() or self.path.stat().st_size < len(MAGIC):
                return []
            self._file = self.path.open("rb")
            assert self._file.read(len(MAGIC)) == MAGIC, f"{self.path} is not a message log"
        self._unpacker.feed(self._file.read())
        out = []
        for obj in self._unpacker:  # stops before a record still cut short
            if not self._header_read:
                self._header_read = True
                continue
            direction, peer, _, data = obj
            try:
                out.append((direction, peer, decode(data)))
            except ProtocolError:
                continue
        return out

    def close(self) -> None:
        if self._file is not None:
            self._file.close()


def wait_until_mid_episode(run_dir: Path, sim_name: str, *processes: subprocess.Popen,
                           timeout: float = 120.0) -> EpisodeSpec:
    """Return once the learner's message log shows simulator ``sim_name`` past the first tick
    of an episode: the learner sent it the episode's reset, and it answered with a Step in
    which that environment is RUNNING. The episode's spec is returned."""
    log = LiveMessageLog(run_dir / "messages.tlog")
    identity = None
    started: dict[int, EpisodeSpec] = {}  # env -> the episode the learner started there
    deadline = time.monotonic() + timeout
    try:
        while True:
            for direction, peer, message in log.records():
                if isinstance(message, Hello) and message.sim_name == sim_name:
                    identity, started = peer, {}
                elif peer != identity:
                    continue
                elif isinstance(message, Act):
                    started.update((spec.env, spec) for spec in message.resets)
                elif isinstance(message, Step) and direction == "in":
                    for env, spec in started.items():
                        if message.status[env] == EnvStatus.RUNNING:
                            return spec
            _alive(processes, f"{sim_name} was mid-episode")
            if time.monotonic() > deadline:
                raise AssertionError(f"{sim_name} not seen mid-episode in {timeout} s")
            time.sleep(0.02)
    finally:
        log.close()
