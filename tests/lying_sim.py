"""A simulator that fails `tether conformance` in one known way:
``python -m tests.lying_sim ENDPOINT HOW``.

HOW is the name of one of tests/fake_sim.py's lies (``SPOILS``): the simulator runs the real
worlds (one env), speaks protocol version 1 as fake_sim does, and tells that lie once, in the
first episode with two robots or more and no failures (fake_sim's lies are written for such an
episode), at the lie's tick; the Error it gets back, it answers with the true Step under the
same seq, and goes on to the Goodbye. Or HOW is a way to fail the session itself: ``future``
offers only protocol versions 7 and 9; ``silent`` falls silent after the Welcome; ``hang_up``
closes its socket after the Welcome. It exits 0 when the kit answered as expected.
"""

from __future__ import annotations

import os
import sys

import zmq

from protocol.codec import decode, encode
from protocol.messages import Act, EnvStatus, Error, Goodbye, Hello, Step, Welcome
from sim_server.vec_env import VecEnv
from tests.fake_sim import SPOILS

WAIT_MS = 20_000
"""A kit silent this long has hung: exit rather than wait."""
LIES = {spoil.name: spoil for spoil in SPOILS}


def _ask(socket: zmq.Socket, message) -> object:
    socket.send(encode(message))
    if not socket.poll(WAIT_MS):
        raise SystemExit("lying_sim: the kit did not answer")
    return decode(socket.recv())


def _lie_due(step: Step, lying_in: bool, tick: int) -> bool:
    return lying_in and step.status[0] != EnvStatus.IDLE and step.tick[0] == tick


def main(endpoint: str, how: str) -> int:
    socket = zmq.Context.instance().socket(zmq.DEALER)
    socket.setsockopt(zmq.LINGER, 0)
    socket.connect(endpoint)
    versions = (7, 9) if how == "future" else (1,)
    welcome = _ask(socket, Hello(sim_name=f"lying-sim-{how}", n_envs=1, pid=os.getpid(), versions=versions))
    if how == "future":
        return 0 if isinstance(welcome, Error) and welcome.code == "version" else 1
    if not isinstance(welcome, Welcome):
        raise SystemExit(f"lying_sim: expected a Welcome, got {welcome}")
    if how == "silent":
        socket.poll(WAIT_MS)  # until the kit gives up on us and the test ends us
        return 0
    if how == "hang_up":
        socket.close(linger=0)
        return 0
    lie, lied, lying_in = LIES[how], False, False
    envs = VecEnv(1, welcome.world)
    step = envs.initial()
    while True:
        if not lied and _lie_due(step, lying_in, lie.tick):
            refusal = _ask(socket, lie.spoil(step))
            if not isinstance(refusal, Error):
                raise SystemExit(f"lying_sim: the kit took the lie {how}: {refusal}")
            lied = True
        reply = _ask(socket, step)
        if isinstance(reply, Goodbye):
            return 0 if lied else 1
        if not isinstance(reply, Act):
            raise SystemExit(f"lying_sim: the kit refused a true Step: {reply}")
        for spec in reply.resets:
            lying_in = not lied and spec.robots >= 2 and spec.failure_max_fraction == 0.0
        step = envs.apply(reply)


if __name__ == "__main__":
    sys.exit(main(*sys.argv[1:]))
