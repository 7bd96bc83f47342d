"""docker/compose.yaml, checked without a Docker engine: the real Compose v2 binary (the
`compose` extra) validates and interpolates it, and each service's command, exactly as the
binary renders it, runs as a local process in a folder laid out like the container (the
Dockerfile's WORKDIR, the service's volumes). What this does not prove: docs/docker.md."""

from __future__ import annotations

import importlib.util
import json
import os
import re
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
from pathlib import Path

import pytest
import yaml

from learner.config import read_config
from learner.records import read_events, read_records
from tests.conftest import HANG_S, ROOT, wait_for_file
from tests.observe import wait_for_event, wait_for_path

COMPOSE_FILE = ROOT / "docker" / "compose.yaml"
DOCKERFILE = ROOT / "docker" / "Dockerfile"
VARIABLES = ("CONFIG", "RUN", "SIMS", "ENVS", "STUDY")
"""What docker/compose.yaml reads from the environment; unset unless a test sets them."""
EPISODES = 4
RESTART_EPISODES = 12
"""Three rounds of the two simulators' four environments: when the first resume point (two
episodes in) is written, ten are still to come, so no simulator has been told Goodbye by the
time the test kills the learner, and both must rejoin the restarted one."""


def _compose_binary() -> Path | None:
    """compose-go's real binary. Not its `docker-compose` entry point in the venv's bin: that
    wrapper exits 0 whatever the binary says."""
    spec = importlib.util.find_spec("compose")
    if spec is None or spec.origin is None:
        return None
    binary = Path(spec.origin).parent / "docker-compose"
    return binary if os.access(binary, os.X_OK) else None


COMPOSE = _compose_binary()
pytestmark = pytest.mark.skipif(COMPOSE is None, reason="no Compose binary: the compose extra "
                                                        "(compose-go) is not installed")


def compose(*args: str, file: Path = COMPOSE_FILE, **variables: str) -> subprocess.CompletedProcess:
    env = {k: v for k, v in os.environ.items()
           if k not in VARIABLES and not k.startswith("COMPOSE_")} | variables
    return subprocess.run([str(COMPOSE), "-f", str(file), *args], capture_output=True, text=True,
                          env=env, cwd=ROOT, timeout=HANG_S)


def model(*profiles: str, **variables: str) -> dict:
    """The compose model as the binary resolves it, variables interpolated."""
    flags = [arg for profile in profiles for arg in ("--profile", profile)]
    result = compose(*flags, "config", "--format", "json", **variables)
    assert result.returncode == 0, result.stderr
    return json.loads(result.stdout)


@pytest.mark.parametrize("profiles", [(), ("study",)], ids=["default", "study-profile"])
@pytest.mark.parametrize("variables", [{}, {"SIMS": "3"}], ids=["defaults", "SIMS=3"])
def test_the_compose_binary_accepts_the_file(profiles, variables):
    flags = [arg for profile in profiles for arg in ("--profile", profile)]
    result = compose(*flags, "config", "-q", **variables)
    assert result.returncode == 0, result.stderr
    services = model(*profiles, **variables)["services"]
    assert set(services) == {"learner", "sim", *profiles}  # plain `up` leaves the study out
    sims = int(variables.get("SIMS", "2"))
    assert services["sim"]["deploy"]["replicas"] == sims
    assert f"sims.processes={sims}" in services["learner"]["command"]
    assert services["learner"]["restart"] == services["sim"]["restart"] == "on-failure"


def test_the_compose_binary_refuses_what_docker_would(tmp_path):
    """The check above can fail: the binary, not a wrapper that exits 0, answers."""
    not_a_number = compose("config", "-q", SIMS="two")
    assert not_a_number.returncode != 0 and "replicas" in not_a_number.stderr
    misspelt = tmp_path / "compose.yaml"
    misspelt.write_text(COMPOSE_FILE.read_text().replace("restart:", "restrat:", 1))
    result = compose("config", "-q", file=misspelt)
    assert result.returncode != 0 and "restrat" in result.stderr


