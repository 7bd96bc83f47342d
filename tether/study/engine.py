"""`tether study`: the study's units of work placed on Ray, locally or on a cluster.

Each unit (tether.study.units) is a Ray task that reserves the CPUs its processes use — the
learner and the simulators of the cell's config — and runs the unit as a child process in a
session of its own, so that a cancelled task stops the whole process group and a killed one
takes it along (tether.lifetime). Without ``address`` a local Ray is started; with one the
driver joins that cluster: the same code path either way. The driver only decides what runs
next, retries what failed, shows progress and gathers results; every result is a file the unit
wrote into the study directory, so killing the driver loses nothing finished.
"""

from __future__ import annotations

import os
import subprocess
import sys
import time
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from protocol.scenarios import PLUGINS_ENV
from tether.lifetime import ending_with_this_process, stop_process_group
from tether.study.estimate import estimate_s, measured_scale, unit_cpus
from tether.study.results import (
    FAILED_FILE,
    cell_dir,
    failure,
    gather,
    held_out,
    point_done,
    read_events,
    restore,
    tested,
    trained,
    write_event,
    write_json,
    write_results,
)
from tether.study.retrain import prepare_retraining
from tether.study.spec import Cell, Study, TestPoint, cells, check_cell_configs, matching
from tether.study.store import prepare

STUDY_ENV = "TETHER_STUDY"
"""Set, to the study directory, in every process a study starts: how to find them all."""
PROGRESS_EVERY_S = 60.0
STOP_WAIT_S = 15.0
LOST_NODE_RETRIES = 3
"""How many times Ray runs a unit again whose node or worker died under it (a system failure,
not the unit's: it does not count against the study's ``retries``)."""


@dataclass(frozen=True)
class Unit:
    """One piece of work: train a cell, test it at one point, record a tested point's first
    episodes alone, or play the model at a point on the held-out stream (tether.study.units)."""

    cell: Cell
    point: TestPoint | None = None
    attempt: int = 0
    work: str = "test"
    """At a point: ``test``, ``record`` or ``holdout``."""

    @property
    def kind(self) -> str:
        return "train" if self.point is None else self.work

    @property
    def label(self) -> str:
        where = "" if self.point is None else f" at {self.point.name}"
        return f"{self.kind} {self.cell.name}{where}"

    @property
    def args(self) -> list[str]:
        return [self.kind, self.cell.name, *([] if self.point is None else [self.point.name])]

    @property
    def event_name(self) -> str:
        """How events.jsonl names the unit."""
        return " ".join(self.args)

    @property
    def log_name(self) -> str:
        return "train.log" if self.point is None else f"{self.kind}-{self.point.name}.log"


def run_study(study_path: Path, out: Path, only: list[str] | None = None,
              address: str | None = None, retrain: list[str] | None = None) -> int:
    """Run every unit of the study that ``out`` does not hold yet, after retiring the cells
    ``retrain`` names (tether.study.retrain); 0 when all succeeded."""
    out = out.resolve()
    study = prepare(out, study_path) if not retrain else prepare_retraining(out, study_path, retrain)
    found = matching(cells(study), only)
    check_cell_configs(out, found)
    restored = restore(out, study, found)
    if restored:
        print(f"study: {restored} finished units read back from {out / 'results.json'}", flush=True)
    os.environ[STUDY_ENV] = str(out)
    import ray

    plugins = {PLUGINS_ENV: os.environ[PLUGINS_ENV]} if PLUGINS_ENV in os.environ else {}
    ray.init(address=address or "local", include_dashboard=False, log_to_driver=False,
             runtime_env={"env_vars": {STUDY_ENV: str(out), **plugins}})  # a cluster's nodes too
    try:
        return _Driver(out, study, found, ray).run()
    finally:
        ray.shutdown()


def reserved_cpus(out: Path, unit: Unit) -> int:
    """The CPUs a unit's task reserves (tether.study.estimate.unit_cpus)."""
    return unit_cpus(out, unit.cell, unit.point)


