"""The experiment configuration: what the learner directs, loaded strictly from YAML.

Every random draw of a run flows from ``ExperimentConfig.seed``. Unknown keys and bad values are
refused with the dotted key and the allowed values (``protocol.schema``). A file may start from
another, ``extends: FILE`` (relative to it, and so on down a chain), holding only what differs:
configs/ has a base per method and overlays per mode and recipe. The resolved config is written
into every run directory.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal
from urllib.parse import urlsplit

import yaml

from learner.registry import REGISTERED
from learner.run_dir import CONFIG_FILE
from protocol.scenarios import FLAT_KEYS, ScenarioParams, from_flat
from protocol.schema import SchemaError, from_dict, to_dict
from protocol.world import (
    GATE_MIN_OPENING_M,
    GATE_OPEN_M,
    MAX_ATTACHED_ROBOTS,
    WorldSettings,
)

LEARNING_POLICIES = tuple(REGISTERED)
"""The algorithms by name, as learner.registry holds them when a config is first loaded."""
PolicyName = Literal[("random", "baseline", *LEARNING_POLICIES)]
CONFIG_EXTENDS = "extends"
"""A config file's key naming the file it overrides, relative to itself."""
LOOPBACK_HOSTS = ("127.0.0.1", "localhost", "::1", "[::1]")


class ConfigError(ValueError):
    """A configuration the run cannot use; the message names the key."""


