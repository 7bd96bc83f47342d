"""`tether conformance` checks a simulator against every rule of docs/protocol.md: tether's own
simulator passes every check; a simulator that breaks one rule fails, naming that rule (and the
rule it breaks only as a consequence, attributed to the first); a simulator that never comes,
falls silent, hangs up or speaks no common version fails the check it stopped at, without a
hang. Real processes over loopback sockets, the kit on a port the system picks."""

from __future__ import annotations

import json
import os
import re
import select
import subprocess
import sys
import time

import pytest

from learner.step_checks import RULES
from tests.conftest import ROOT, tether
from tests.fake_sim import SPOILS
from tether.conformance.report import CHECKS
from tether.conformance.script import SCRIPT

WAIT_S = 60.0
"""Longest a kit or simulator process may take (each takes seconds)."""
CHECK_NAMES = [check for check, _ in CHECKS]


@pytest.fixture
def processes():
    """Start child processes; whatever is still running at the end is killed."""
    started: list[subprocess.Popen] = []

    def start(*argv: str) -> subprocess.Popen:
        process = subprocess.Popen([sys.executable, *argv], cwd=ROOT, stdout=subprocess.PIPE,
                                   stderr=subprocess.PIPE, text=True,
                                   env={**os.environ, "PYTHONUNBUFFERED": "1"})
        started.append(process)
        return process

    yield start
    for process in started:
        if process.poll() is None:
            process.kill()
            process.communicate()


def _kit(start, tmp_path, timeout_s: float = 20.0) -> tuple[subprocess.Popen, str]:
    """A running `tether conformance` and the endpoint it printed."""
    kit = start("-m", "tether", "conformance", "--bind", "tcp://127.0.0.1:0",
                "--timeout", str(timeout_s), "--json", str(tmp_path / "report.json"))
    ready, _, _ = select.select([kit.stdout], [], [], WAIT_S)
    assert ready, "the kit printed no endpoint"
    line = kit.stdout.readline()
    found = re.search(r"tcp://127\.0\.0\.1:\d+", line)
    assert found, line
    return kit, found.group(0)


def _finish(kit: subprocess.Popen, tmp_path) -> tuple[int, list[str], dict]:
    """The kit's exit status, its report lines and its --json report."""
    out, err = kit.communicate(timeout=WAIT_S)
    return kit.returncode, out.splitlines(), json.loads((tmp_path / "report.json").read_text())


def _verdicts(report: dict) -> dict[str, str]:
    return {check["check"]: check["verdict"] for check in report["checks"]}


@pytest.mark.parametrize(("options", "version"), [
    ([], 3), (["--protocol", "2"], 2), (["--protocol", "1", "--envs", "3"], 1)],
    ids=["v3-1env", "v2-1env", "v1-3envs"])
def test_tethers_own_simulator_passes_every_check(processes, tmp_path, options, version):
    kit, endpoint = _kit(processes, tmp_path)
    sim = processes("-m", "tether", "sim", "--endpoint", endpoint, "--rejoin", "0", *options)
    status, lines, report = _finish(kit, tmp_path)
    sim_out, sim_err = sim.communicate(timeout=WAIT_S)
    assert sim.returncode == 0 and f"protocol v{version}" in sim_out, sim_err
    assert status == 0, "\n".join(lines)
    assert [check["check"] for check in report["checks"]] == CHECK_NAMES
    assert set(_verdicts(report).values()) == {"PASS"} and report["passed"]
    assert CHECK_NAMES[3:-1] == [rule for rule, _, _ in RULES]  # the learner's table, in order
    # one line per check after the header, then the summary
    assert [line.split()[:2] for line in lines[1:-1]] == [["PASS", check] for check in CHECK_NAMES]
    assert lines[-1].startswith("PASS: 20 of 20 checks passed")
    # the script ran to its end, and its failures happened (the seeds were chosen for that)
    assert report["episodes_run"] == len(SCRIPT) and report["failed_robots"] >= 2
    assert report["simulator"]["version"] == version


LIES = {
    "tick_backwards": {"tick_sequence": None},
    "proximity_of_1_5": {"proximity": None},
    "heading_in_degrees": {"angles": None},
    "first_with_reward": {"first_reward": None},
    "goal_moved": {"goal_fixed": None},
    # an IDLE Step mid-episode has no robots: robot_count breaks too, as a consequence
    "idle_mid_episode": {"status_transition": None, "robot_count": "status_transition"},
}
"""fake_sim's lie -> the rules the report fails, each with the rule it is attributed to."""


