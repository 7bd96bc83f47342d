"""The `tether` command: every subcommand's arguments are parsed here and nowhere else."""

from __future__ import annotations

import argparse
import contextlib
import json
import signal
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

from learner.atomic import StorageError, write_text_atomically
from learner.checkpoint import is_onnx
from learner.config import ConfigError, ExperimentConfig, load_config, parse_yaml, resumed_config
from learner.run_dir import CONFIG_FILE, MESSAGE_LOG_FILE, new_run_dir
from protocol import scenarios
from protocol.log import MessageLogError
from protocol.messages import PROTOCOL_VERSIONS
from protocol.world import MAX_ATTACHED_ROBOTS
from tether.extras import extra_for
from tether.launch import LaunchError
from tether.lifetime import unwind_on_sigterm

# What a user's input can be refused with: each is reported as one line, never a traceback.
USER_ERRORS = (ConfigError, StorageError, MessageLogError, FileExistsError, FileNotFoundError,
               NotADirectoryError, IsADirectoryError)


class UsageError(ValueError):
    """A command-line value the command cannot use; the message names the option."""


class _Parser(argparse.ArgumentParser):
    """argparse that reports a bad argument in one line (with where to look), not the usage."""

    def error(self, message: str) -> None:  # type: ignore[override]
        self.exit(2, f"{self.prog}: {message} (see {self.prog} --help)\n")


def main(argv: list[str] | None = None) -> int:
    try:
        parser = _parser()  # its --scenario choices are the plug-ins' too
    except scenarios.PluginError as err:
        print(f"tether: {err}", file=sys.stderr)
        return 2
    args = parser.parse_args(argv)
    where = " ".join(["tether", args.command, *([args.replay_command]
                                                 if args.command == "replay" else [])])
    return guarded(where, lambda: args.func(args))


