"""`tether conformance --bind ENDPOINT`: serve one simulator the scripted session, print the
report, exit 0 only if every check passed (1 otherwise)."""

from __future__ import annotations

import json
from pathlib import Path

from learner.atomic import write_text_atomically
from tether.conformance.session import ConformanceSession


def conformance_command(bind: str, timeout_s: float, json_path: Path | None) -> int:
    session = ConformanceSession(bind, timeout_s)
    try:
        print(f"tether conformance: waiting {timeout_s:g} s for one simulator at {session.endpoint}",
              flush=True)
        report = session.run()
    finally:
        session.close()
    print("\n".join(report.lines()), flush=True)
    if json_path is not None:
        write_text_atomically(json_path, json.dumps(report.as_dict(), indent=2, ensure_ascii=False) + "\n")
    return 0 if report.passed else 1