@pytest.mark.parametrize("lie", LIES)
def test_a_simulator_that_breaks_a_rule_fails_naming_it(processes, tmp_path, lie):
    kit, endpoint = _kit(processes, tmp_path)
    liar = processes("-m", "tests.lying_sim", endpoint, lie)
    status, lines, report = _finish(kit, tmp_path)
    assert liar.wait(timeout=WAIT_S) == 0, liar.stderr.read()
    assert status == 1, "\n".join(lines)
    failed = {check["check"]: check for check in report["checks"] if check["verdict"] == "FAIL"}
    assert {check: entry["first"]["refused_as"] for check, entry in failed.items()} == LIES[lie]
    assert {check for check, verdict in _verdicts(report).items() if verdict != "FAIL"} == \
        set(CHECK_NAMES) - set(LIES[lie])  # the rest pass: the liar went on after its refusal
    spoil = next(spoil for spoil in SPOILS if spoil.name == lie)
    first = failed[spoil.rule]["first"]
    assert first["detail"].startswith(f"{spoil.code}: ") and first["detail"].endswith(f"[{spoil.rule}]")
    assert [place["episode"] for place in first["places"]] == [2]  # the first of 2+ robots, no failures
    line = next(line for line in lines if line.startswith(f"FAIL  {spoil.rule} "))
    assert f"seq {first['seq']} (episode 2, env 0, tick " in line
    assert lines[-1].startswith("FAIL: ") and f"failed: {', '.join(LIES[lie])}" in lines[-1]


def test_no_simulator_within_the_timeout_is_a_clear_failure(processes, tmp_path):
    began = time.monotonic()
    kit, endpoint = _kit(processes, tmp_path, timeout_s=1.0)
    status, lines, report = _finish(kit, tmp_path)
    assert status == 1 and time.monotonic() - began < WAIT_S
    assert lines[1].split()[:2] == ["FAIL", "hello"]
    assert f"no simulator said Hello at {endpoint} within 1 s" in lines[1]
    assert f"tether sim --endpoint {endpoint}" in lines[1]
    assert _verdicts(report) == {"hello": "FAIL"} | {check: "SKIP" for check in CHECK_NAMES[1:]}


@pytest.mark.parametrize(("how", "check", "why"), [
    ("silent", "session", "no message from the simulator for 2 s (--timeout) after the Welcome"),
    ("hang_up", "session", "the simulator closed the connection after the Welcome"),
    ("future", "hello", "version: hello.versions: [7, 9] has none of the versions this learner "
                        "speaks (1, 2, 3)"),
])
def test_a_simulator_that_stops_fails_the_check_it_stopped_at(processes, tmp_path, how, check, why):
    kit, endpoint = _kit(processes, tmp_path, timeout_s=2.0)
    sim = processes("-m", "tests.lying_sim", endpoint, how)
    status, lines, report = _finish(kit, tmp_path)
    sim.kill()
    assert status == 1, "\n".join(lines)
    entry = next(entry for entry in report["checks"] if entry["check"] == check)
    assert entry["verdict"] == "FAIL" and entry["first"]["detail"] == why
    assert not any(verdict == "PASS" for name, verdict in _verdicts(report).items()
                   if name not in ("hello", check))  # no Step came: nothing else was checked


@pytest.mark.parametrize("argv", [["--bind", "nonsense"], [],
                                  ["--bind", "tcp://127.0.0.1:0", "--timeout", "-1"]])
def test_usage_errors_exit_2(argv):
    result = tether("conformance", *argv, check=False, timeout=WAIT_S)
    assert result.returncode == 2 and result.stderr.startswith("tether conformance: "), result.stderr


def test_the_docs_example_is_a_report_of_every_check_in_order():
    doc = (ROOT / "docs" / "conformance.md").read_text()
    start = doc.index("## Example reports")
    examples = doc[start:doc.index("\n## ", start)]
    example = re.findall(r"^(?:PASS|FAIL|SKIP)  (\w+)", examples, re.MULTILINE)
    assert example == CHECK_NAMES * 2  # a simulator that passes, and one that does not
    assert "tether conformance" in (ROOT / "README.md").read_text()
    assert "conformance.md" in (ROOT / "docs" / "protocol.md").read_text()