def guarded(where: str, command: Callable[[], int | None]) -> int:
    """Run ``command`` as a command of this program: SIGTERM and Ctrl-C unwind it, and a
    user's error is one line on stderr, named by ``where``; returns the exit status."""
    # SIGTERM unwinds like Ctrl-C: a learner closes its records, a launcher stops its children.
    unwind_on_sigterm()
    # Ctrl-C too, even when started from a shell that ignores SIGINT for background jobs.
    signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        return command() or 0
    except (*USER_ERRORS, UsageError) as err:
        print(f"{where}: {_one_line(err)}", file=sys.stderr)
        return 2
    except LaunchError as err:
        print(f"{where}: {_one_line(err)}", file=sys.stderr)
        return 1
    except ModuleNotFoundError as err:  # a simulator's install running a learner's command
        extra = extra_for(err.name)
        if extra is None:
            raise
        print(f"{where}: needs {err.name}, which this install lacks: pip install 'tether[{extra}]'",
              file=sys.stderr)
        return 2
    except OSError as err:  # a file the command reads or writes: name it, no traceback
        print(f"{where}: {err.filename or ''}: {err.strerror or err}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"{where}: interrupted", file=sys.stderr)
        return 130


def _one_line(err: BaseException) -> str:
    """The error's message on one line (a YAML error spans several)."""
    text = " ".join(str(err).split())
    if isinstance(err, OSError) and err.strerror and err.filename:
        text = f"{err.filename}: {err.strerror}"
    return text


def _parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="tether", description=__doc__)
    commands = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    learn = commands.add_parser("learn", help="run the learner server for one run directory")
    _config_options(learn)
    learn.set_defaults(func=_cmd_learn)

    sim = commands.add_parser("sim", help="run a simulator process that serves a learner")
    sim.add_argument("--endpoint", required=True, help="learner endpoint, e.g. tcp://127.0.0.1:5555")
    sim.add_argument("--envs", type=_count, default=1, help="environments stepped together")
    sim.add_argument("--name", help="name in the learner's records (default: sim-HOST-PID)")
    sim.add_argument("--message-log", help="write every message to this file")
    sim.add_argument("--reply-timeout", type=_seconds, default=60.0,
                     help="seconds to wait for the learner")
    sim.add_argument("--rejoin", type=_seconds, default=60.0,
                     help="seconds to keep trying to rejoin a lost learner (0: never)")
    sim.add_argument("--server-key", help="CURVE: the learner's public certificate (NAME.key)")
    sim.add_argument("--key", help="CURVE: this simulator's secret certificate (NAME.key_secret)")
    sim.add_argument("--protocol", type=int, choices=PROTOCOL_VERSIONS, default=PROTOCOL_VERSIONS[-1],
                     help="the newest protocol version to offer the learner (N offers 1 to N, as a "
                          "simulator from before version N+1; 1: version 1 only)")
    sim.set_defaults(func=_cmd_sim)

    conformance = commands.add_parser(
        "conformance", help="check a simulator against every rule of the protocol: play the "
        "learner's side of a scripted session, report each rule (docs/conformance.md)")
    conformance.add_argument("--bind", required=True, metavar="ENDPOINT",
                             help="where to wait for the simulator, e.g. tcp://127.0.0.1:5555 "
                                  "(port 0: any free port, printed)")
    conformance.add_argument("--timeout", type=_seconds, default=30.0, metavar="S",
                             help="seconds to wait for the simulator's Hello, and for each of its "
                                  "messages after that")
    conformance.add_argument("--json", type=Path, metavar="FILE", help="also write the report here")
    conformance.set_defaults(func=_cmd_conformance)

    keys = commands.add_parser("keys", help="make a CURVE key pair for a learner or simulator")
    keys.add_argument("folder", type=Path, help="where NAME.key and NAME.key_secret go")
    keys.add_argument("--name", required=True, help="e.g. learner, or the simulator's name")
    keys.set_defaults(func=_cmd_keys)

    run = commands.add_parser("run", help="start a learner and its simulators, wait for the end")
    _config_options(run)
    run.set_defaults(func=_cmd_run)

    evaluate = commands.add_parser("eval", help="run a policy on seeded test episodes, print JSON")
    evaluate.add_argument("--config", help="YAML config to start from (default: built-in)")
    evaluate.add_argument("--policy", type=_policy, default="baseline",
                          help="baseline, random, or onnx:FILE (an ONNX export, on onnxruntime)")
    evaluate.add_argument("--checkpoint", help="act greedily with a trained checkpoint (or its "
                                               "export) instead")
    evaluate.add_argument("--seed-stream", choices=["test", "validation"], default="test",
                          help="test: the 500 fixed test worlds; validation: model selection")
    evaluate.add_argument("--episodes", type=_count, default=100)
    evaluate.add_argument("--robots", type=int, default=4,
                          help=f"robots on the cylinder, 1 … {MAX_ATTACHED_ROBOTS}")
    evaluate.add_argument("--scenario", choices=scenarios.names(), default="open",
                          help=f"a plug-in's too, once ${scenarios.PLUGINS_ENV} names its module")
    evaluate.add_argument("--scenario-param", action="append", default=[], metavar="KEY=VALUE",
                          help="a parameter of the scenario, e.g. obstacles=2 (repeatable)")
    evaluate.add_argument("--obstacles", type=int, default=None, help="cylinders scenario: discs")
    evaluate.add_argument("--gate-opening", type=float, default=None, help="gate scenario: width, m")
    evaluate.add_argument("--failures", type=float, default=0.0, help="max share of robots failing")
    evaluate.add_argument("--seed", type=int, default=0, help="run seed (test seeds are fixed)")
    evaluate.add_argument("--sims", type=_count, default=1, help="simulator processes")
    evaluate.add_argument("--envs", type=_count, default=None, help="environments per simulator")
    evaluate.add_argument("--run-dir", type=Path,
                          help="the evaluation's run directory (default: runs/eval-TIME); it "
                               "keeps eval.json, the summary printed")
    evaluate.add_argument("--record", type=Path, metavar="DIR",
                          help="keep a message log of the test episodes in DIR/messages.tlog, "
                               "for `tether replay info|verify|render`")
    evaluate.add_argument("--record-episodes", type=_count, metavar="K",
                          help="with --record: log only the first K episodes (the same seeds, so "
                               "the same episodes) instead of all")
    evaluate.set_defaults(func=_cmd_eval)

    export = commands.add_parser("export", help="keep only what a trained model needs to act "
                                 "greedily: a small .pt for tether eval, or an ONNX graph")
    export.add_argument("model", type=Path, help="a training checkpoint (for onnx, an export too)")
    export.add_argument("--out", type=Path, required=True, help="the file to write (M.pt, M.onnx)")
    export.add_argument("--format", choices=["torch", "onnx"], default=None,
                        help="default: onnx for an --out ending in .onnx, else torch")
    export.set_defaults(func=_cmd_export)

    select = commands.add_parser("select", help="pick a run's best checkpoint on validation seeds")
    select.add_argument("run_dir", type=Path)
    select.add_argument("--episodes", type=_count, default=20, help="validation episodes each")
    select.add_argument("--every", type=_count, default=1, help="try every Nth checkpoint")
    select.add_argument("--last", type=_count, default=None,
                        help="try at most the N newest of those")
    select.set_defaults(func=_cmd_select)

    study = commands.add_parser("study", help="train, select and test every cell of a study, "
                                "then write its results, figures and report")
    study.add_argument("study", type=Path, nargs="?", help="study file (configs/studies/*.yaml)")
    study.add_argument("--out", type=Path, help="study directory: results, models, run dirs")
    study.add_argument("--only", action="append", metavar="PATTERN",
                       help="only the cells matching this shell pattern, e.g. 'ddqn-*' (repeatable)")
    study.add_argument("--retrain", action="append", metavar="PATTERN",
                       help="retire the cells matching this shell pattern to DIR/retired/ and "
                            "train them again: the study file may change what cells train with "
                            "(repeatable)")
    study.add_argument("--dry-run", action="store_true",
                       help="list the cells and test points with their estimated cost; run nothing")
    study.add_argument("--address", help="join this Ray cluster (auto, or HOST:PORT) instead of "
                                         "starting a local Ray")
    study.add_argument("--report", type=Path, metavar="DIR",
                       help="redraw DIR's results, figures and report; run nothing")
    study.set_defaults(func=_cmd_study)

    tune = commands.add_parser("tune", help="search hyperparameters on Optuna: real runs to the "
                               "validation target over several conditions, resumable")
    tune.add_argument("space", type=Path, nargs="?", help="search-space file (configs/tune/*.yaml)")
    tune.add_argument("--out", type=Path, help="search directory: the SQLite storage, trial runs, "
                                              "report.md")
    tune.add_argument("--storage", metavar="URL",
                      help="an Optuna RDB storage shared by searchers on several machines, e.g. "
                           "postgresql://HOST/DB (default: sqlite in --out)")
    tune.add_argument("--trials", type=_count, help="finished trials to reach (default: the "
                                                    "space's budget.trials)")
    tune.add_argument("--jobs", type=_count, default=1, help="trials side by side, each a searcher "
                                                             "process on the storage")
    tune.add_argument("--worker", type=_at_least(int, 0, "a whole number"), default=0,
                      help="this searcher's index among those sharing the storage (its sampler "
                           "seed); --jobs numbers its own")
    tune.add_argument("--report", type=Path, metavar="DIR",
                      help="write DIR/report.md (best trials, importances) from the storage; "
                           "run nothing")
    tune.set_defaults(func=_cmd_tune)

    plot = commands.add_parser("plot", help="draw learning curves of one or more run directories")
    plot.add_argument("run_dirs", type=Path, nargs="+")
    plot.add_argument("--out", type=Path, help="PNG file (default: RUN_DIR/curves.png)")
    plot.add_argument("--window", type=_count, default=50, help="episodes in the moving mean")
    plot.set_defaults(func=_cmd_plot)

    replay = commands.add_parser("replay", help="inspect, verify or render a message log")
    actions = replay.add_subparsers(dest="replay_command", required=True)
    info = actions.add_parser("info", help="what a log holds")
    info.add_argument("log", type=Path)
    info.set_defaults(func=_cmd_replay_info)
    verify = actions.add_parser("verify", help="re-simulate the log and compare bit for bit")
    verify.add_argument("log", type=Path)
    verify.set_defaults(func=_cmd_replay_verify)
    render = actions.add_parser("render", help="draw an episode: trajectories to a PNG, or an "
                                "animation to a GIF or MP4")
    render.add_argument("log", type=Path)
    render.add_argument("--episode", type=int, default=0, help="episode number in the log")
    render.add_argument("--out", type=Path, required=True,
                        help="F.png: the trajectories; F.gif or F.mp4 (needs ffmpeg): a video")
    render.add_argument("--every", type=_count, default=None, metavar="K",
                        help="video: ticks per frame (default: about 150 frames per episode)")
    render.add_argument("--fps", type=_count, default=None, help="video: frames per second (15)")
    render.set_defaults(func=_cmd_replay_render)
    return parser


