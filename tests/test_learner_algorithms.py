"""The registry, and each algorithm LEARNING a tiny problem through the server's own loop.

The loop is the one the server runs: act -> space.to_wheel_deltas -> environment ->
replay.add_batch -> update once the memory holds learning_starts. The toy environments read
only the wheel-speed changes, so they also check that the action spaces say what they mean.
"""

import ast

import numpy as np
import pytest
import torch

from learner import registry
from learner.algorithms import default_config, make_algorithm, resolve_device
from learner.config import LEARNING_POLICIES
from learner.dqn import DQN, DQNConfig
from learner.replay import ReplayBuffer
from learner.td3 import TD3, TD3Config
from protocol.schema import SchemaError
from tests.conftest import ROOT
from tests.toy_algorithm import Toy, ToyConfig

# as the learner runs (docs/performance.md, Probes behind the design: the simulator needs the other core)
torch.set_num_threads(1)
PROXIMITY_0 = 7  # toy states are written into observation indices with scale 1


class Chain:
    """A corridor of 7 cells, one per robot: both wheels up moves right, both down moves left,
    anything else stays. Cell 6 is the goal (reward 1, terminal), cell 0 a lure (reward 0.1,
    terminal); episodes start in cells 1..5 and are truncated after 30 ticks. With γ = 0.9 the
    optimal policy drives right from every cell: 0.9⁴ = 0.66 > 0.1 even from cell 1."""

    length, time_limit = 7, 30

    def __init__(self, robots: int, rng: np.random.Generator) -> None:
        self.rng = rng
        self.cell = rng.integers(1, self.length - 1, robots)
        self.ticks = np.zeros(robots, dtype=int)

    def observe(self, cells) -> np.ndarray:
        obs = np.zeros((len(cells), 31), dtype=np.float32)
        obs[np.arange(len(cells)), PROXIMITY_0 + cells] = 1.0
        return obs

    def step(self, wheel: np.ndarray):
        move = np.where((wheel > 0).all(1), 1, np.where((wheel < 0).all(1), -1, 0))
        self.cell = self.cell + move
        self.ticks += 1
        terminated = (self.cell == 0) | (self.cell == self.length - 1)
        rewards = np.where(self.cell == self.length - 1, 1.0,
                           np.where(self.cell == 0, 0.1, 0.0)).astype(np.float32)
        truncated = ~terminated & (self.ticks >= self.time_limit)
        next_obs = self.observe(self.cell)
        done = terminated | truncated
        self.cell[done] = self.rng.integers(1, self.length - 1, done.sum())
        self.ticks[done] = 0
        return rewards, next_obs, terminated, truncated


class Bandit:
    """One-step episodes: context c ~ U[-1, 1] in the observation; the best wheel change is
    a* = (0.5·c, -0.4)·scale and the reward -|a - a*|₁ in actor units. The V-shaped reward has
    a sharp peak for the critic to find (a quadratic's flat top left the small critics ~0.09
    off the optimum)."""

    def __init__(self, robots: int, rng: np.random.Generator, scale_cm_s: float) -> None:
        self.rng, self.robots, self.scale_cm_s = rng, robots, scale_cm_s
        self.context = rng.uniform(-1, 1, robots)

    @staticmethod
    def best(context) -> np.ndarray:
        return np.stack([0.5 * context, np.full_like(context, -0.4)], axis=1)

    def observe(self, context) -> np.ndarray:
        obs = np.zeros((len(context), 31), dtype=np.float32)
        obs[:, PROXIMITY_0] = context
        return obs

    def step(self, wheel: np.ndarray):
        error = wheel / self.scale_cm_s - self.best(self.context)
        rewards = -np.abs(error).sum(1).astype(np.float32)
        next_obs = self.observe(self.context)  # terminal: its value never enters the target
        self.context = self.rng.uniform(-1, 1, self.robots)
        done = np.ones(self.robots, dtype=bool)
        return rewards, next_obs, done, ~done


