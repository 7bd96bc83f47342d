"""The `tether` command: every subcommand's arguments are parsed here and nowhere else."""

from __future__ import annotations

import argparse
import json
import signal
import sys
import time
from pathlib import Path
from typing import Any

import yaml

from learner.atomic import StorageError
from learner.config import ConfigError, ExperimentConfig, load_config, resumed_config
from tether.launch import LaunchError


def main(argv: list[str] | None = None) -> int:
    parser = _parser()
    args = parser.parse_args(argv)
    # SIGTERM unwinds like Ctrl-C: a learner closes its records, a launcher stops its children.
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(143))
    # Ctrl-C too, even when started from a shell that ignores SIGINT for background jobs.
    signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        return args.func(args) or 0
    except (ConfigError, StorageError, FileExistsError, FileNotFoundError) as err:
        print(f"tether: {err}", file=sys.stderr)
        return 2
    except LaunchError as err:
        print(f"tether {args.command}: {err}", file=sys.stderr)
        return 1
    except OSError as err:  # a file the command reads or writes: name it, no traceback
        print(f"tether {args.command}: {err.filename or ''}: {err.strerror or err}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("tether: interrupted", file=sys.stderr)
        return 130


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="tether", description=__doc__)
    commands = parser.add_subparsers(dest="command", required=True)

    learn = commands.add_parser("learn", help="run the learner server for one run directory")
    _config_options(learn)
    learn.set_defaults(func=_cmd_learn)

    sim = commands.add_parser("sim", help="run a simulator process that serves a learner")
    sim.add_argument("--endpoint", required=True, help="learner endpoint, e.g. tcp://127.0.0.1:5555")
    sim.add_argument("--envs", type=int, default=1, help="environments stepped together")
    sim.add_argument("--name", help="name in the learner's records (default: sim-HOST-PID)")
    sim.add_argument("--message-log", help="write every message to this file")
    sim.add_argument("--reply-timeout", type=float, default=60.0, help="seconds to wait for the learner")
    sim.add_argument("--rejoin", type=float, default=60.0,
                     help="seconds to keep trying to rejoin a lost learner (0: never)")
    sim.add_argument("--server-key", help="CURVE: the learner's public certificate (NAME.key)")
    sim.add_argument("--key", help="CURVE: this simulator's secret certificate (NAME.key_secret)")
    sim.set_defaults(func=_cmd_sim)

    keys = commands.add_parser("keys", help="make a CURVE key pair for a learner or simulator")
    keys.add_argument("folder", type=Path, help="where NAME.key and NAME.key_secret go")
    keys.add_argument("--name", required=True, help="e.g. learner, or the simulator's name")
    keys.set_defaults(func=_cmd_keys)

    run = commands.add_parser("run", help="start a learner and its simulators, wait for the end")
    _config_options(run)
    run.set_defaults(func=_cmd_run)

    evaluate = commands.add_parser("eval", help="run a policy on seeded test episodes, print JSON")
    evaluate.add_argument("--config", help="YAML config to start from (default: built-in)")
    evaluate.add_argument("--policy", choices=["baseline", "random"], default="baseline")
    evaluate.add_argument("--checkpoint", help="act greedily with a trained checkpoint instead")
    evaluate.add_argument("--seed-stream", choices=["test", "validation"], default="test",
                          help="test: the 500 fixed test worlds; validation: model selection")
    evaluate.add_argument("--episodes", type=int, default=100)
    evaluate.add_argument("--robots", type=int, default=4)
    evaluate.add_argument("--scenario", choices=["open", "cylinders", "gate"], default="open")
    evaluate.add_argument("--obstacles", type=int, default=None, help="cylinders scenario: discs")
    evaluate.add_argument("--gate-opening", type=float, default=None, help="gate scenario: width, m")
    evaluate.add_argument("--failures", type=float, default=0.0, help="max share of robots failing")
    evaluate.add_argument("--seed", type=int, default=0, help="run seed (test seeds are fixed)")
    evaluate.add_argument("--sims", type=int, default=1, help="simulator processes")
    evaluate.add_argument("--envs", type=int, default=None, help="environments per simulator")
    evaluate.add_argument("--run-dir", type=Path, help="keep the evaluation's run directory here")
    evaluate.set_defaults(func=_cmd_eval)

    select = commands.add_parser("select", help="pick a run's best checkpoint on validation seeds")
    select.add_argument("run_dir", type=Path)
    select.add_argument("--episodes", type=int, default=20, help="validation episodes each")
    select.add_argument("--every", type=int, default=1, help="try every Nth checkpoint")
    select.add_argument("--last", type=int, default=None, help="try at most the N newest of those")
    select.set_defaults(func=_cmd_select)

    study = commands.add_parser("study", help="train, select and test every cell of a study, "
                                "then write its results, figures and report")
    study.add_argument("study", type=Path, nargs="?", help="study file (configs/studies/*.yaml)")
    study.add_argument("--out", type=Path, help="study directory: results, models, run dirs")
    study.add_argument("--only", action="append", metavar="PATTERN",
                       help="only the cells matching this shell pattern, e.g. 'ddqn-*' (repeatable)")
    study.add_argument("--dry-run", action="store_true",
                       help="list the cells and test points with their estimated cost; run nothing")
    study.add_argument("--address", help="join this Ray cluster (auto, or HOST:PORT) instead of "
                                         "starting a local Ray")
    study.add_argument("--report", type=Path, metavar="DIR",
                       help="redraw DIR's results, figures and report; run nothing")
    study.set_defaults(func=_cmd_study)

    plot = commands.add_parser("plot", help="draw learning curves of one or more run directories")
    plot.add_argument("run_dirs", type=Path, nargs="+")
    plot.add_argument("--out", type=Path, help="PNG file (default: RUN_DIR/curves.png)")
    plot.add_argument("--window", type=int, default=50, help="episodes in the moving mean")
    plot.set_defaults(func=_cmd_plot)

    replay = commands.add_parser("replay", help="inspect, verify or render a message log")
    actions = replay.add_subparsers(dest="replay_command", required=True)
    info = actions.add_parser("info", help="what a log holds")
    info.add_argument("log", type=Path)
    info.set_defaults(func=_cmd_replay_info)
    verify = actions.add_parser("verify", help="re-simulate the log and compare bit for bit")
    verify.add_argument("log", type=Path)
    verify.set_defaults(func=_cmd_replay_verify)
    render = actions.add_parser("render", help="draw an episode's trajectories to a PNG")
    render.add_argument("log", type=Path)
    render.add_argument("--episode", type=int, default=0, help="episode number in the log")
    render.add_argument("--out", type=Path, required=True, help="PNG file to write")
    render.set_defaults(func=_cmd_replay_render)
    return parser


