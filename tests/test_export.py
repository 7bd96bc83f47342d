"""Exports: the greedy policy alone, as a small torch file or an ONNX graph, acting as the model did.

The parity that matters is through the real pipeline: an export plays the same test episodes as
its checkpoint (bit for bit), and an ONNX graph on onnxruntime the same outcomes. Below that,
the actions on observations a real simulator sent (a committed message log).
"""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch

from learner.algorithms import make_algorithm
from learner.angles import OBS_ANGLES
from learner.checkpoint import CheckpointError, load_checkpoint, save_checkpoint
from learner.export import export_model, is_export
from learner.onnx_export import export_onnx_file
from learner.onnx_policy import OnnxPolicy
from learner.trainer import load_trained
from protocol.codec import decode
from protocol.log import MessageLogReader
from protocol.messages import Step
from tests.conftest import HANG_S, ROOT, tether

DQN_MODEL = ROOT / "models/dqn-fast-open-4.pt"
TD3_MODEL = ROOT / "models/td3-fast-open-4.pt"
EXPORT_MAX_BYTES = 512 * 1024
CONTINUOUS_TOLERANCE = 1e-5
"""Largest difference, actor units, allowed between onnxruntime's and torch's actions: their
kernels round differently in the last bits."""


@pytest.fixture(scope="module")
def simulator_observations(tmp_path_factory) -> np.ndarray:
    """Every robot observation a real simulator sent in two recorded test episodes of the
    hand-written controller: walls, the cylinder and the goal at every angle a run meets."""
    out = tmp_path_factory.mktemp("recorded")
    tether("eval", "--episodes", "2", "--envs", "2", "--run-dir", str(out / "eval"),
           "--record", str(out / "log"))
    with MessageLogReader(out / "log/messages.tlog") as log:
        steps = [m for m in (decode(r.data) for r in log if r.direction == "in")
                 if isinstance(m, Step) and len(m.obs)]
    obs = np.concatenate([s.obs for s in steps]).astype(np.float32)
    assert len(obs) > 1000
    return obs


def run_model(name: str, tmp_path, *, ensemble: int):
    """A checkpoint of a fresh ``name`` whose greedy ensemble holds ``ensemble - 1`` copies,
    each with its weights moved at random (so no two members are alike)."""
    algorithm = make_algorithm(name, {"greedy_ensemble": ensemble}, seed=3,
                               device="cpu")
    for _ in range(ensemble - 1):
        with torch.no_grad():
            for parameter in algorithm.greedy.network.parameters():
                parameter.add_(0.05 * torch.randn_like(parameter))
        algorithm.checkpoint_saved()
    path = tmp_path / f"{name}.pt"
    config = {"seed": 3, "algorithm": {"greedy_ensemble": ensemble}}
    save_checkpoint(path, {"algorithm_name": name, "algorithm": algorithm.state_dict(),
                           "config": config, "episodes": 10, "env_ticks": 0})
    return path, algorithm


@pytest.mark.parametrize("name", ["dqn", "ddqn", "ddpg", "td3"])
def test_an_export_acts_as_its_checkpoint_and_is_smaller(name, tmp_path, simulator_observations):
    checkpoint, algorithm = run_model(name, tmp_path, ensemble=3)
    exported = tmp_path / "export.pt"
    export_model(checkpoint, exported)
    obs = simulator_observations
    assert np.array_equal(load_trained(exported, "cpu").act(obs, explore=False),
                          algorithm.act(obs, explore=False))
    payload = load_checkpoint(exported)
    assert len(payload["greedy"]["greedy_ensemble"]) == 2
    assert exported.stat().st_size < checkpoint.stat().st_size


def test_exporting_an_export_and_a_foreign_scale_are_refused(tmp_path):
    checkpoint, _ = run_model("dqn", tmp_path, ensemble=1)
    exported = tmp_path / "export.pt"
    payload = export_model(checkpoint, exported)
    with pytest.raises(CheckpointError, match="already an export"):
        export_model(exported, tmp_path / "again.pt")
    payload["observation_scale"] = [1.0] * 31
    save_checkpoint(tmp_path / "other.pt", payload)
    with pytest.raises(CheckpointError, match="other observation scales"):
        load_trained(tmp_path / "other.pt", "cpu")


@pytest.mark.parametrize("name", ["dqn", "td3"])
def test_the_onnx_graph_takes_the_torch_models_actions(name, tmp_path, simulator_observations):
    checkpoint, algorithm = run_model(name, tmp_path, ensemble=4)
    graph = tmp_path / "policy.onnx"
    metadata = export_onnx_file(checkpoint, graph)
    obs = simulator_observations
    session = OnnxPolicy(graph).session
    actions, wheels = session.run(None, {"observations": obs})
    expected = algorithm.act(obs, explore=False)
    if name == "dqn":
        assert actions.dtype == np.int64 and np.array_equal(actions, expected)
    else:
        assert np.abs(actions - expected).max() <= CONTINUOUS_TOLERANCE
    assert np.abs(wheels - algorithm.space.to_wheel_deltas(expected)).max() <= CONTINUOUS_TOLERANCE
    assert session.run(None, {"observations": obs[:1]})[1].shape == (1, 2)  # any team size
    unsigned = obs.copy()  # the same directions in [0, 2π), as some controllers write them
    unsigned[:, OBS_ANGLES] %= np.float32(2 * np.pi)
    assert (unsigned[:, OBS_ANGLES] > np.pi).any()
    same, _ = session.run(None, {"observations": unsigned})
    if name == "dqn":
        assert np.array_equal(same, actions)
    else:
        assert np.abs(same - actions).max() <= 10 * CONTINUOUS_TOLERANCE
    assert metadata["algorithm_name"] == name
    assert json.loads(session.get_modelmeta().custom_metadata_map["algorithm_name"]) == name


