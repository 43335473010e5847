"""The ``bimanual-gym`` command: collect, replay, export and inspect teleop sessions; train and
evaluate behaviour cloning on the exported datasets.

bimanual-gym collect --episodes 5 --out sessions/pick        scripted demonstrations
bimanual-gym replay sessions/pick --episode 0                 re-run, check it is exact
bimanual-gym export sessions/pick --root datasets/pick        LeRobot v3.0 dataset
bimanual-gym inspect sessions/pick                            what a session holds
bimanual-gym inspect datasets/pick --plot plots --rerun pick.rrd   figures, a Rerun file
bimanual-gym train datasets/pick --out runs/bc                behaviour cloning, evaluated
bimanual-gym evaluate runs/bc/best                            seeded rollouts of a policy
bimanual-gym calibrate --env bimanual_gym/CapRemoval-v0 --source lsl --out subject.json
                                                              cued poses → the user's calibration
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
from collections.abc import Sequence
from pathlib import Path

import numpy as np


class CliError(Exception):
    """A user-facing error: printed as one line, exit status 1."""


def _progress(iterable, total: int, desc: str):
    try:
        from tqdm import tqdm
    except ImportError:  # no [viz] extra: plain lines on stderr

        def plain():
            for i, item in enumerate(iterable):
                print(f"{desc}: {i + 1}/{total}", file=sys.stderr)
                yield item

        return plain()
    return tqdm(iterable, total=total, desc=desc, unit="ep", file=sys.stderr)


def _check_env_id(env_id: str) -> None:
    import bimanual_gym

    if env_id not in bimanual_gym.env_ids():
        raise CliError(f"unknown env {env_id!r}; available: {', '.join(bimanual_gym.env_ids())}")


def _open_source(spec: str, args: argparse.Namespace | None, env):
    """A channel source for ``env`` from ``--source``: a CSV / NPZ recording, a BVH file
    (converted for the env's interface), ``lsl`` (the env's streams), ``gamepad`` or
    ``spacemouse``."""
    from bimanual_gym import inputs

    kind, _, arg = spec.partition(":")
    names = env.unwrapped.action_names
    max_age = getattr(args, "max_age", inputs.source.DEFAULT_MAX_AGE_S)
    if kind in ("csv", "npz", "bvh") and not arg:
        raise CliError(f"--source {kind}: needs a file, e.g. {kind}:session.{kind}")
    if kind in ("csv", "npz"):
        _require_file(
            Path(arg),
            f"--source {spec}",
            f"a {kind.upper()} channel recording (columns: time and the env's channel names; "
            "docs/inputs.md)",
        )
        return inputs.RecordingSource(
            arg,
            max_age_s=max_age,
            raw_emg=getattr(args, "raw_emg", False),
            ignore_unknown=getattr(args, "ignore_unknown_columns", False),
        )
    if kind == "bvh":
        from bimanual_gym.inputs import bvh

        _require_file(Path(arg), f"--source {spec}", "a BVH motion-capture file (docs/inputs.md)")
        if bvh.converter_for(names) is None:
            envs = _envs_taking(bvh.converter_for)
            raise CliError(f"--source bvh: no BVH converter for {env.spec.id}; {envs}")
        try:
            motion = bvh.read_bvh(arg)
            recording = bvh.bvh_recording(motion, names, unit_m=getattr(args, "bvh_unit", 0.01))
        except ValueError as exc:
            raise CliError(f"--source {spec}: {exc}") from None
        return inputs.RecordingSource(recording, max_age_s=max_age)
    if kind == "lsl":
        from bimanual_gym.inputs.lsl_sets import lsl_streams_for

        streams = lsl_streams_for(names, arg)
        if streams is None:
            envs = _envs_taking(lsl_streams_for)
            raise CliError(f"--source lsl: no LSL streams for {env.spec.id}; {envs}")
        return inputs.LslSource(streams, env.unwrapped.interface.layout)
    if kind == "gamepad":
        return inputs.gamepad_source(int(arg or 0))
    if kind == "spacemouse":
        return inputs.spacemouse_source()
    if kind == "webcam":  # MediaPipe on an OpenCV camera: ShelfBricks' Kinect channels
        from bimanual_gym.inputs.webcam import webcam_source

        if not max_age > 0.0:
            raise CliError(f"--source webcam: --max-age must be > 0 s, got {max_age:g}")
        return webcam_source(int(arg) if arg.isdigit() else arg or 0, max_age_s=max_age)
    raise CliError(
        f"unknown source {spec!r}; sources: scripted, csv:FILE, npz:FILE, bvh:FILE, "
        "lsl[:raw|envelope], gamepad[:INDEX], spacemouse, webcam[:INDEX|URL]"
    )


# The sources calibrate reads a person from (collect's others are the simulated operator or
# devices no calibration plan reads).
CALIBRATION_SOURCES = ("csv", "npz", "bvh", "lsl")


def _envs_taking(chooser) -> str:
    """The registered envs for whose action channels ``chooser`` (the BVH converter or the
    LSL streams, chosen by the channels) finds something."""
    import gymnasium as gym

    import bimanual_gym

    envs = []
    for env_id in bimanual_gym.env_ids():
        env = gym.make(env_id)
        if chooser(env.unwrapped.action_names) is not None:
            envs.append(env_id)
        env.close()
    return f"envs with one: {', '.join(envs)}"


def _collect_from_source(args: argparse.Namespace, env, source) -> int:
    from bimanual_gym.inputs import drive

    first = env.next_index
    try:
        for i in range(args.episodes):
            drive(env, source, seconds=args.seconds, seed=args.seed + first + i)
            env.end_episode()
    except KeyboardInterrupt:
        env.discard_episode()
        env.close()
        source.close()
        print(
            f"interrupted: {env.next_index - first} new episode(s) saved in {args.out}",
            file=sys.stderr,
        )
        return 130
    env.close()
    source.close()
    print(f"{args.episodes} episode(s) recorded from {args.source} in {args.out}")
    return 0


def _require_file(path: Path, option: str, expected: str) -> None:
    """A file the user named must exist: say which and what it should have been."""
    if not path.is_file():
        what = "is a folder" if path.is_dir() else "does not exist"
        raise CliError(f"{option}: {path} {what}; expected {expected}")


def _require_recording(path: Path) -> None:
    """``replay`` / ``inspect`` / ``export`` take a session folder (or an exported dataset)."""
    if not path.exists():
        raise CliError(
            f"{path} does not exist; expected a session folder (with session.json, from "
            "'bimanual-gym collect') or a LeRobot dataset exported by 'bimanual-gym export'"
        )


def _env_kwargs(path: Path | None, env_id: str) -> dict:
    """``--env-kwargs``: gym.make keyword arguments from a JSON file (see
    :func:`bimanual_gym.demos.serialize.save_env_kwargs`), checked against the env's factory."""
    if path is None:
        return {}
    import inspect

    import gymnasium as gym
    from gymnasium.envs.registration import load_env_creator

    from bimanual_gym.demos.serialize import load_env_kwargs

    _require_file(
        path,
        "--env-kwargs",
        "a JSON file of gym.make keyword arguments (written by "
        "bimanual_gym.demos.serialize.save_env_kwargs)",
    )
    try:
        kwargs = load_env_kwargs(path)
    except json.JSONDecodeError as exc:
        raise CliError(f"--env-kwargs {path}: not JSON ({exc})") from None
    entry = gym.spec(env_id).entry_point
    factory = load_env_creator(entry) if isinstance(entry, str) else entry
    valid = [*inspect.signature(factory).parameters, "max_episode_steps"]
    unknown = sorted(set(kwargs) - set(valid))
    if unknown:
        raise CliError(
            f"--env-kwargs {path}: {env_id} takes no {', '.join(unknown)}; "
            f"it takes {', '.join(valid)}"
        )
    if "operator" in valid and "operator" not in kwargs:
        print(
            f"bimanual-gym: note: {path} has no 'operator': the interface keeps its defaults "
            "(calibrated for the simulated subject; `bimanual-gym calibrate` fits a person)",
            file=sys.stderr,
        )
    return kwargs