def _config_options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--config", help="YAML config (default: built-in defaults)")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                        help="override a config key, e.g. --set episodes.count=5 (repeatable)")
    parser.add_argument("--run-dir", type=Path, help="run directory (default: runs/NAME-TIME)")
    parser.add_argument("--resume", type=Path, metavar="RUN_DIR",
                        help="continue this run from its last resume point, with its own config "
                             "(--set episodes.count=N may extend it)")


def _overrides(pairs: list[str]) -> dict[str, Any]:
    overrides = {}
    for pair in pairs:
        key, sep, value = pair.partition("=")
        if not sep or not key:
            raise ConfigError(f"--set expects KEY=VALUE, got {pair!r}")
        overrides[key.strip()] = yaml.safe_load(value)
    return overrides


def _load(args: argparse.Namespace) -> tuple[ExperimentConfig, Path]:
    if args.resume:
        if args.config or args.run_dir:
            raise ConfigError("--resume takes the run's own config and directory; "
                              "drop --config and --run-dir")
        return resumed_config(args.resume, _overrides(args.set)), args.resume
    config = load_config(args.config, _overrides(args.set))
    run_dir = args.run_dir or Path(config.runs_dir) / f"{config.name}-{time.strftime('%Y%m%d-%H%M%S')}"
    return config, run_dir