def _at_least(convert: type, minimum: float, noun: str):
    """An argparse type: ``convert`` of the text, at least ``minimum``."""
    def parse(text: str):
        try:
            value = convert(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected {noun}, got {text!r}") from None
        if not value >= minimum:
            raise argparse.ArgumentTypeError(f"must be >= {minimum:g}, got {text}")
        return value
    return parse


_count = _at_least(int, 1, "a whole number")


def _policy(text: str) -> str:
    """An argparse type: a fixed policy's name, or onnx:FILE."""
    if text in ("baseline", "random") or (text.startswith("onnx:") and len(text) > len("onnx:")):
        return text
    raise argparse.ArgumentTypeError(f"expected baseline, random or onnx:FILE, got {text!r}")
_seconds = _at_least(float, 0.0, "seconds")


def _config_options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--config", help="YAML config (default: built-in defaults)")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                        help="override a config key, e.g. --set episodes.count=5 (repeatable)")
    parser.add_argument("--run-dir", type=Path, help="run directory (default: runs/NAME-TIME)")
    parser.add_argument("--resume", type=Path, metavar="RUN_DIR",
                        help="continue this run from its last resume point, with its own config "
                             "(--set episodes.count=N may extend it)")


def _overrides(pairs: list[str], option: str = "--set", prefix: str = "") -> dict[str, Any]:
    """Dotted config overrides from ``option``'s KEY=VALUE pairs, each key under ``prefix``."""
    overrides = {}
    for pair in pairs:
        key, sep, value = pair.partition("=")
        if not sep or not key:
            raise ConfigError(f"{option} expects KEY=VALUE, got {pair!r}")
        overrides[prefix + key.strip()] = parse_yaml(value)
    return overrides


def _load(args: argparse.Namespace) -> tuple[ExperimentConfig, Path]:
    if args.resume:
        if args.config or args.run_dir:
            raise ConfigError("--resume takes the run's own config and directory; "
                              "drop --config and --run-dir")
        return resumed_config(args.resume, _overrides(args.set)), args.resume
    config = load_config(args.config, _overrides(args.set))
    if args.run_dir is None:
        return config, new_run_dir(Path(config.runs_dir), config.name)
    _check_new_run_dir(args.run_dir, f", or continue it with --resume {args.run_dir}")
    return config, args.run_dir


def _check_new_run_dir(run_dir: Path, hint: str = "", option: str = "--run-dir") -> None:
    """Refuse, before any process starts, a run directory that cannot take a new run."""
    if run_dir.exists() and not run_dir.is_dir():
        raise NotADirectoryError(f"{run_dir} is a file, not a directory: choose another {option}")
    if (run_dir / CONFIG_FILE).exists():
        raise FileExistsError(f"{run_dir} already holds a run; choose another {option}{hint}")


def _cmd_learn(args: argparse.Namespace) -> int:
    from learner.checkpoint import CheckpointError
    from learner.run import learn
    from tether.evaluate import early_stop_validation

    config, run_dir = _load(args)
    try:
        summary = learn(config, run_dir, resume=bool(args.resume), validate=early_stop_validation)
    except CheckpointError as err:
        print(f"tether learn: {err}", file=sys.stderr)
        _record_failure(run_dir, err)
        return 2
    except StorageError as err:
        print(f"tether learn: {err}\n  the last resume point is intact: make room, then continue "
              f"with `tether learn --resume {run_dir}`", file=sys.stderr)
        _record_failure(run_dir, err)
        return 2
    print(f"learner: done, {json.dumps(summary)}", flush=True)
    return 0


def _record_failure(run_dir: Path, err: Exception) -> None:
    """A ``failed`` event in the run's events.jsonl, so whoever launched the learner (tether run,
    a study) can say why it stopped, not only its exit status."""
    from learner.records import EventWriter

    if run_dir.is_dir():
        with contextlib.suppress(OSError):  # a full disk may refuse it too: stderr has the reason
            events = EventWriter(run_dir)
            events.write("failed", error=str(err))
            events.close()


def _cmd_sim(args: argparse.Namespace) -> int:
    from sim_server.client import SimOptions, default_name, run_simulator

    scheme, sep, address = args.endpoint.partition("://")
    if not sep or scheme not in ("tcp", "ipc") or not address:
        raise UsageError(f"--endpoint must be tcp://HOST:PORT or ipc://PATH, got {args.endpoint!r}")

    options = SimOptions(endpoint=args.endpoint, name=args.name or default_name(), envs=args.envs,
                         reply_timeout_s=args.reply_timeout, rejoin_s=args.rejoin,
                         message_log=args.message_log,
                         server_certificate=args.server_key, certificate=args.key,
                         protocol_versions=tuple(v for v in PROTOCOL_VERSIONS if v <= args.protocol))
    return run_simulator(options)


def _cmd_conformance(args: argparse.Namespace) -> int:
    from tether.conformance.command import conformance_command
    from tether.conformance.session import BindError

    if args.json is not None and not args.json.parent.is_dir():
        raise UsageError(f"--json {args.json}: no folder {args.json.parent}")
    try:
        return conformance_command(args.bind, args.timeout, args.json)
    except BindError as err:
        raise UsageError(str(err)) from None


def _cmd_keys(args: argparse.Namespace) -> int:
    from protocol.security import make_certificate

    if args.folder.exists() and not args.folder.is_dir():
        raise NotADirectoryError(f"{args.folder} is a file, not a folder for the keys")
    if not args.name or Path(args.name).name != args.name or args.name.startswith("."):
        raise UsageError(f"--name must be a plain file name (no folders), got {args.name!r}")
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
    from tether.evaluate import EVAL_FILE, check_checkpoint, evaluate, record, same_outcomes

    if args.record_episodes is not None and args.record is None:
        raise UsageError("--record-episodes K needs --record DIR, where the log goes")
    policy, _, onnx_file = args.policy.partition(":")
    if onnx_file and args.checkpoint:
        raise UsageError("--policy onnx:FILE and --checkpoint each name the model: give one")
    if onnx_file and not is_onnx(onnx_file):
        raise UsageError(f"--policy onnx:{onnx_file}: expected a .onnx file")
    overrides = {
        "policy": "baseline" if onnx_file else policy,
        "seed": args.seed,
        "checkpoint": onnx_file or args.checkpoint,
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
    overrides.update(_overrides(args.scenario_param, "--scenario-param", "episodes.scenario_params."))
    # Refuse bad input before a learner and simulators start: the config, the directories,
    # the checkpoint.
    config = load_config(args.config, overrides)
    if args.run_dir is not None:
        _check_new_run_dir(args.run_dir)
    recorded = None if args.record is None else min(args.record_episodes or args.episodes,
                                                     args.episodes)
    if args.record is not None:
        _check_new_run_dir(args.record, option="--record")
        if (args.record / MESSAGE_LOG_FILE).exists():
            raise FileExistsError(f"{args.record / MESSAGE_LOG_FILE} exists; choose another --record")
        if args.run_dir is not None and args.record.resolve() == args.run_dir.resolve():
            raise UsageError("--record DIR must differ from the evaluation's --run-dir")
    if overrides["checkpoint"]:
        check_checkpoint(Path(overrides["checkpoint"]))
    run_dir = args.run_dir or new_run_dir(Path(config.runs_dir), "eval")
    if recorded == args.episodes:  # every episode: the evaluation itself keeps the log
        summary = evaluate(overrides, args.config, run_dir, log_dir=args.record)
    else:
        summary = evaluate(overrides, args.config, run_dir)
        if recorded:
            summary["log"] = str(record(overrides, args.config, args.record, recorded))
            summary["log_matches_eval"] = same_outcomes(args.record, run_dir)
    summary = {"run_dir": str(run_dir), **summary}
    text = json.dumps(summary, indent=2)
    write_text_atomically(run_dir / EVAL_FILE, text + "\n")
    print(text)
    print(f"tether eval: summary in {run_dir / EVAL_FILE}", file=sys.stderr)
    if "log" in summary:
        print(f"tether eval: message log of {recorded} episode{'s' * (recorded > 1)} in {summary['log']} "
              f"(tether replay render {summary['log']} --episode 0 --out episode.gif)",
              file=sys.stderr)
    return 0


def _cmd_export(args: argparse.Namespace) -> int:
    from learner.checkpoint import CheckpointError

    onnx = (args.format or ("onnx" if is_onnx(args.out) else "torch")) == "onnx"
    if onnx != is_onnx(args.out):
        raise UsageError(f"--out {args.out}: an ONNX export ends in .onnx, and only it does")
    if args.out.resolve() == args.model.resolve():
        raise UsageError("--out must differ from the model it exports")
    try:
        if onnx:
            from learner.onnx_export import export_onnx_file

            export_onnx_file(args.model, args.out)
        else:
            from learner.export import export_model

            export_model(args.model, args.out)
    except CheckpointError as err:
        raise ConfigError(str(err)) from None
    print(f"tether export: wrote {args.out} ({args.out.stat().st_size / 1024:.0f} KiB)")
    return 0


def _cmd_select(args: argparse.Namespace) -> int:
    from tether.evaluate import select_best

    print(json.dumps(select_best(args.run_dir, args.episodes, args.every, args.last), indent=2))
    return 0


def _cmd_study(args: argparse.Namespace) -> int:
    from tether.study.command import study_command

    return study_command(args.study, args.out, only=args.only, dry_run=args.dry_run,
                         address=args.address, report=args.report, retrain=args.retrain)


def _cmd_tune(args: argparse.Namespace) -> int:
    from tether.tune.command import tune_command

    return tune_command(args.space, args.out, storage=args.storage, trials=args.trials,
                        jobs=args.jobs, worker=args.worker, report=args.report)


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
    from sim_server.animate import VIDEO_SUFFIXES, VideoError, check_writer
    from tether.replay import render_episode

    suffix = args.out.suffix.lower()
    if suffix not in (".png", *VIDEO_SUFFIXES):
        raise UsageError(f"--out {args.out}: expected a .png, .gif or .mp4 file")
    if suffix == ".png" and (args.every or args.fps):
        raise UsageError("--every and --fps are for a video (--out F.gif or F.mp4)")
    try:
        if suffix != ".png":
            check_writer(args.out)  # before the log is read
        render_episode(args.log, args.episode, args.out, every=args.every, fps=args.fps)
    except VideoError as err:
        raise UsageError(str(err)) from None
    print(f"tether replay: wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