def outcomes(run_dir) -> list[tuple[int, bool, int]]:
    records = [json.loads(line) for line in (run_dir / "episodes.jsonl").read_text().splitlines()]
    return sorted((r["seed"], r["success"], r["ticks"]) for r in records)


def evaluate(tmp_path, label: str, *model: str, episodes: int) -> list[tuple[int, bool, int]]:
    run_dir = tmp_path / label
    tether("eval", *model, "--episodes", str(episodes), "--envs", str(episodes),
           "--run-dir", str(run_dir), timeout=HANG_S)
    return outcomes(run_dir)


def same_outcomes(onnx_run, torch_run) -> bool:
    """The same episodes succeeded. Their lengths may differ a little: where onnxruntime's and
    torch's kernels round the last bit apart, a near-tie between two actions' values (or an
    actor's output, CONTINUOUS_TOLERANCE) can go the other way, and the physics carries that on."""
    successes = [(seed, success) for seed, success, _ in onnx_run]
    ticks = [sum(run[i][2] for i in range(len(run))) for run in (onnx_run, torch_run)]
    return (successes == [(seed, success) for seed, success, _ in torch_run]
            and abs(ticks[0] - ticks[1]) <= 0.1 * ticks[1])


def test_a_committed_dqn_plays_the_same_test_episodes_as_its_export_and_onnx(tmp_path):
    exported, graph = tmp_path / "dqn.pt", tmp_path / "dqn.onnx"
    tether("export", str(DQN_MODEL), "--out", str(exported))
    tether("export", str(exported), "--out", str(graph))
    assert exported.stat().st_size <= EXPORT_MAX_BYTES
    played = evaluate(tmp_path, "checkpoint", "--checkpoint", str(DQN_MODEL), episodes=10)
    assert evaluate(tmp_path, "export", "--checkpoint", str(exported), episodes=10) == played
    assert same_outcomes(evaluate(tmp_path, "onnx", "--policy", f"onnx:{graph}", episodes=10), played)
    assert sum(success for _, success, _ in played) >= 9


def test_a_committed_td3_has_the_same_outcomes_through_onnx(tmp_path):
    graph = tmp_path / "td3.onnx"
    tether("export", str(TD3_MODEL), "--out", str(graph))
    torch_run = evaluate(tmp_path, "checkpoint", "--checkpoint", str(TD3_MODEL), episodes=10)
    assert same_outcomes(evaluate(tmp_path, "onnx", "--policy", f"onnx:{graph}", episodes=10),
                         torch_run)


@pytest.mark.parametrize(("args", "message"), [
    (["models/dqn-fast-open-4.pt", "--out", "x.onnx", "--format", "torch"], "ends in .onnx"),
    (["models/dqn-fast-open-4.pt", "--out", "x.pt", "--format", "onnx"], "ends in .onnx"),
    (["no-such.pt", "--out", "x.pt"], "no checkpoint file there"),
])
def test_export_refuses_bad_arguments_in_one_line(args, message, tmp_path):
    args = [a if not a.startswith("x.") else str(tmp_path / a) for a in args]
    result = tether("export", *args, check=False)
    assert result.returncode == 2 and message in result.stderr
    assert len(result.stderr.strip().splitlines()) == 1


def test_eval_refuses_an_onnx_policy_that_is_not_a_model(tmp_path):
    bogus = tmp_path / "bogus.onnx"
    bogus.write_bytes(b"not a model")
    result = tether("eval", "--policy", f"onnx:{bogus}", "--episodes", "1", check=False)
    assert result.returncode == 2 and "not a readable ONNX model" in result.stderr
    both = tether("eval", "--policy", f"onnx:{bogus}", "--checkpoint", str(DQN_MODEL), check=False)
    assert both.returncode == 2 and "give one" in both.stderr


def test_the_committed_study_models_are_the_trained_cells_exports():
    """models/study/ holds one export per trained cell of docs/study/results.json, each small
    enough for git."""
    cells = json.loads((ROOT / "docs/study/results.json").read_text())["cells"]
    trained = {name for name, cell in cells.items() if cell["status"] == "trained"}
    models = {path.stem: path for path in (ROOT / "models/study").glob("*.pt")}
    assert trained and set(models) == trained
    for path in models.values():
        assert is_export(load_checkpoint(path)) and path.stat().st_size <= EXPORT_MAX_BYTES