def cmd_collect(args: argparse.Namespace) -> int:
    """Record into ``args.out``; a folder this run created is removed again when the run fails
    before it saved an episode or a complete shard (a wrong source, a missing device)."""
    created = not args.out.exists()
    try:
        return _collect(args)
    except BaseException:
        kept = [*args.out.glob("episode_*.npz"), *args.out.glob(".collect/shard_*/shard.json")]
        if created and args.out.is_dir() and not kept:  # nothing recorded, nothing to resume
            shutil.rmtree(args.out)
        raise


def _collect(args: argparse.Namespace) -> int:
    from bimanual_gym.demos.recording import SessionRecorder
    from bimanual_gym.demos.scripted import (
        STRATEGIES,
        default_strategy,
        make_env,
    )

    _check_env_id(args.env)
    args.strategy = args.strategy or default_strategy(args.env)
    if args.strategy not in STRATEGIES:
        raise CliError(f"unknown strategy {args.strategy!r}; strategies: {', '.join(STRATEGIES)}")
    kind = STRATEGIES[args.strategy].interface
    if kind != STRATEGIES[default_strategy(args.env)].interface:
        valid = [n for n, s in STRATEGIES.items() if s.interface != kind]
        raise CliError(f"strategy {args.strategy!r} does not apply to {args.env}; use {valid}")
    env_kwargs = _env_kwargs(args.env_kwargs, args.env)
    if args.source == "scripted":
        return _collect_scripted(args, env_kwargs)
    if args.workers != 1 or args.ray_address is not None or args.dataset is not None:
        raise CliError("--workers, --ray-address and --dataset are for --source scripted")
    env = make_env(args.env, None, args.strategy, **env_kwargs)
    try:
        source = _open_source(args.source, args, env)
    except BaseException:
        env.close()
        raise
    env = SessionRecorder(
        env,
        args.out,
        camera=args.camera,
        width=args.width,
        height=args.height,
    )
    return _collect_from_source(args, env, source)


