"""`tether learn`: one learner process for one run directory (see learner/run_dir.py).

torch and the training modules are imported only by a learner that trains or evaluates a
checkpoint: a fixed policy's learner starts without them (1.5 s of the 2.3 s a baseline eval
took to its first Step, bench/startup_bench.py)."""

from __future__ import annotations

import json
import signal
from collections import Counter
from pathlib import Path
from urllib.parse import urlsplit

from learner.atomic import write_text_atomically
from learner.checkpoint import is_onnx
from learner.config import ExperimentConfig, dump_config
from learner.controller import Controller, GreedyPolicy, PolicyController
from learner.director import Director
from learner.early_stop import EarlyStop, Validator
from learner.metrics import ProgressSink, Sinks, TensorBoardSink
from learner.policies import BaselinePolicy, RandomPolicy
from learner.provenance import provenance
from learner.records import EventWriter, RecordWriter, read_records, summarize
from learner.run_dir import (
    CONFIG_FILE,
    ENDPOINT_FILE,
    MESSAGE_LOG_FILE,
    PROVENANCE_FILE,
    REPLAY_DIR,
    STATS_FILE,
    SUMMARY_FILE,
    prepare_run_dir,
)
from learner.server import LearnerServer
from protocol.log import MessageLogWriter
from protocol.schema import to_dict


def make_controller(config: ExperimentConfig) -> Controller:
    """The fixed policy, the checkpoint to evaluate, or the algorithm to train."""
    if config.policy == "baseline" and config.checkpoint is None:
        return PolicyController(BaselinePolicy(config.action_max_cm_s))
    if config.policy == "random" and config.checkpoint is None:
        return PolicyController(RandomPolicy(config.action_max_cm_s, seed=config.seed))
    if config.checkpoint is not None and is_onnx(config.checkpoint):
        from learner.onnx_policy import OnnxPolicy

        return PolicyController(OnnxPolicy(config.checkpoint, config.training.torch_threads))
    import torch

    from learner.algorithms import make_algorithm
    from learner.replay import ReplayBuffer
    from learner.trainer import TrainingController, load_trained

    torch.set_num_threads(config.training.torch_threads)
    if config.checkpoint is not None:
        return PolicyController(GreedyPolicy(load_trained(config.checkpoint, config.training.device)))
    algorithm = make_algorithm(config.policy, config.algorithm, config.seed, config.training.device)
    space = algorithm.space
    replay = ReplayBuffer(algorithm.config.replay_capacity, space.action_shape, space.action_dtype)
    return TrainingController(
        algorithm,
        replay,
        name=config.policy,
        seed=config.seed,
        updates_per_env_tick=config.training.updates_per_env_tick,
        config_data=to_dict(config),
    )