def run_unit(out: str, unit_args: list[str], log: str) -> dict[str, Any]:
    """The Ray task: run one unit as a child process group, logging to ``log``; its
    ``started`` event names the Ray node it runs on."""
    import ray

    write_event(Path(out), "started", unit=" ".join(unit_args), node=ray.get_runtime_context().get_node_id())
    Path(log).parent.mkdir(parents=True, exist_ok=True)
    started = time.monotonic()
    with open(log, "a", encoding="utf-8") as sink:
        child = subprocess.Popen([sys.executable, "-m", "tether.study.units", out, *unit_args],
                                 stdin=subprocess.DEVNULL, stdout=sink, stderr=subprocess.STDOUT,
                                 start_new_session=True, preexec_fn=ending_with_this_process())
        try:
            status = child.wait()
        except BaseException:  # cancelled (KeyboardInterrupt) or the worker is going away
            stop_process_group(child, STOP_WAIT_S)
            raise
    return {"ok": status == 0, "status": status, "wall_s": round(time.monotonic() - started, 1),
            "error": None if status == 0 else _last_line(Path(log))}


def _last_line(log: Path) -> str:
    lines = [line for line in log.read_text(errors="replace").splitlines() if line.strip()]
    return lines[-1].strip() if lines else "no output"


class _Driver:
    """Submits units as their inputs are ready, retries failures, reports progress."""

    def __init__(self, out: Path, study: Study, found: list[Cell], ray: Any) -> None:
        self.out, self.study, self.cells, self.ray = out, study, found, ray
        self.remote = ray.remote(max_retries=LOST_NODE_RETRIES, retry_exceptions=False)(run_unit)
        self.total_cpus = self._cluster_cpus()
        self.pending: dict[Any, Unit] = {}
        """Submitted to Ray: running, or about to."""
        self.waiting: list[Unit] = []
        """Not submitted yet: only what fits in the cluster's CPUs is, so that a test of a
        trained cell goes before the next training and finished cells land one by one."""
        self.order = {cell.name: k for k, cell in enumerate(found)}
        self.failed: set[str] = set()
        self.started_at = time.monotonic()
        self.units_done = 0

    def run(self) -> int:
        print(f"study {self.study.name}: {len(self.cells)} cells in {self.out}, "
              f"{self.total_cpus} CPUs", flush=True)
        for cell in self.cells:
            (cell_dir(self.out, cell) / FAILED_FILE).unlink(missing_ok=True)  # try it again
            self._queue_cell(cell)
        last_shown = 0.0
        try:
            while self._fill():
                ready, _ = self.ray.wait(list(self.pending), num_returns=1,
                                         timeout=PROGRESS_EVERY_S)
                for ref in ready:
                    self._finished(self.pending.pop(ref), ref)
                if ready or time.monotonic() - last_shown >= PROGRESS_EVERY_S:
                    self._show_progress()
                    last_shown = time.monotonic()
        except KeyboardInterrupt:
            print("study: interrupted; stopping the running units", file=sys.stderr, flush=True)
            self.waiting.clear()
            for ref in self.pending:
                self.ray.cancel(ref)
            self._write(report=True)
            raise
        self._write(report=True)
        print(f"study {self.study.name}: finished, {len(self.failed)} cells failed; "
              f"results in {self.out}", flush=True)
        return 1 if self.failed else 0

    def _queue_cell(self, cell: Cell) -> None:
        if trained(self.out, cell) is None:
            self.waiting.append(Unit(cell))
            return
        for point, _, record in cell.points:
            result = tested(self.out, cell, point)
            if result is None:
                self.waiting.append(Unit(cell, point))
            elif record and not (result.get("log") and (self.out / result["log"]).is_file()):
                self.waiting.append(Unit(cell, point, work="record"))  # read back, no episodes
            if cell.held_out(self.study) and held_out(self.out, self.study, cell, point) is None:
                self.waiting.append(Unit(cell, point, work="holdout"))  # apart from the test

    def _fill(self) -> bool:
        """Submit waiting units, tests first and in cell order, while they fit; False once
        nothing is left to run or wait for."""
        self.total_cpus = self._cluster_cpus()
        self.waiting.sort(key=lambda u: (u.point is None, self.order[u.cell.name]))
        busy = sum(self._cpus(u) for u in self.pending.values())
        while self.waiting and (not self.pending or busy + self._cpus(self.waiting[0])
                                <= self.total_cpus):
            unit = self.waiting.pop(0)
            log = cell_dir(self.out, unit.cell) / "logs" / unit.log_name
            ref = self.remote.options(num_cpus=self._cpus(unit), name=unit.label).remote(
                str(self.out), unit.args, str(log))
            self.pending[ref] = unit
            busy += self._cpus(unit)
        return bool(self.pending)

    def _cluster_cpus(self) -> int:
        """The CPUs of the nodes alive now: a lost node's are no longer counted, a joining
        node's are."""
        return max(1, int(self.ray.cluster_resources().get("CPU", 1)))

    def _cpus(self, unit: Unit) -> int:
        return min(reserved_cpus(self.out, unit), self.total_cpus)

    def _finished(self, unit: Unit, ref: Any) -> None:
        try:
            outcome = self.ray.get(ref)
        except self.ray.exceptions.RayError as err:  # the worker died, or the task was lost
            outcome = {"ok": False, "error": str(err).strip().splitlines()[0], "wall_s": None}
        if outcome["ok"]:
            self.units_done += 1
            print(f"  done    {unit.label} ({outcome['wall_s'] / 60:.1f} min)", flush=True)
            write_event(self.out, "done", unit=unit.event_name, wall_s=outcome["wall_s"])
            if unit.point is None:
                self._queue_cell(unit.cell)
            self._write(report=self._cell_complete(unit.cell))
        elif unit.attempt < self.study.retries:
            print(f"  retry   {unit.label}: {outcome['error']}", flush=True)
            write_event(self.out, "retry", unit=unit.event_name, error=outcome["error"])
            self.waiting.append(replace(unit, attempt=unit.attempt + 1))
        else:
            print(f"  failed  {unit.label}: {outcome['error']}", flush=True)
            write_event(self.out, "failed", unit=unit.event_name, error=outcome["error"])
            self.failed.add(unit.cell.name)
            write_json(cell_dir(self.out, unit.cell) / FAILED_FILE,
                       {"unit": unit.label, "attempts": unit.attempt + 1, "error": outcome["error"]})
            self._write(report=True)

    def _cell_complete(self, cell: Cell) -> bool:
        return trained(self.out, cell) is not None and all(
            point_done(self.out, self.study, cell, point) for point, _, _ in cell.points)

    def _show_progress(self) -> None:
        started = self._started_units()
        running = {u.cell.name for u in self.pending.values() if u.event_name in started}
        queued = {u.cell.name for u in [*self.pending.values(), *self.waiting]} - running
        done = sum(1 for c in self.cells  # a cell with a record unit left is not done yet
                   if self._cell_complete(c) and c.name not in running | queued)
        failed = sum(1 for c in self.cells if failure(self.out, c))
        scale = measured_scale(self.out, self.out, self.study, self.cells)
        cpu_s = sum(time_left_s(estimate_s(self.out, self.study, u.cell, u.point, u.work)
                                * scale.get(u.kind, 1.0), started.get(u.event_name)) * self._cpus(u)
                    for u in [*self.pending.values(), *self.waiting])
        print(f"study {self.study.name}: cells {done} done, {len(running)} running, "
              f"{len(queued)} queued, {failed} failed; {self.units_done} units done this run; "
              f"elapsed {_clock(time.monotonic() - self.started_at)}, "
              f"about {_clock(cpu_s / self.total_cpus)} left", flush=True)

    def _started_units(self) -> dict[str, float]:
        """When each unit whose task has begun since this run began started (its latest
        `started` event), by its name in events.jsonl."""
        since = time.time() - (time.monotonic() - self.started_at)
        return {event["unit"]: event["time"] for event in read_events(self.out)
                if event["event"] == "started" and event["time"] >= since}

    def _write(self, report: bool) -> None:
        results = gather(self.out, self.study, cells(self.study))
        write_results(self.out, results)
        if report:
            from tether.study.report import write_report

            write_report(self.out, self.study, results)


def time_left_s(estimate_s: float, started: float | None, now: float | None = None) -> float:
    """What is left of a unit estimated at ``estimate_s``: all of it until it starts, then
    the estimate less the time it has run (never below zero: a slow unit is nearly done)."""
    if started is None:
        return estimate_s
    return max(0.0, estimate_s - ((time.time() if now is None else now) - started))


def _clock(seconds: float) -> str:
    seconds = int(max(0.0, seconds))
    return f"{seconds // 3600}:{seconds // 60 % 60:02d}:{seconds % 60:02d}"