def train(algo, env, ticks: int, seed: int) -> None:
    """The server's loop, one update per tick once the memory holds a batch."""
    rng = np.random.default_rng(seed)
    replay = ReplayBuffer(algo.config.replay_capacity, algo.space.action_shape,
                          algo.space.action_dtype)
    obs = env.observe(env.cell if isinstance(env, Chain) else env.context)
    for _ in range(ticks):
        actions = algo.act(obs, explore=True)
        rewards, next_obs, terminated, truncated = env.step(algo.space.to_wheel_deltas(actions))
        replay.add_batch(obs, actions, rewards, next_obs, terminated, truncated)
        obs = env.observe(env.cell if isinstance(env, Chain) else env.context)
        if len(replay) >= algo.config.learning_starts:
            algo.update(replay.sample(algo.config.batch_size, rng))


@pytest.mark.parametrize("name", ["dqn", "ddqn"])
def test_value_methods_learn_the_optimal_policy_of_a_chain(name):
    """Bar: the greedy action in every non-terminal cell is 8 (both wheels up), the only
    action that drives right, after 1,500 ticks of 8 robots (≈ 2 s)."""
    algo = make_algorithm(name, {"hidden_sizes": [32], "gamma": 0.9, "learning_rate": 1e-3,
                                 "batch_size": 32, "learning_starts": 64,
                                 "epsilon_decay_per_step": 1e-3, "epsilon_end": 0.1,
                                 "target_update_interval": 50, "replay_capacity": 20_000},
                          seed=0, device="cpu")
    env = Chain(robots=8, rng=np.random.default_rng(1))
    train(algo, env, ticks=1500, seed=2)
    cells = np.arange(1, Chain.length - 1)
    assert algo.act(env.observe(cells), explore=False).tolist() == [8] * len(cells)


@pytest.mark.parametrize("name", ["ddpg", "td3"])
def test_policy_methods_drive_the_action_to_the_optimum_of_a_bandit(name):
    """Bar: the greedy action is within 0.05 (actor units: 2.5 % of the range) of the optimum
    on every test context, after 1,000 ticks of 8 robots (≈ 3 s; seeds 0-5 reached ≤ 0.02)."""
    algo = make_algorithm(name, {"actor_hidden_sizes": [64, 64], "critic_hidden_sizes": [64, 64],
                                 "learning_rates": "td3", "batch_size": 64,
                                 "learning_starts": 64, "exploration_noise": 0.3,
                                 "replay_capacity": 20_000}, seed=0, device="cpu")
    env = Bandit(robots=8, rng=np.random.default_rng(1), scale_cm_s=algo.space.scale_cm_s)
    train(algo, env, ticks=1000, seed=2)
    contexts = np.linspace(-1, 1, 11)
    actions = algo.act(env.observe(contexts), explore=False)
    error = np.abs(actions - Bandit.best(contexts)).max()
    assert error < 0.05, f"worst distance to the optimum {error:.3f}"


def test_registry_names_and_defining_settings():
    assert sorted(LEARNING_POLICIES) == ["ddpg", "ddqn", "dqn", "td3"]
    algos = {name: make_algorithm(name, None, seed=0, device="cpu") for name in LEARNING_POLICIES}
    assert isinstance(algos["dqn"], DQN) and not algos["dqn"].config.double
    assert isinstance(algos["ddqn"], DQN) and algos["ddqn"].config.double
    assert isinstance(algos["td3"], TD3) and algos["td3"].config == TD3Config()
    ddpg = algos["ddpg"].config
    assert isinstance(algos["ddpg"], TD3)
    assert (ddpg.n_critics, ddpg.target_noise, ddpg.policy_delay) == (1, 0.0, 1)
    for algo in algos.values():
        assert algo.learn_steps == 0 and isinstance(algo.exploration(), float)
        assert set(algo.state_dict()) >= {"learn_steps", "rng"}