def _collect_scripted(args: argparse.Namespace, env_kwargs: dict) -> int:
    """The simulated operator's episodes in shards on the runner (demos/collect.py)."""
    from bimanual_gym import runner
    from bimanual_gym.demos import collect

    plan = collect.CollectPlan(
        env_id=args.env,
        episodes=args.episodes,
        seed=args.seed,
        strategy=args.strategy,
        env_kwargs=env_kwargs,
        camera=args.camera,
        width=args.width,
        height=args.height,
        shard_episodes=args.shard_episodes,
        dataset=args.dataset,
        repo_id=args.repo_id,
        float_dtype=args.dtype,
    )
    partial = args.out / collect.STAGING / "results.jsonl"
    config = runner.config_from_args(args, "collect", partial=partial)
    try:
        result = collect.collect(plan, args.out, config)
    except KeyboardInterrupt:
        print(
            f"interrupted: the complete shards are kept in {args.out / collect.STAGING} (the "
            f"episodes in progress were discarded); rerun the same command to resume",
            file=sys.stderr,
        )
        return 130
    print(collect.summary(result))
    return 1 if runner.failures(result.jobs) or result.failures else 0


def cmd_replay(args: argparse.Namespace) -> int:
    """Replay a session's or an exported dataset's episodes; exit 1 unless all are bit-exact."""
    _require_recording(args.session)
    if (args.session / "meta" / "bimanual_gym.json").exists():
        from bimanual_gym.demos import lerobot_export

        n = len(lerobot_export.export_metadata(args.session)["episodes"])

        def trajectories(i: int) -> tuple[np.ndarray, np.ndarray]:
            return lerobot_export.replay_dataset_episode(args.session, i)  # qpos only
    else:
        from bimanual_gym.demos.recording import episode_paths, replay

        n = len(episode_paths(args.session))

        def trajectories(i: int) -> tuple[np.ndarray, np.ndarray]:
            recorded, replayed = replay(args.session, i)
            keys = ("qpos", "qvel", "observation")
            return (np.hstack([recorded[k] for k in keys]), np.hstack([replayed[k] for k in keys]))

    if n == 0:
        raise CliError(f"no episodes in {args.session}")
    indices = range(n) if args.episode is None else [args.episode]
    exact = True
    for i in indices:
        if not 0 <= i < n:
            raise CliError(f"episode {i} not in {args.session} (0..{n - 1})")
        recorded, replayed = trajectories(i)
        same = np.array_equal(recorded, replayed)
        exact &= same
        dev = float(np.max(np.abs(recorded - replayed)))
        print(
            f"episode {i}: {len(recorded) - 1} steps, "
            f"{'bit-exact' if same else f'differs (max deviation {dev:.3g})'}"
        )
    return 0 if exact else 1


