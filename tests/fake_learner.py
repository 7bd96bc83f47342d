"""A learner the test drives by hand (a bare ROUTER), and a real simulator process served by it."""

from __future__ import annotations

import subprocess
import sys
import time

import zmq

from protocol.codec import decode, encode
from protocol.messages import Hello, Message, Step, Welcome
from protocol.world import WorldSettings
from tests.conftest import ROOT

WAIT_MS = 20_000
"""A simulator that stays silent this long has hung: fail rather than wait."""


class FakeLearner:
    """One ROUTER on a random loopback port and a `tether sim` connected to it."""

    def __init__(self, *sim_args: str) -> None:
        self.context = zmq.Context.instance()
        self.router = self._router()
        self.port = self.router.bind_to_random_port("tcp://127.0.0.1")
        self.identity = b""
        self.sim = subprocess.Popen(
            [sys.executable, "-m", "tether", "sim", "--endpoint", f"tcp://127.0.0.1:{self.port}",
             "--reply-timeout", "10", *sim_args],
            cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)

    def receive(self) -> Message:
        """The simulator's next message (it only ever sends valid ones); remembers its identity."""
        assert self.router.poll(WAIT_MS), "the simulator sent nothing"
        self.identity, payload = self.router.recv_multipart()
        return decode(payload)

    def send(self, message: Message | bytes) -> None:
        """A message, or any bytes, to the simulator that spoke last."""
        payload = message if isinstance(message, bytes) else encode(message)
        self.router.send_multipart([self.identity, payload])

    def ask(self, message: Message | bytes) -> Message:
        self.send(message)
        return self.receive()

    def handshake(self, world: WorldSettings | None = None) -> Step:
        """Take the Hello, answer Welcome; returns the first Step (seq 0, every env idle)."""
        hello = self.receive()
        assert isinstance(hello, Hello), hello
        step = self.ask(Welcome(run_id="fake", world=world or WorldSettings()))
        assert isinstance(step, Step) and step.seq == 0 and not step.status.any()
        return step

    def restart(self) -> None:
        """Close the ROUTER, as a crashed learner would, and bind a new one on the same port."""
        self.router.close(linger=0)
        self.router = self._router()
        deadline = time.monotonic() + 5
        while True:  # libzmq releases the port from its I/O thread, a moment after close()
            try:
                self.router.bind(f"tcp://127.0.0.1:{self.port}")
                return
            except zmq.ZMQError:
                if time.monotonic() > deadline:
                    raise
                time.sleep(0.01)

    def finish(self, timeout: float = 20.0) -> tuple[int, str, str]:
        """The simulator's exit status, stdout and stderr once it exits."""
        out, err = self.sim.communicate(timeout=timeout)
        return self.sim.returncode, out, err

    def close(self) -> None:
        self.router.close(linger=0)
        if self.sim.poll() is None:
            self.sim.kill()
            self.sim.communicate()

    def _router(self) -> zmq.Socket:
        router = self.context.socket(zmq.ROUTER)
        router.setsockopt(zmq.LINGER, 0)
        router.setsockopt(zmq.ROUTER_MANDATORY, 1)
        return router