def learn(config: ExperimentConfig, run_dir: Path, *, resume: bool = False,
          validate: Validator | None = None) -> dict:
    """Serve simulators until the plan is complete; returns the run's summary. With ``resume``
    the run continues from its last resume point (learner.resume). A run with
    ``training.stop_when`` validates its checkpoints with ``validate`` (learner.early_stop)."""
    if not resume:
        prepare_run_dir(run_dir)
    write_text_atomically(run_dir / CONFIG_FILE, dump_config(config))
    origin = provenance(to_dict(config))
    write_text_atomically(run_dir / PROVENANCE_FILE, json.dumps(origin, indent=2) + "\n")
    controller = make_controller(config)
    director = Director(config.episodes, config.seed)
    stats: Counter[str] = Counter()
    trainer = None if isinstance(controller, PolicyController) else controller
    events = EventWriter(run_dir)
    events.write("started", resume=resume, provenance=origin)
    journal = checkpointer = None
    if trainer is not None:
        from learner.replay_journal import ReplayJournal
        from learner.resume import RunCheckpointer

        if config.training.checkpoint_replay:
            journal = ReplayJournal(run_dir / REPLAY_DIR, trainer.replay)
        checkpointer = RunCheckpointer(run_dir, every=config.training.checkpoint_every_episodes,
                                       trainer=trainer, director=director, stats=stats,
                                       journal=journal, events=events,
                                       early_stop=_early_stop(config, run_dir, director, events, validate))
    first = 0
    if resume:
        from learner.resume import resume_run

        first = resume_run(run_dir, trainer=trainer, director=director, stats=stats,
                           journal=journal, events=events)
        if checkpointer is not None:
            checkpointer.resumed(first)
    server = LearnerServer(
        endpoints=_endpoints(config, run_dir, resume),
        run_id=config.name,
        world=config.world,
        director=director,
        controller=controller,
        records=_sinks(config, run_dir, controller, first),
        idle_timeout_s=config.idle_timeout_s,
        expected_sims=config.sims.processes,
        message_log=_message_log(config, run_dir, stats["resumes"]),
        curve=config.curve,
        stats=stats,
        events=events,
        on_episode_recorded=checkpointer.episode_recorded if checkpointer else None,
        batch_steps=config.batch_steps,
    )
    write_text_atomically(run_dir / ENDPOINT_FILE, server.endpoint + "\n")
    print(f"learner: serving {server.endpoint}, run directory {run_dir}"
          + (f", resumed after {first} episodes" if resume else ""), flush=True)
    try:
        server.serve()
    finally:
        _ignore_stop_signals()  # a second Ctrl-C or SIGTERM must not cut the records short
        server.close()
        server.records.close()
        server.write_stats(run_dir / STATS_FILE)
    summary = summarize(read_records(run_dir)) | {"provenance": origin}
    write_text_atomically(run_dir / SUMMARY_FILE, json.dumps(summary, indent=2) + "\n")
    return summary


def _early_stop(config: ExperimentConfig, run_dir: Path, director: Director, events: EventWriter,
                validate: Validator | None) -> EarlyStop | None:
    if config.training.stop_when is None:
        return None
    if validate is None:
        raise ValueError("training.stop_when: learn() was given no validate to judge checkpoints by")
    return EarlyStop(config, run_dir, director, events, validate)


def _sinks(config: ExperimentConfig, run_dir: Path, controller: Controller, first: int) -> Sinks:
    sinks: list = [RecordWriter(run_dir, controller.record_fields)]
    if config.progress_bar:
        sinks.append(ProgressSink(config.episodes.count, done=first))
    if not isinstance(controller, PolicyController) and config.training.tensorboard:
        sinks.append(TensorBoardSink(run_dir, first_episode=first))
    return Sinks(sinks)


def _endpoints(config: ExperimentConfig, run_dir: Path, resume: bool) -> tuple[str, ...]:
    """Where to bind. A resumed run whose config lets the system pick the port tries the port
    it had, so that simulators still trying to reach it rejoin (see sim_server.client)."""
    previous = run_dir / ENDPOINT_FILE
    if resume and previous.is_file():
        old = previous.read_text().strip()
        previous.unlink()  # the launcher waits for a fresh one
        if urlsplit(config.endpoint).port == 0 and old.startswith("tcp://"):
            return (old, config.endpoint)
    return (config.endpoint,)


def _message_log(config: ExperimentConfig, run_dir: Path, resumes: int) -> MessageLogWriter | None:
    """A resumed run logs to a new file beside the first (messages.resume-1.tlog, ...)."""
    if not config.message_log:
        return None
    name = MESSAGE_LOG_FILE
    if resumes:
        stem, _, suffix = MESSAGE_LOG_FILE.partition(".")
        name = f"{stem}.resume-{resumes}.{suffix}"
    header = {"role": "learner", "config": to_dict(config)}
    return MessageLogWriter(run_dir / name, header)


def _ignore_stop_signals() -> None:
    for number in (signal.SIGINT, signal.SIGTERM):
        signal.signal(number, signal.SIG_IGN)