def cmd_export(args: argparse.Namespace) -> int:
    from bimanual_gym.demos import lerobot_export

    _require_recording(args.session)
    try:
        path = lerobot_export.export_session(
            args.session,
            repo_id=args.repo_id,
            root=args.root,
            overwrite=args.overwrite,
            float_dtype=args.dtype,
        )
    except lerobot_export.DatasetExistsError as exc:
        raise CliError(f"{exc.root} already exists: pass --overwrite to replace it") from None
    print(f"LeRobot dataset written to {path}")
    return 0


def cmd_inspect(args: argparse.Namespace) -> int:
    """Summarise a session or a dataset; ``--plot`` / ``--rerun`` write what to look at."""
    from bimanual_gym.demos import views

    _require_recording(args.session)
    recording = views.open_recording(args.session)
    print(views.summary(recording))
    if args.episode is not None and not 0 <= args.episode < len(recording):
        raise CliError(f"episode {args.episode} not in {args.session} (0..{len(recording) - 1})")
    indices = range(len(recording)) if args.episode is None else [args.episode]
    if not indices and (args.plot is not None or args.rerun is not None):
        raise CliError(f"no episodes in {args.session}: nothing to plot or log")
    if args.plot is not None:
        for i in _progress(indices, len(indices), "plot"):
            path = views.episode_figure(recording, i, args.plot / f"episode_{i:06d}.png")
        print(f"figures   {len(indices)} in {args.plot} (last: {path.name})")
    if args.rerun is not None:
        path = views.write_rerun(recording, args.rerun, indices)
        print(f"rerun     {path} (open it with: rerun {path})")
    return 0


class _HelpFormatter(argparse.RawDescriptionHelpFormatter, argparse.ArgumentDefaultsHelpFormatter):
    """The usage examples as written, and every optional option's default in its help."""

    def _get_help_string(self, action: argparse.Action) -> str:
        if action.required or not action.option_strings or action.default is argparse.SUPPRESS:
            return action.help or ""
        default = "none" if action.default is None else "%(default)s"
        return f"{action.help} (default: {default})"


def cmd_train(args: argparse.Namespace) -> int:
    import dataclasses

    from bimanual_gym.learning import policies, train

    model = {
        "mlp": lambda: policies.MlpConfig(
            history=args.history, hidden=args.hidden, clock=args.clock
        ),
        "act": lambda: policies.ActConfig(
            chunk_size=args.chunk_size,
            n_action_steps=min(args.chunk_size, args.n_action_steps),
        ),
    }[args.policy]()
    if args.lr is not None:
        model = dataclasses.replace(model, lr=args.lr)
    config = train.TrainConfig(
        policy=args.policy,
        target=args.target,
        fixed_stiffness=args.fixed_stiffness,
        steps=args.steps,
        minutes=args.minutes,
        eval_every=args.eval_every,
        val_episodes=args.val_episodes,
        test_episodes=args.episodes,
        max_demos=args.max_demos,
        keep_idle_start=args.keep_idle_start,
        seed=args.seed,
        task_options=_task_options(args.task_option),
    )
    train.train(args.dataset, args.out, config, model)
    print(f"checkpoints, curve and results in {args.out}")
    return 0


def cmd_evaluate(args: argparse.Namespace) -> int:
    from bimanual_gym import runner
    from bimanual_gym.learning import evaluate, train

    partial = None if args.out is None else args.out / "episodes.jsonl"
    if args.out is not None:
        args.out.mkdir(parents=True, exist_ok=True)
    if partial is not None and partial.exists():
        partial.unlink()  # this run's episodes, as they finish
    rows = evaluate.evaluate_checkpoints(
        args.checkpoints,
        args.episodes,
        args.seed,
        runner.config_from_args(args, "evaluate", partial=partial),
        task_options=_task_options(args.task_option),
    )
    table = evaluate.results_table(rows, train.table_metrics(rows[0]))
    print(table)
    for row in rows:
        for e in row["errors"]:
            last = e["error"].strip().splitlines()[-1]
            print(f"raised: {row['checkpoint']} seed {e['seed']}: {last}", file=sys.stderr)
    if args.out is not None:
        (args.out / "results.md").write_text(table + "\n")
        (args.out / "results.json").write_text(json.dumps(rows, indent=1))
    return 0