@dataclass(frozen=True)
class GateCurriculum:
    """Shrinking gate opening (docs/task.md, Scenarios): ours 10 m down by 0.5 m every 50 episodes
    to 4 m, since the paper narrows it "progressively" without a schedule."""

    enabled: bool = False
    """When on, the gate opening follows this schedule instead of ``episodes.gate_opening_m``."""
    start_m: float = GATE_OPEN_M
    """Opening at episode 0, m."""
    end_m: float = GATE_MIN_OPENING_M
    """Smallest opening, m."""
    step_m: float = 0.5
    """Shrink per stage, m."""
    every_episodes: int = 50
    """Episodes per stage, when the opening narrows by the schedule."""
    narrow_on_success: float = 0.0
    """0 narrows by the schedule. Above 0, the opening narrows by ``step_m`` once this share of the
    last ``success_window`` training episodes at the current opening succeeded (the authors'
    later code narrows at 0.8 over 20), so a learner that has not mastered an opening is not
    handed a narrower one; ``every_episodes`` is then unused."""
    success_window: int = 20
    """Training episodes at one opening that ``narrow_on_success`` is measured over."""

    @property
    def adaptive(self) -> bool:
        return self.narrow_on_success > 0.0

    def stage_opening_m(self, stage: int) -> float:
        """Opening after ``stage`` narrowings, m."""
        return max(self.end_m, self.start_m - self.step_m * stage)

    def opening_m(self, episode: int) -> float:
        """Opening for training episode ``episode`` (0-based) by the schedule."""
        return self.stage_opening_m(episode // self.every_episodes)


@dataclass(frozen=True)
class EpisodePlan:
    """Which episodes the learner hands out."""

    count: int = 20
    """Episodes to run in total, over all simulators."""
    robots: int = 4
    """Robots attached to the cylinder in each episode (with `robots_cycle`, the team size
    the run validates and is named by)."""
    robots_cycle: tuple[int, ...] = ()
    """Team sizes the episodes take in turn (episode i has `robots_cycle[i % len]` robots),
    to train one policy on several team sizes; empty: every episode has `robots`."""
    scenario: str = "open"
    """open, cylinders, gate (docs/task.md, Scenarios) or a plug-in's (docs/scenarios.md)."""
    obstacles: int = 0
    """cylinders scenario: number of static discs."""
    gate_opening_m: float = GATE_OPEN_M
    """gate scenario: opening width when the curriculum is off, m."""
    gate_curriculum: GateCurriculum = field(default_factory=GateCurriculum)
    scenario_params: dict[str, Any] = field(default_factory=dict)
    """The scenario's other parameters, by name (a plug-in's); the built-ins' keep the keys above."""
    failure_max_fraction: float = 0.0
    """Up to this share of the robots fail during an episode (docs/task.md, Scenarios: failures)."""
    seed_stream: Literal["train", "validation", "test"] = "train"
    """Which disjoint family of episode seeds to draw from (see learner.seeds)."""

    def params(self) -> ScenarioParams:
        """The scenario's parameters: its own of the keys above, then ``scenario_params``."""
        return from_flat(self.scenario, {"obstacles": self.obstacles, "gate_opening_m": self.gate_opening_m},
                         self.scenario_params)


@dataclass(frozen=True)
class SimulatorPlan:
    """The simulator processes `tether run` starts."""

    processes: int = 1
    """Simulator processes, each connecting to the learner; episodes start once this many
    have joined, so the work is shared from the first episode."""
    envs: int = 1
    """Environments stepped together in each simulator process."""
    restarts: int = 3
    """`tether run` starts a simulator that fails again, up to this many times per simulator;
    the learner re-issues the episodes it lost."""
    pin_cpus: bool = False
    """`tether run` keeps the learner on CPUs of its own and the simulators off them (Linux),
    so that stepping overlaps learning even when other work loads the machine; never for
    several runs side by side (tether/affinity.py)."""


@dataclass(frozen=True)
class StopWhen:
    """Early stop (docs/training.md, Stopping early): each checkpoint is validated greedily on
    validation seeds, as `tether select` does, and the run ends at the first that reaches
    ``validation_success``."""

    validation_success: float
    """Stop at the first checkpoint whose validation success rate is at least this, in [0, 1]."""
    validation_episodes: int = 20
    """Validation episodes per checkpoint: the first N of the validation seeds, as select's."""
    training_success: float = 0.0
    """Validate a checkpoint only when at least this share, in [0, 1], of the training episodes
    since the one before succeeded; a validation costs seconds, and an early checkpoint that
    the exploring policy rarely succeeds with rarely validates. 0 validates every one."""
    validation_mean_ticks: int | None = None
    """Also require the validation episodes to last at most this many ticks on average: a team
    that reaches the success rate by a slow carry fails where it has less time (more robots
    failing, obstacles), so training goes on until it is fast too. None: success alone."""

    def __post_init__(self) -> None:
        for key in ("validation_success", "training_success"):
            if not 0.0 <= getattr(self, key) <= 1.0:
                raise ValueError(f"{key} must be in [0, 1] (a success rate), got {getattr(self, key)}")
        if self.validation_episodes < 1:
            raise ValueError(f"validation_episodes must be >= 1, got {self.validation_episodes}")
        if self.validation_mean_ticks is not None and self.validation_mean_ticks < 1:
            raise ValueError(f"validation_mean_ticks must be >= 1 (ticks) or null, got "
                             f"{self.validation_mean_ticks}")


@dataclass(frozen=True)
class TrainingPlan:
    """How the learner trains when the policy is a learning algorithm (docs/task.md, The learners)."""

    updates_per_env_tick: float = 1.0
    """Learning updates per environment tick; 1 is the paper, below 1 the throughput mode."""
    checkpoint_every_episodes: int = 10
    """Weights and the resume point are saved to RUN_DIR/checkpoints every this many finished
    episodes."""
    checkpoint_replay: bool = True
    """Journal the replay memory beside the resume point, so `--resume` continues exactly;
    off, a resumed run starts with an empty memory."""
    device: Literal["auto", "cpu", "cuda"] = "auto"
    """Where the networks live; auto takes a GPU when torch sees one."""
    torch_threads: int = 1
    """CPU threads torch may use; 1 leaves a core to the simulator (docs/performance.md, Probes
    behind the design)."""
    tensorboard: bool = True
    """Write per-episode scalars to RUN_DIR/tensorboard."""
    stop_when: StopWhen | None = None
    """Stop training early once a checkpoint validates at a target; none trains every episode."""


@dataclass(frozen=True)
class CurveSettings:
    """CurveZMQ keys; required to bind anything but loopback (`tether keys` makes them)."""

    server_certificate: str | None = None
    """The learner's secret certificate file (NAME.key_secret)."""
    allowed_clients: str | None = None
    """Folder of the simulators' public certificates (*.key) that may connect."""

    @property
    def enabled(self) -> bool:
        return self.server_certificate is not None


@dataclass(frozen=True)
class ExperimentConfig:
    """One run: the learner's endpoint, the policy, the world and the episodes."""

    name: str = "run"
    """Run name; the run directory is ``runs_dir/name``."""
    runs_dir: str = "runs"
    """Folder that holds run directories."""
    seed: int = 0
    """Root of every random draw in the run."""
    endpoint: str = "tcp://127.0.0.1:0"
    """Learner's ZeroMQ bind address; port 0 picks a free one (written to RUN_DIR/endpoint)."""
    policy: PolicyName = "baseline"
    """random, baseline: fixed policies; dqn, ddqn, ddpg, td3: train that algorithm."""
    algorithm: dict[str, Any] = field(default_factory=dict)
    """Overrides of the algorithm's paper defaults (learner/dqn.py DQNConfig, td3.py TD3Config)."""
    training: TrainingPlan = field(default_factory=TrainingPlan)
    checkpoint: str | None = None
    """Act greedily with this checkpoint's weights and learn nothing (evaluation)."""
    action_max_cm_s: float = 0.1
    """Largest wheel-speed change per tick, cm/s (docs/task.md, Actions; 1.0 is the original setup)."""
    progress_bar: bool = True
    """Show episodes, moving success rate, exploration and ticks/s while running."""
    message_log: bool = True
    """Write every message the learner sends and receives to RUN_DIR/messages.tlog."""
    world: WorldSettings = field(default_factory=WorldSettings)
    episodes: EpisodePlan = field(default_factory=EpisodePlan)
    sims: SimulatorPlan = field(default_factory=SimulatorPlan)
    curve: CurveSettings = field(default_factory=CurveSettings)
    idle_timeout_s: float = 60.0
    """A simulator silent for this long is dropped and its unfinished episodes are re-issued."""
    batch_steps: bool = True
    """Answer the Steps of all simulators waiting at once, with one forward pass; false answers
    one message at a time (as the original pipeline did)."""

    def __post_init__(self) -> None:
        if self.curve.enabled != (self.curve.allowed_clients is not None):
            raise ValueError("curve.server_certificate and curve.allowed_clients go together")
        if not self.curve.enabled:
            _check_loopback(self.endpoint)
        _check_positive(self, ("episodes.count", "episodes.robots", "sims.processes", "sims.envs",
                               "training.checkpoint_every_episodes"))
        if self.sims.restarts < 0:
            raise ValueError(f"sims.restarts must be >= 0, got {self.sims.restarts}")
        if self.policy in LEARNING_POLICIES:
            from learner.algorithms import default_config

            default_config(self.policy, self.algorithm)
        elif self.algorithm:
            raise ValueError(f"algorithm: only the learning policies take settings, not {self.policy}")
        if self.training.stop_when is not None and (self.policy not in LEARNING_POLICIES
                                                     or self.checkpoint is not None):
            raise ValueError("training.stop_when: only a run that trains (policy: "
                             f"{' | '.join(LEARNING_POLICIES)}, no checkpoint) writes checkpoints "
                             "to validate")
        if self.training.updates_per_env_tick <= 0:
            raise ValueError("training.updates_per_env_tick must be > 0")
        if self.episodes.scenario == "cylinders" and self.episodes.obstacles < 1:
            raise ValueError("episodes.obstacles must be >= 1 for the cylinders scenario")
        _check_episodes(self.episodes)

    @property
    def run_dir(self) -> Path:
        return Path(self.runs_dir) / self.name


def load_config(path: str | Path | None, overrides: dict[str, Any] | None = None) -> ExperimentConfig:
    """Read a YAML file (or the defaults) over the files it extends, then apply dotted
    ``key: value`` overrides."""
    return config_from_data({} if path is None else read_config(path), overrides, str(path or "config"))


def config_from_data(data: Any, overrides: dict[str, Any] | None = None,
                     source: str = "config") -> ExperimentConfig:
    """The config of a file's plain data (as `read_config` gives it) with dotted ``key: value``
    overrides; errors name ``source``. For a copy held as text (a study's, before it is
    written)."""
    for key, value in (overrides or {}).items():
        data = _with_dotted(data, key.split("."), value)
    try:
        return from_dict(ExperimentConfig, data)
    except SchemaError as err:
        raise ConfigError(f"{source}: {err}") from None


def read_config(path: str | Path) -> Any:
    """The plain data of config file ``path`` deep-merged over its ``extends`` chain (its base,
    the base's base, ...): a mapping in an overlay merges into the base's, anything else
    replaces it. What a copy needs to stand alone (a study's, a search's)."""
    chain, data = [Path(path)], read_yaml(path, "config")
    layers = [data]
    while isinstance(data, dict) and CONFIG_EXTENDS in data:
        base = data[CONFIG_EXTENDS]
        if not isinstance(base, str):
            raise ConfigError(f"{chain[-1]}: {CONFIG_EXTENDS}: expected one file name (relative to "
                              f"the file), got {base!r}")
        chain.append(chain[-1].parent / base)
        if chain[-1].resolve() in {p.resolve() for p in chain[:-1]}:
            raise ConfigError(f"config {f' {CONFIG_EXTENDS} '.join(map(str, chain))}: a cycle")
        data = read_yaml(chain[-1], "config")
        if not isinstance(data, dict):
            raise ConfigError(f"{chain[-1]}: expected a mapping, got {type(data).__name__}")
        layers.append(data)
    merged = layers.pop()
    for layer in reversed(layers):
        merged = _merged(merged, layer)
    return {k: v for k, v in merged.items() if k != CONFIG_EXTENDS} if isinstance(merged, dict) else merged


def _merged(base: Any, overlay: Any) -> Any:
    if not (isinstance(base, dict) and isinstance(overlay, dict)):
        return overlay
    return {**base, **{key: _merged(base.get(key), value) for key, value in overlay.items()}}


class _Loader(yaml.SafeLoader):
    """PyYAML's safe loader, reading ``1e-4`` as the number YAML 1.2 says it is: PyYAML follows
    YAML 1.1, whose floats need a dot (``1.0e-4``), and reads ``1e-4`` as a string."""


_Loader.add_implicit_resolver("tag:yaml.org,2002:float",
                              re.compile(r"^[-+]?(?:[0-9]+\.?[0-9]*|\.[0-9]+)[eE][-+]?[0-9]+$"),
                              list("-+.0123456789"))


def parse_yaml(text: str) -> Any:
    """Plain data of a YAML document (a config file, a ``--set`` value), exponents as numbers."""
    return yaml.load(text, Loader=_Loader)  # a SafeLoader: plain data, never Python objects


def read_yaml(path: str | Path, what: str) -> Any:
    """The plain data of YAML file ``path`` (a ``what``: config, study), ``{}`` when empty; a
    ConfigError in one line naming the file when it cannot be read or parsed."""
    try:
        return parse_yaml(Path(path).read_text()) or {}
    except OSError as err:
        raise ConfigError(f"cannot read {what} {path}: {err.strerror}") from None
    except yaml.YAMLError as err:
        raise ConfigError(f"{what} {path} is not valid YAML: {yaml_problem(err)}") from None


def yaml_problem(err: yaml.YAMLError) -> str:
    """A YAML error in one line: where, then what (PyYAML's own text spans several lines)."""
    mark = getattr(err, "problem_mark", None)
    where = f"line {mark.line + 1}, column {mark.column + 1}: " if mark is not None else ""
    return where + " ".join(str(getattr(err, "problem", None) or err).split())


RESUMABLE_KEYS = ("episodes.count",)
"""What `--resume` may change: more episodes continue a finished run; anything else would make
the rest of the run a different experiment."""


def resumed_config(run_dir: Path, overrides: dict[str, Any] | None = None) -> ExperimentConfig:
    """The config a run directory was started with, plus the few changes a resume allows."""
    if not (run_dir / CONFIG_FILE).is_file():
        raise ConfigError(f"{run_dir}: no {CONFIG_FILE} there, so no run to resume")
    refused = sorted(set(overrides or {}) - set(RESUMABLE_KEYS))
    if refused:
        raise ConfigError(f"--resume keeps the run's config; cannot change {', '.join(refused)} "
                          f"(allowed: {', '.join(RESUMABLE_KEYS)})")
    return load_config(run_dir / CONFIG_FILE, overrides)


def _with_dotted(data: Any, keys: list[str], value: Any) -> Any:
    """``data`` with ``a.b.c`` set; the result is checked as a whole, like the YAML itself."""
    if not keys:
        return value
    merged = dict(data) if isinstance(data, dict) else {}
    merged[keys[0]] = _with_dotted(merged.get(keys[0]), keys[1:], value)
    return merged


def dump_config(config: ExperimentConfig) -> str:
    """The resolved config as YAML, as it is written into the run directory."""
    return yaml.safe_dump(to_dict(config), sort_keys=False)


def _check_loopback(endpoint: str) -> None:
    parts = urlsplit(endpoint)
    if parts.scheme == "ipc":
        return
    if parts.scheme != "tcp" or not parts.hostname:
        raise ValueError(f"endpoint must be tcp://HOST:PORT or ipc://PATH, got {endpoint!r}")
    host = parts.hostname
    if host not in LOOPBACK_HOSTS and not host.startswith("127."):
        raise ValueError(
            f"endpoint {endpoint!r} is not loopback: binding another address needs CURVE keys "
            "(set curve.server_certificate and curve.allowed_clients; see `tether keys`)"
        )


def _check_episodes(plan: EpisodePlan) -> None:
    """Refuse, when the config is loaded, episodes the world cannot hold (the simulator would
    refuse them only once a learner and simulators are running)."""
    if plan.robots > MAX_ATTACHED_ROBOTS:
        raise ValueError(f"episodes.robots must be at most {MAX_ATTACHED_ROBOTS}, the most robots "
                         f"that fit around the cylinder, got {plan.robots}")
    if not all(1 <= robots <= MAX_ATTACHED_ROBOTS for robots in plan.robots_cycle):
        raise ValueError(f"episodes.robots_cycle: each team size must be in 1..{MAX_ATTACHED_ROBOTS}, "
                         f"got {list(plan.robots_cycle)}")
    if not 0.0 <= plan.failure_max_fraction <= 1.0:
        raise ValueError("episodes.failure_max_fraction must be in [0, 1] (a share of the robots), "
                         f"got {plan.failure_max_fraction}")
    curriculum = plan.gate_curriculum
    for key, value in (("gate_curriculum.start_m", curriculum.start_m),
                       ("gate_curriculum.end_m", curriculum.end_m)):
        if not GATE_MIN_OPENING_M <= value <= GATE_OPEN_M:
            raise ValueError(f"episodes.{key} must be in [{GATE_MIN_OPENING_M:g}, {GATE_OPEN_M:g}] "
                             f"m, got {value}")
    if curriculum.enabled and (curriculum.step_m <= 0 or curriculum.every_episodes < 1):
        raise ValueError("episodes.gate_curriculum needs step_m > 0 and every_episodes >= 1, got "
                         f"{curriculum.step_m} and {curriculum.every_episodes}")
    if not 0.0 <= curriculum.narrow_on_success <= 1.0:
        raise ValueError("episodes.gate_curriculum.narrow_on_success must be in [0, 1] (a success "
                         f"rate; 0 narrows by the schedule), got {curriculum.narrow_on_success}")
    if curriculum.success_window < 1:
        raise ValueError("episodes.gate_curriculum.success_window must be >= 1 (episodes), got "
                         f"{curriculum.success_window}")
    try:
        plan.params()
    except ValueError as err:  # it names the key: the scenario, a key of episodes or a parameter's
        key = re.split(r"[ :]", str(err), maxsplit=1)[0]
        where = "" if key in ("scenario", *FLAT_KEYS) else "scenario_params."
        raise ValueError(f"episodes.{where}{err}") from None


def _check_positive(config: ExperimentConfig, keys: tuple[str, ...]) -> None:
    for key in keys:
        value: Any = config
        for part in key.split("."):
            value = getattr(value, part)
        if value < 1:
            raise ValueError(f"{key} must be >= 1, got {value}")