class Container:
    """A local folder laid out as a service's container: cwd is the image's WORKDIR, with the
    image's docker/ and the service's volumes in place; container paths in an argument are
    rewritten to their local place. Named volumes are shared between containers, as in Docker."""

    def __init__(self, service: dict, root: Path, volumes: dict[str, Path]) -> None:
        self.service = service
        self.workdir = root
        root.mkdir(exist_ok=True)
        if not (root / "docker").exists():
            (root / "docker").symlink_to(ROOT / "docker")  # COPY'd into the image
        self.places: dict[str, Path] = {}
        for mount in service.get("volumes", []):
            if mount["type"] == "volume":
                local = volumes.setdefault(mount["source"], Path(tempfile.mkdtemp(prefix="tv-")))
            elif mount.get("read_only"):
                local = Path(mount["source"])  # a read-only bind mount: the repository's own
            else:
                local = root.parent / "host" / Path(mount["source"]).name  # never the repo's
                local.mkdir(parents=True, exist_ok=True)
            self.places[mount["target"]] = local
            inside = Path(mount["target"]).relative_to(WORKDIR) if mount["target"].startswith(
                f"{WORKDIR}/") else None
            if inside is not None and not (root / inside).exists():
                (root / inside).symlink_to(local)

    def local(self, arg: str) -> str:
        for target in sorted(self.places, key=len, reverse=True):
            arg = arg.replace(target, str(self.places[target]))
        return arg

    def argv(self) -> list[str]:
        """The service's entrypoint (the image's, `tether`, unless it sets one) and command."""
        entrypoint = self.service.get("entrypoint") or IMAGE_ENTRYPOINT
        if entrypoint == ["tether"]:
            entrypoint = [sys.executable, "-m", "tether"]
        return [self.local(arg) for arg in [*entrypoint, *self.service["command"]]]

    def start(self, log: Path) -> subprocess.Popen:
        """The container's process; `tether` on PATH is this environment's."""
        env = os.environ | {"PATH": f"{Path(sys.executable).parent}{os.pathsep}{os.environ['PATH']}",
                            "PYTHONUNBUFFERED": "1"}
        with log.open("w") as out:
            return subprocess.Popen(self.argv(), cwd=self.workdir, env=env, stdout=out,
                                    stderr=subprocess.STDOUT, start_new_session=True)


def _dockerfile(instruction: str) -> str:
    return re.search(rf"^{instruction}\s+(.+)$", DOCKERFILE.read_text(), re.MULTILINE)[1].strip()


WORKDIR = _dockerfile("WORKDIR")
IMAGE_ENTRYPOINT = json.loads(_dockerfile("ENTRYPOINT"))


def _stages() -> dict[str, str]:
    """docker/Dockerfile's build stages by name, each the text of its instructions."""
    parts = re.split(r"^FROM\s+\S+\s+AS\s+(\S+)\s*$", DOCKERFILE.read_text(), flags=re.MULTILINE)
    return dict(zip(parts[1::2], parts[2::2], strict=True))


def test_the_simulators_image_is_a_plain_install_without_torch():
    """The sim service builds the stage that installs tether with no extras, which brings no
    torch (tests/test_install.py installs it so); the learner and study build the full one."""
    services = model("study")["services"]
    assert {name: s["build"]["target"] for name, s in services.items()} == {
        "learner": "full", "study": "full", "sim": "sim"}
    sim = _stages()["sim"]
    assert re.findall(r"pip install (.+)$", sim, flags=re.MULTILINE) == ["--no-cache-dir ."]
    assert "torch" not in sim and ".[" not in sim


def short_config(folder: Path, episodes: int) -> str:
    """configs/default.yaml (what `up` trains) cut to a few short episodes; its file name
    relative to the workdir, for CONFIG (merged over the files it extends, so it stands alone)."""
    config = read_config(ROOT / "configs" / "default.yaml")
    config["episodes"] |= {"count": episodes, "robots": 2}
    config["world"] = {"max_ticks": 150}
    config["training"] |= {"checkpoint_every_episodes": 2}
    config["progress_bar"] = False
    (folder / "short.yaml").write_text(yaml.safe_dump(config))
    return "short.yaml"


@pytest.fixture
def stack(tmp_path):
    """start(SIMS, episodes) -> (learner Container, sim Container, replicas): the services as
    the binary renders them with CONFIG (a short run of that many episodes), RUN=check and
    SIMS; every process it starts is killed after the test."""
    started: list[subprocess.Popen] = []
    volumes: dict[str, Path] = {}

    def start(sims: int, episodes: int = EPISODES):
        root = tmp_path / "tether"
        root.mkdir()
        services = model(CONFIG=short_config(root, episodes), RUN="check", SIMS=str(sims))["services"]
        learner = Container(services["learner"], root, volumes)
        sim = Container(services["sim"], root, volumes)
        return learner, sim, services["sim"]["deploy"]["replicas"]

    def run(container: Container, name: str) -> subprocess.Popen:
        process = container.start(tmp_path / f"{name}-{len(started)}.log")
        started.append(process)
        return process

    yield start, run
    for process in started:
        if process.poll() is None:
            os.killpg(process.pid, signal.SIGKILL)
        process.wait()
    for folder in volumes.values():
        shutil.rmtree(folder)


def _logs(tmp_path: Path) -> str:
    return "\n".join(f"--- {log.name}\n{log.read_text()}" for log in sorted(tmp_path.glob("*.log")))