def _task_options(pairs: list[str]) -> dict[str, object]:
    """``--task-option KEY=VALUE`` pairs; a value is read as JSON (numbers, true, lists), else
    kept as text."""
    out: dict[str, object] = {}
    for pair in pairs:
        key, sep, value = pair.partition("=")
        if not sep or not key:
            raise CliError(f"--task-option takes KEY=VALUE, got {pair!r}")
        try:
            out[key] = json.loads(value)
        except json.JSONDecodeError:
            out[key] = value
    return out


def cmd_calibrate(args: argparse.Namespace) -> int:
    """Cue the operator through the env's calibration poses, fit, write the env kwargs
    (inputs/calibration.py); when a pose was not held no calibration is written (``--record``'s
    frames are, to look at or to replay)."""
    import gymnasium as gym

    from bimanual_gym.demos.serialize import save_env_kwargs
    from bimanual_gym.inputs.calibration import CueSchedule, plan_for, read_cued_session
    from bimanual_gym.inputs.recording import write_channels

    _check_env_id(args.env)
    kind = args.source.partition(":")[0]
    if kind not in CALIBRATION_SOURCES:
        raise CliError(
            f"calibrate --source {args.source}: calibrate reads a person, from a recorded or "
            "live source of the env's channels: csv:FILE, npz:FILE (a recorded cued session), "
            "bvh:FILE or lsl[:raw|envelope]"
        )
    env = gym.make(args.env)
    try:
        plan = plan_for(env)  # an env without a guided calibration fails before a source opens
        schedule = CueSchedule(countdown_s=args.countdown, hold_s=args.hold, settle_s=args.settle)
        source = _open_source(args.source, args, env)
        try:
            holds, frames = read_cued_session(env, source, schedule)
        finally:
            source.close()
    finally:
        env.close()
    if args.record is not None:  # also when the fit below refuses the session: what was read
        write_channels(args.record, frames)
    result = plan.fit(holds, frames.names)
    print("\n".join(result.report))
    save_env_kwargs(args.out, **result.env_kwargs)
    print(
        f"calibration written to {args.out}: bimanual-gym collect --env {args.env} "
        f"--env-kwargs {args.out} ..."
    )
    return 0