def test_the_registry_is_the_only_list_of_the_learning_methods():
    assert tuple(registry.REGISTERED) == LEARNING_POLICIES
    names = set(LEARNING_POLICIES)
    listing = []
    for path in sorted(p for package in ("learner", "protocol", "sim_server", "tether", "examples")
                       for p in (ROOT / package).rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, (ast.Tuple, ast.List, ast.Set)) and names <= {
                    e.value for e in node.elts if isinstance(e, ast.Constant)}:
                listing.append(f"{path.relative_to(ROOT)}:{node.lineno}")
    assert listing == []  # learner/registry.py names each in its own register() call


@pytest.fixture
def toy():
    """The tests' toy method registered as two names, for this test only."""
    registry.register("toy", "tests.toy_algorithm:Toy", "tests.toy_algorithm:ToyConfig")
    registry.register("toy-greedy", "tests.toy_algorithm:Toy", "tests.toy_algorithm:ToyConfig",
                      {"greedy_only": True})
    yield
    registry.unregister("toy")
    registry.unregister("toy-greedy")


def test_an_algorithm_is_one_module_and_one_registration(toy):
    algo = make_algorithm("toy", {"action": 2}, seed=7, device="cpu")
    assert isinstance(algo, Toy) and algo.config == ToyConfig(action=2) and algo.seed == 7
    assert list(algo.act(np.zeros((3, 31), dtype=np.float32), explore=True)) == [2, 2, 2]
    assert make_algorithm("toy-greedy").config.greedy_only
    with pytest.raises(SchemaError, match="toy-greedy means greedy_only=True"):
        make_algorithm("toy-greedy", {"greedy_only": False})
    with pytest.raises(ValueError, match="registered already"):
        registry.register("dqn", "tests.toy_algorithm:Toy", "tests.toy_algorithm:ToyConfig")
    with pytest.raises(SchemaError, match="toy, toy-greedy"):
        make_algorithm("sac")


def test_configs_come_as_overrides_or_dataclasses_and_contradictions_are_refused():
    assert default_config("ddqn", {"gamma": 0.5}) == DQNConfig(gamma=0.5, double=True)
    assert make_algorithm("dqn", DQNConfig(batch_size=10, learning_starts=10)).config.batch_size \
        == 10
    with pytest.raises(SchemaError, match="double"):
        make_algorithm("ddqn", {"double": False})
    with pytest.raises(SchemaError, match="ddpg means"):
        make_algorithm("ddpg", TD3Config())  # a TD3 config is not a DDPG one
    with pytest.raises(SchemaError, match="gama"):
        make_algorithm("dqn", {"gama": 0.9})
    with pytest.raises(SchemaError, match="sac"):
        make_algorithm("sac", {})
    with pytest.raises(TypeError, match="TD3Config"):
        make_algorithm("td3", DQNConfig())


@pytest.mark.parametrize(("name", "key", "value"), [
    ("dqn", "hand_backward", True), ("dqn", "target_average", 5), ("ddqn", "target_update_tau", 0.002),
    ("td3", "actor_average_tau", 2e-4),
    ("dqn", "learning_rate_decay_steps", 250_000), ("dqn", "learning_rate_end_fraction", 0.1)])
def test_a_dropped_research_setting_is_refused_by_name(name, key, value):
    # Probes tried and dropped (docs/training.md): a config that still sets one fails loudly.
    with pytest.raises(SchemaError, match=f"{key}: unknown key"):
        make_algorithm(name, {key: value})


def test_device_resolution():
    assert resolve_device("cpu") == torch.device("cpu")
    assert resolve_device("auto").type == ("cuda" if torch.cuda.is_available() else "cpu")
    if not torch.cuda.is_available():
        with pytest.raises(ValueError, match="cuda"):
            resolve_device("cuda")
    with pytest.raises(ValueError, match="tpu"):
        resolve_device("tpu")