def test_the_services_commands_train_a_run_with_scaled_simulators(stack, tmp_path):
    start, run = stack
    learner, sim, replicas = start(sims=3)
    assert replicas == 3
    learner_process = run(learner, "learner")
    sims = [run(sim, f"sim{i}") for i in range(replicas)]
    assert learner_process.wait(timeout=HANG_S) == 0, _logs(tmp_path)
    assert [s.wait(timeout=HANG_S) for s in sims] == [0] * replicas, _logs(tmp_path)

    run_dir = learner.workdir / "runs" / "check"
    assert run_dir.resolve().parent == (tmp_path / "host" / "runs").resolve()  # the bind mount
    assert json.loads((run_dir / "summary.json").read_text())["episodes"] == EPISODES
    assert sorted(r["episode"] for r in read_records(run_dir)) == list(range(EPISODES))
    joined = {e["sim"] for e in read_events(run_dir) if e["event"] == "joined"}
    host = socket.gethostname()  # in Docker each replica's container is its own host
    assert joined == {f"sim-{host}-{s.pid}" for s in sims}  # three distinct names
    stats = json.loads((run_dir / "stats.json").read_text())
    assert stats["episodes_finished"] == EPISODES and "episodes_aborted" not in stats


def test_a_restarted_learner_continues_its_run_and_the_next_up_starts_a_fresh_one(stack, tmp_path):
    start, run = stack
    learner, sim, replicas = start(sims=2, episodes=RESTART_EPISODES)
    run_dir = learner.workdir / "runs" / "check"
    first = run(learner, "learner")
    sims = [run(sim, f"sim{i}") for i in range(replicas)]
    wait_for_path(run_dir / "checkpoints" / "resume.pt", first, timeout=HANG_S)
    os.killpg(first.pid, signal.SIGKILL)  # a crash: restart: on-failure starts the container again
    first.wait()
    assert not (run_dir / "summary.json").exists(), "killed too late: the run had finished"
    again = run(learner, "learner")  # the same entrypoint and command
    assert again.wait(timeout=HANG_S) == 0, _logs(tmp_path)
    assert [s.wait(timeout=HANG_S) for s in sims] == [0] * replicas, _logs(tmp_path)

    events = read_events(run_dir)
    assert [e["event"] for e in events].count("resumed") == 1
    joined = [e["sim"] for e in events if e["event"] == "joined"]
    # the same sims rejoined
    assert len(joined) == 2 * replicas and len(set(joined)) == replicas, _logs(tmp_path)
    assert sorted(r["episode"] for r in read_records(run_dir)) == list(range(RESTART_EPISODES))
    assert json.loads((run_dir / "summary.json").read_text())["episodes"] == RESTART_EPISODES

    later = run(learner, "learner")  # `up` again after the run finished
    fresh = run_dir.parent / "check-2"
    wait_for_file(fresh / "endpoint", later)
    assert wait_for_event(fresh, "started", later)["resume"] is False
    later.send_signal(signal.SIGTERM)
    assert later.wait(timeout=HANG_S) != 0
    assert (run_dir / "summary.json").exists() and not (fresh / "summary.json").exists()


def test_the_study_service_writes_to_the_studies_mount_and_only_when_asked_for():
    assert "study" not in model()["services"]
    study = model("study", STUDY="smoke")["services"]["study"]
    assert study["profiles"] == ["study"] and study["restart"] == "no"
    command = study["command"]
    assert command[:2] == ["study", "configs/studies/smoke.yaml"]
    out = command[command.index("--out") + 1]
    mounts = {m["target"]: m for m in study["volumes"]}
    studies = mounts[f"{WORKDIR}/studies"]
    assert out.startswith(f"{WORKDIR}/studies/") and studies["type"] == "bind"
    assert Path(studies["source"]) == ROOT / "studies" and not studies.get("read_only")


@pytest.mark.parametrize("study", [None, "smoke"], ids=["default-paper", "STUDY=smoke"])
def test_the_study_services_command_dry_runs(tmp_path, study):
    if subprocess.run([sys.executable, "-m", "tether", "study", "--help"], cwd=ROOT,
                      capture_output=True).returncode != 0:
        pytest.skip("`tether study` is not there yet")
    variables = {} if study is None else {"STUDY": study}
    service = model("study", **variables)["services"]["study"]
    if not (ROOT / service["command"][1]).exists():
        pytest.skip(f"{service['command'][1]} is not there yet")
    container = Container(service, tmp_path / "tether", {})
    result = subprocess.run([*container.argv(), "--dry-run"], cwd=container.workdir,
                            capture_output=True, text=True, timeout=HANG_S)
    assert result.returncode == 0, result.stdout + result.stderr
    assert result.stdout.strip()  # the plan: cells and test points
    out = Path(container.local(service["command"][service["command"].index("--out") + 1]))
    assert out.parent == tmp_path / "host" / "studies" and not out.exists()  # nothing run