def _add_learning_commands(sub) -> None:
    p = sub.add_parser(
        "train",
        formatter_class=_HelpFormatter,
        help="behaviour cloning from an exported dataset",
        description="Train a policy on a dataset `export` wrote (lerobot's LeRobotDataset), "
        "pick the checkpoint by validation rollouts, evaluate it on --episodes seeded "
        "episodes; writes checkpoints, curve.csv, learning_curve.png, results.md/json into "
        "--out. Needs the [lerobot] extra.",
    )
    p.add_argument("dataset", type=Path, help="LeRobot dataset root (bimanual-gym export)")
    p.add_argument("--out", type=Path, required=True, help="folder for checkpoints and results")
    p.add_argument(
        "--policy",
        choices=("mlp", "act"),
        default="mlp",
        help="mlp: our torch baseline; act: LeRobot's ACT (state-based)",
    )
    p.add_argument(
        "--target",
        choices=("autonomy", "operator"),
        default="autonomy",
        help="autonomy: the robot references at the autonomy hook (next.arm_targets); "
        "operator: the operator channels (action)",
    )
    p.add_argument(
        "--fixed-stiffness",
        action="store_true",
        help="autonomy target: K fixed at the demonstrations' mean, only the pose learned",
    )
    p.add_argument("--steps", type=int, default=20_000, help="optimisation steps at most")
    p.add_argument(
        "--minutes", type=float, default=None, help="training time budget [min]; none: --steps only"
    )
    p.add_argument("--eval-every", type=int, default=2_000, help="steps between checkpoints")
    p.add_argument("--val-episodes", type=int, default=10, help="rollouts per checkpoint")
    p.add_argument("--episodes", type=int, default=100, help="test episodes of the best one")
    p.add_argument(
        "--max-demos", type=int, default=None, help="use the first N demonstrations; none: all"
    )
    p.add_argument(
        "--keep-idle-start",
        action="store_true",
        help="autonomy target: keep each demonstration's frames before the operator's first "
        "command (dropped by default: a robot policy has no reaction time to imitate)",
    )
    p.add_argument("--lr", type=float, default=None, help="learning rate; none: the model's")
    p.add_argument("--history", type=int, default=1, help="mlp: observations it sees")
    p.add_argument("--hidden", type=int, default=256, help="mlp: hidden width")
    p.add_argument(
        "--clock",
        action="store_true",
        help="mlp: also sees the time since reset (over the longest demonstration's)",
    )
    p.add_argument("--chunk-size", type=int, default=20, help="act: action chunk length")
    p.add_argument(
        "--n-action-steps",
        type=int,
        default=10,
        help="act: steps of each chunk executed before it replans (at most --chunk-size)",
    )
    p.add_argument("--seed", type=int, default=0, help="training and validation seed")
    _task_option_argument(p, "the validation and test episodes")
    p.set_defaults(func=cmd_train)

    p = sub.add_parser(
        "evaluate",
        formatter_class=_HelpFormatter,
        help="roll BC checkpoints out in their env",
        description="Seeded rollouts of checkpoints `train` wrote: success rate with a Wilson "
        "95 %% interval and the task's metrics, as a table.",
    )
    p.add_argument("checkpoints", type=Path, nargs="+", help="checkpoint folders (e.g. OUT/best)")
    p.add_argument("--episodes", type=int, default=100, help="seeded test episodes per policy")
    p.add_argument("--seed", type=int, default=200_000, help="first seed")
    p.add_argument("--out", type=Path, default=None, help="write results.md/json here")
    _task_option_argument(p, "these episodes")
    runner_arguments(p)
    p.set_defaults(func=cmd_evaluate)


def _task_option_argument(parser: argparse.ArgumentParser, episodes: str) -> None:
    parser.add_argument(
        "--task-option",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help=f"replace a field of the task's config for {episodes}, e.g. "
        "start_jitter_rad=0.03 (WhiteboardWipe: varied starts for a policy at the hook)",
    )


def runner_arguments(parser: argparse.ArgumentParser) -> None:
    from bimanual_gym.runner import add_arguments

    add_arguments(parser)


def _strategies_help() -> str:
    """Every registered family's strategies, the default first: ``myo: dual-arm, single-arm;
    kinect: gesture_stiffness; ...`` (the families register on importing the package)."""
    import bimanual_gym  # noqa: F401
    from bimanual_gym.envs.registry import families

    return "; ".join(f"{f.name}: {', '.join(s.name for s in f.strategies)}" for f in families())