def _cmd_learn(args: argparse.Namespace) -> int:
    from learner.checkpoint import CheckpointError
    from learner.run import learn

    config, run_dir = _load(args)
    try:
        summary = learn(config, run_dir, resume=bool(args.resume))
    except CheckpointError as err:
        print(f"tether learn: {err}", file=sys.stderr)
        return 2
    except StorageError as err:
        print(f"tether learn: {err}\n  the last resume point is intact: make room, then continue "
              f"with `tether learn --resume {run_dir}`", file=sys.stderr)
        return 2
    print(f"learner: done, {json.dumps(summary)}", flush=True)
    return 0


def _cmd_sim(args: argparse.Namespace) -> int:
    from sim_server.client import SimOptions, default_name, run_simulator

    options = SimOptions(endpoint=args.endpoint, name=args.name or default_name(), envs=args.envs,
                         reply_timeout_s=args.reply_timeout, rejoin_s=args.rejoin,
                         message_log=args.message_log,
                         server_certificate=args.server_key, certificate=args.key)
    return run_simulator(options)


def _cmd_keys(args: argparse.Namespace) -> int:
    from protocol.security import make_certificate

    public, secret = make_certificate(args.folder, args.name)
    print(f"tether keys: public certificate {public} (share it), secret {secret} (keep it)")
    return 0


def _cmd_run(args: argparse.Namespace) -> int:
    from tether.launch import run_experiment

    config, run_dir = _load(args)
    run_experiment(args.config, _overrides(args.set), run_dir, resume=bool(args.resume))
    print(f"tether run: finished, results in {run_dir}", file=sys.stderr)
    return 0


def _cmd_eval(args: argparse.Namespace) -> int:
    from tether.evaluate import evaluate

    overrides = {
        "policy": args.policy,
        "seed": args.seed,
        "checkpoint": args.checkpoint,
        "episodes.count": args.episodes,
        "episodes.robots": args.robots,
        "episodes.scenario": args.scenario,
        "episodes.failure_max_fraction": args.failures,
        "episodes.seed_stream": args.seed_stream,
        "sims.processes": args.sims,
    }
    if args.envs is not None:
        overrides["sims.envs"] = args.envs
    if args.obstacles is not None:
        overrides["episodes.obstacles"] = args.obstacles
    if args.gate_opening is not None:
        overrides["episodes.gate_opening_m"] = args.gate_opening
    print(json.dumps(evaluate(overrides, args.config, args.run_dir), indent=2))
    return 0


def _cmd_select(args: argparse.Namespace) -> int:
    from tether.evaluate import select_best

    print(json.dumps(select_best(args.run_dir, args.episodes, args.every, args.last), indent=2))
    return 0


def _cmd_study(args: argparse.Namespace) -> int:
    from tether.study.command import study_command

    return study_command(args.study, args.out, only=args.only, dry_run=args.dry_run,
                         address=args.address, report=args.report)


def _cmd_plot(args: argparse.Namespace) -> int:
    from tether.plot import plot_run

    out = args.out or args.run_dirs[0] / "curves.png"
    plot_run(args.run_dirs, out, args.window)
    print(f"tether plot: wrote {out}")
    return 0


def _cmd_replay_info(args: argparse.Namespace) -> int:
    from tether.replay import describe

    print(json.dumps(describe(args.log), indent=2))
    return 0


def _cmd_replay_verify(args: argparse.Namespace) -> int:
    from tether.replay import verify

    report = verify(args.log)
    print(json.dumps(report.as_dict(), indent=2))
    return 0 if report.ok else 1


def _cmd_replay_render(args: argparse.Namespace) -> int:
    from tether.replay import render_episode

    render_episode(args.log, args.episode, args.out)
    print(f"tether replay: wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
