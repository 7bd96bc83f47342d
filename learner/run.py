"""`tether learn`: one learner process for one run directory (see learner/run_dir.py)."""

from __future__ import annotations

import json
import signal
from pathlib import Path

import torch

from learner.algorithms import make_algorithm
from learner.config import ExperimentConfig, dump_config
from learner.controller import Controller, GreedyPolicy, PolicyController
from learner.director import Director
from learner.metrics import ProgressSink, Sinks, TensorBoardSink
from learner.policies import BaselinePolicy, RandomPolicy
from learner.records import RecordWriter, read_records, summarize
from learner.replay import ReplayBuffer
from learner.run_dir import (
    CHECKPOINT_DIR,
    CONFIG_FILE,
    ENDPOINT_FILE,
    MESSAGE_LOG_FILE,
    SUMMARY_FILE,
    prepare_run_dir,
    write_atomically,
)
from learner.server import LearnerServer
from learner.trainer import TrainingController, load_trained
from protocol.log import MessageLogWriter
from protocol.schema import to_dict


def make_controller(config: ExperimentConfig, run_dir: Path) -> Controller:
    """The fixed policy, the checkpoint to evaluate, or the algorithm to train."""
    if config.checkpoint is not None:
        return PolicyController(GreedyPolicy(load_trained(config.checkpoint, config.training.device)))
    if config.policy == "baseline":
        return PolicyController(BaselinePolicy(config.action_max_cm_s))
    if config.policy == "random":
        return PolicyController(RandomPolicy(config.action_max_cm_s, seed=config.seed))
    torch.set_num_threads(config.training.torch_threads)
    algorithm = make_algorithm(config.policy, config.algorithm, config.seed, config.training.device)
    space = algorithm.space
    replay = ReplayBuffer(algorithm.config.replay_capacity, space.action_shape, space.action_dtype)
    return TrainingController(
        algorithm,
        replay,
        name=config.policy,
        seed=config.seed,
        updates_per_env_tick=config.training.updates_per_env_tick,
        checkpoint_dir=run_dir / CHECKPOINT_DIR,
        checkpoint_every_episodes=config.training.checkpoint_every_episodes,
        config_data=to_dict(config),
    )


def learn(config: ExperimentConfig, run_dir: Path) -> dict:
    """Serve simulators until the plan is complete; returns the run's summary."""
    prepare_run_dir(run_dir)
    (run_dir / CONFIG_FILE).write_text(dump_config(config))
    message_log = None
    if config.message_log:
        header = {"role": "learner", "config": to_dict(config)}
        message_log = MessageLogWriter(run_dir / MESSAGE_LOG_FILE, header)
    controller = make_controller(config, run_dir)
    sinks: list = [RecordWriter(run_dir, controller.record_fields)]
    if config.progress_bar:
        sinks.append(ProgressSink(config.episodes.count))
    if isinstance(controller, TrainingController) and config.training.tensorboard:
        sinks.append(TensorBoardSink(run_dir))
    records = Sinks(sinks)
    server = LearnerServer(
        endpoint=config.endpoint,
        run_id=config.name,
        world=config.world,
        director=Director(config.episodes, config.seed),
        controller=controller,
        records=records,
        idle_timeout_s=config.idle_timeout_s,
        expected_sims=config.sims.processes,
        message_log=message_log,
        curve=config.curve,
    )
    write_atomically(run_dir / ENDPOINT_FILE, server.endpoint + "\n")
    print(f"learner: serving {server.endpoint}, run directory {run_dir}", flush=True)
    try:
        server.serve()
    finally:
        _ignore_stop_signals()  # a second Ctrl-C or SIGTERM must not cut the records short
        server.close()
        records.close()
        server.write_stats(run_dir / "stats.json")
    summary = summarize(read_records(run_dir))
    write_atomically(run_dir / SUMMARY_FILE, json.dumps(summary, indent=2) + "\n")
    return summary


def _ignore_stop_signals() -> None:
    for number in (signal.SIGINT, signal.SIGTERM):
        signal.signal(number, signal.SIG_IGN)