def _source_arguments(parser: argparse.ArgumentParser, *, default: str | None, sources: str):
    """``--source`` (``sources``: what it takes; required where ``default`` is None) and the
    options of the sources :func:`_open_source` opens: collect's and calibrate's alike."""
    from bimanual_gym.inputs.source import DEFAULT_MAX_AGE_S

    parser.add_argument(
        "--source",
        default=default,
        required=default is None,
        help=f"where the operator channels come from: {sources}; see docs/inputs.md",
    )
    parser.add_argument(
        "--bvh-unit", type=float, default=0.01, help="bvh source: metres per BVH unit (cm: 0.01)"
    )
    parser.add_argument(
        "--raw-emg",
        action="store_true",
        help="csv/npz source: the EMG columns are raw Myo samples (int8, 200 Hz), run through "
        "the EMG front end",
    )
    parser.add_argument(
        "--ignore-unknown-columns",
        action="store_true",
        help="csv/npz source: drop columns that are not the env's channels (a log's others)",
    )
    parser.add_argument(
        "--max-age",
        type=float,
        default=DEFAULT_MAX_AGE_S,
        help="csv/npz/bvh source: a channel's sample older than this [s] is missing (0 passes "
        "every missing cell on as a dropout); webcam: a frame older than this is missing "
        "(> 0); not used by lsl, gamepad, spacemouse",
    )


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="bimanual-gym", description=__doc__, formatter_class=_HelpFormatter
    )
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser(
        "collect",
        formatter_class=_HelpFormatter,
        help="record scripted demonstrations into a session folder",
        description="Run the simulated operator and record every step. "
        "Appends to an existing session of the same env.",
    )
    p.add_argument("--env", default="bimanual_gym/BoxPickPlace-v0", help="env id")
    p.add_argument("--episodes", type=int, default=5, help="episodes to record")
    p.add_argument("--out", type=Path, required=True, help="session folder")
    p.add_argument(
        "--strategy",
        default=None,
        help=f"the simulated operator's strategy, per task family ({_strategies_help()}); "
        "none: the env's family's first",
    )
    _source_arguments(
        p,
        default="scripted",
        sources="scripted (the simulated operator), csv:FILE / npz:FILE (a channel recording), "
        "bvh:FILE (motion capture, converted for the env's interface: the Kinect skeleton of "
        "ShelfBricks or the suit of CapRemoval), lsl[:raw|envelope] (Lab Streaming Layer: the "
        "Myo streams, raw or envelope EMG, of the armband envs; the suit's streams of "
        "CapRemoval), gamepad[:INDEX], spacemouse, webcam[:INDEX|URL] (MediaPipe as "
        "ShelfBricks' Kinect; the [webcam] extra)",
    )
    p.add_argument(
        "--seconds",
        type=float,
        default=None,
        help="with a live --source: length of each episode [s] (none: until the source ends "
        "or the episode does)",
    )
    p.add_argument(
        "--env-kwargs",
        type=Path,
        default=None,
        help="JSON file of gym.make keyword arguments, e.g. the subject's calibration "
        "(operator=MyoConfig, written by bimanual_gym.demos.serialize.save_env_kwargs); none: "
        "the env's defaults",
    )
    p.add_argument("--seed", type=int, default=0, help="seed of the first new episode")
    p.add_argument(
        "--camera",
        default=None,
        help="record this camera's frames (e.g. overview); none: no frames",
    )
    p.add_argument("--width", type=int, default=128, help="recorded camera width [px]")
    p.add_argument("--height", type=int, default=96, help="recorded camera height [px]")
    runner_arguments(p)
    p.add_argument(
        "--shard-episodes",
        type=int,
        default=10,
        help="scripted: episodes per shard (a runner job, its own session and dataset; the "
        "unit an interrupted collect resumes from)",
    )
    p.add_argument(
        "--dataset",
        type=Path,
        default=None,
        help="scripted: also write these episodes as one LeRobot v3.0 dataset here, merged "
        "from the shards' ([lerobot] extra); none: the session only",
    )
    p.add_argument("--repo-id", default="local/bimanual_gym", help="--dataset's LeRobot repo id")
    p.add_argument(
        "--dtype",
        choices=("float64", "float32"),
        default="float32",
        help="--dataset's float features (as for export)",
    )
    p.set_defaults(func=cmd_collect)

    p = sub.add_parser(
        "replay",
        formatter_class=_HelpFormatter,
        help="re-run recorded operator channels and compare",
        description="Replays each episode's recorded actions in a fresh env "
        "and checks that the trajectory is reproduced bit for bit. "
        "Takes a session folder or an exported LeRobot dataset.",
    )
    p.add_argument("session", type=Path, help="session folder or LeRobot dataset root")
    p.add_argument("--episode", type=int, default=None, help="only this episode (none: all)")
    p.set_defaults(func=cmd_replay)

    p = sub.add_parser(
        "export",
        formatter_class=_HelpFormatter,
        help="export a session to a LeRobot v3.0 dataset",
        description="Writes a LeRobot dataset through lerobot's own "
        "LeRobotDataset (needs the [lerobot] extra).",
    )
    p.add_argument("session", type=Path, help="session folder")
    p.add_argument("--root", type=Path, required=True, help="dataset folder to create")
    p.add_argument("--repo-id", default="local/bimanual_gym", help="LeRobot repo id")
    p.add_argument("--overwrite", action="store_true", help="replace an existing dataset")
    p.add_argument(
        "--dtype",
        choices=("float64", "float32"),
        default="float32",
        help="float features: float32 (LeRobot's convention; the exact float64 "
        "operator channels are kept beside, so a replay from the dataset is still bit-exact) "
        "or float64 (every float feature lossless in the parquet files)",
    )
    p.set_defaults(func=cmd_export)

    p = sub.add_parser(
        "inspect",
        formatter_class=_HelpFormatter,
        help="summarise a session or an exported dataset; plot it, open it in Rerun",
        description="Episodes, frames, success rate, channels. Takes a session folder or an\n"
        "exported LeRobot dataset. --plot writes a figure per episode (operator channels,\n"
        "stiffness, gestures or buttons, contact forces, the task's state and the reward over\n"
        "time); --rerun writes an .rrd recording for the Rerun viewer (rerun FILE.rrd): the\n"
        "channels as time series, the camera, the end effectors' paths in 3-D, one timeline.",
    )
    p.add_argument("session", type=Path, help="session folder or LeRobot dataset root")
    p.add_argument(
        "--plot",
        type=Path,
        default=None,
        help="folder to write episode_NNNNNN.png into ([viz] extra); none: no figures",
    )
    p.add_argument(
        "--rerun",
        type=Path,
        default=None,
        help="write the episodes to this .rrd file ([viz] extra: rerun-sdk); none: no file",
    )
    p.add_argument(
        "--episode", type=int, default=None, help="plot / log only this episode (none: all)"
    )
    p.set_defaults(func=cmd_inspect)

    p = sub.add_parser(
        "calibrate",
        formatter_class=_HelpFormatter,
        help="cue the operator through the interface's poses, write their calibration",
        description="Guided calibration (docs/inputs.md): the cues one after the other, each "
        "announced with a countdown on stderr and then held; the source's frames of each hold "
        "(after --settle) are fitted to the user's parameters (CapRemoval's suit: per hand the "
        "finger and thumb trigger thresholds; the Myo armbands' tasks: per arm the IMU "
        "mounting, the EMG rest floor, a_max and the gesture channels), printed with their "
        "margins and written as the gym.make keyword arguments that collect --env-kwargs "
        "takes. A pose that was not held is refused and no calibration is written (--record's "
        "frames are: what was read). A recorded source "
        "(csv:/npz:) must follow the same schedule (the frames --record wrote replay to the "
        "same calibration with --max-age 0).",
    )
    p.add_argument("--env", default="bimanual_gym/CapRemoval-v0", help="env id")
    _source_arguments(
        p,
        default=None,
        sources="csv:FILE / npz:FILE (a recorded cued session), bvh:FILE (motion capture), "
        "lsl[:raw|envelope] (live: the env's streams, as for collect)",
    )
    p.add_argument("--out", type=Path, required=True, help="JSON file of the env kwargs to write")
    p.add_argument("--countdown", type=float, default=3.0, help="announcement before a cue [s]")
    p.add_argument("--hold", type=float, default=3.0, help="how long each pose is held [s]")
    p.add_argument(
        "--settle", type=float, default=0.5, help="start of each hold left out (reaction) [s]"
    )
    p.add_argument(
        "--record",
        type=Path,
        default=None,
        help="also write the frames read (CSV / NPZ) here, a refused session's too",
    )
    p.set_defaults(func=cmd_calibrate)
    _add_learning_commands(sub)
    return parser


def _message(exc: BaseException) -> str:
    """One line for the user: an OSError names its file (``str`` of a bare ``open`` failure
    reads ``[Errno 2] ...``, its ``args[0]`` just ``2``)."""
    if isinstance(exc, OSError) and exc.filename is not None:
        return f"{exc.filename}: {exc.strerror or exc}"
    message = exc.args[0] if exc.args and isinstance(exc.args[0], str) else str(exc)
    return message or type(exc).__name__


def main(argv: Sequence[str] | None = None) -> int:
    from bimanual_gym.inputs.teleop import DeviceNotFoundError
    from bimanual_gym.rendering import RenderingUnavailableError

    parser = build_parser()
    args = parser.parse_args(argv)
    if getattr(args, "episodes", 1) < 1:
        parser.error("--episodes must be >= 1")
    try:
        return args.func(args)
    except (
        CliError,
        ValueError,
        OSError,
        ImportError,
        KeyError,
        DeviceNotFoundError,
        RenderingUnavailableError,
    ) as exc:
        print(f"bimanual-gym: error: {_message(exc)}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
