"""Scripted demonstrations in shards, on the runner: record, export, merge, resume.

``collect(plan, out, runner_config)`` records the plan's seeds into the session folder ``out``
(appending, like ``bimanual-gym collect`` always did) and, with ``plan.dataset``, into one
LeRobot v3.0 dataset:

1. the seeds are cut into shards of ``plan.shard_episodes`` consecutive seeds (a fixed size, so
   the shards and their content do not depend on the number of workers);
2. each shard is one :class:`~bimanual_gym.runner.Job`: a fresh env records the shard's episodes
   into its own session (``out/.collect/shard_NNNNN/session``) and, with ``plan.dataset``,
   exports it to its own LeRobot dataset (``.../lerobot``): never two writers on one dataset.
   The shard is built under ``shard_NNNNN.tmp`` (wiped first: a re-run after a killed worker
   starts clean) and renamed when complete, with ``shard.json`` saying what it holds;
3. the merge, once every shard is complete: the shards' episode files are moved into ``out`` in
   seed order (numbered after the session's episodes), and the shard datasets are merged with
   lerobot's own ``aggregate_datasets`` into ``plan.dataset``, with our metadata merged beside
   (``meta/bimanual_gym.json``: the session and every episode's seed, metrics and final state,
   re-indexed; ``meta/bimanual_gym_actions.npz``: the exact float64 actions), so a replay from
   the merged dataset is bit-exact like one from a single export.

Resuming: ``out/.collect/plan.json`` holds the plan; a collect that finds the same plan there
(an interrupted one: Ctrl-C, a crash, a lost cluster) runs only the shards not yet complete. A
different plan is refused until ``out/.collect`` is removed.

An episode that raises (a bug, a diverging simulation) is dropped from its shard and reported
with its seed (:attr:`ShardResult.failures`); the shard's other episodes are kept.
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import os
import shutil
import traceback
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from bimanual_gym import runner
from bimanual_gym.demos import serialize
from bimanual_gym.demos.recording import SESSION_FILE, episode_paths, load_session

STAGING = ".collect"
PLAN_FILE = "plan.json"
SHARD_FILE = "shard.json"
MERGED_FILE = "merged"  # in a shard folder: its episodes are in the session


@dataclass(frozen=True)
class CollectPlan:
    """What to record: ``episodes`` seeded episodes, the i-th with seed ``seed + first + i``
    where ``first`` is the number of episodes the session held when the plan was first opened
    (``bimanual-gym collect``'s numbering: a session's seeds never repeat). ``env_kwargs``:
    gym.make keyword arguments (``max_episode_steps`` included); ``dataset``: also write one
    merged LeRobot dataset of these episodes there (needs the [lerobot] extra)."""

    env_id: str
    episodes: int
    seed: int = 0
    strategy: str = "dual-arm"
    env_kwargs: Mapping[str, Any] = field(default_factory=dict)
    camera: str | None = None
    width: int = 128
    height: int = 96
    shard_episodes: int = 10
    dataset: Path | None = None
    repo_id: str = "local/bimanual_gym"
    float_dtype: str = "float32"

    def __post_init__(self) -> None:
        if self.episodes < 1:
            raise ValueError(f"episodes must be >= 1, got {self.episodes}")
        if self.shard_episodes < 1:
            raise ValueError(f"shard_episodes must be >= 1, got {self.shard_episodes}")
        if self.float_dtype not in ("float32", "float64"):
            raise ValueError(f"float_dtype must be float32 or float64, not {self.float_dtype!r}")

    def shards(self, first: int) -> list[list[int]]:
        """The seeds of each shard: consecutive runs of ``shard_episodes``."""
        s = list(range(self.seed + first, self.seed + first + self.episodes))
        n = self.shard_episodes
        return [s[i : i + n] for i in range(0, len(s), n)]

    def options(self) -> dict[str, Any]:
        """The plan as JSON values (what a resume must match)."""
        fields = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}
        fields["dataset"] = None if self.dataset is None else str(self.dataset)
        fields["env_kwargs"] = serialize.to_jsonable(dict(self.env_kwargs))
        return json.loads(json.dumps(fields))


@dataclass(frozen=True)
class EpisodeSummary:
    seed: int
    success: bool
    failure: str | None
    steps: int


@dataclass(frozen=True)
class EpisodeFailure:
    seed: int
    error: str  # the traceback


@dataclass(frozen=True)
class ShardResult:
    shard: int
    episodes: tuple[EpisodeSummary, ...]
    failures: tuple[EpisodeFailure, ...]
    resumed: bool = False  # complete before this run: not run again


@dataclass(frozen=True)
class CollectResult:
    session: Path
    dataset: Path | None
    shards: tuple[ShardResult, ...]
    jobs: tuple[runner.JobResult, ...]  # the shards run now (complete ones are not re-run)
    first_index: int  # the session index of the plan's first recorded episode

    @property
    def episodes(self) -> list[EpisodeSummary]:
        return [e for s in self.shards for e in s.episodes]

    @property
    def failures(self) -> list[EpisodeFailure]:
        return [f for s in self.shards for f in s.failures]


def shard_dir(out: Path, shard: int) -> Path:
    return out / STAGING / f"shard_{shard:05d}"


def record_shard(plan: CollectPlan, shard: int, seeds: Sequence[int], out: str) -> ShardResult:
    """One runner job: the shard's episodes into its own session (and LeRobot dataset)."""
    from bimanual_gym.demos.recording import SessionRecorder
    from bimanual_gym.demos.scripted import make_env, run_episode, scripted_operator

    final = shard_dir(Path(out), shard)
    build = final.with_name(final.name + ".tmp")
    shutil.rmtree(build, ignore_errors=True)  # a previous attempt's remains (a killed worker)
    build.mkdir(parents=True)
    env = SessionRecorder(
        make_env(plan.env_id, None, plan.strategy, **dict(plan.env_kwargs)),
        build / "session",
        camera=plan.camera,
        width=plan.width,
        height=plan.height,
    )
    done, failed = [], []
    for seed in seeds:
        try:
            r = run_episode(env, scripted_operator(env, plan.strategy, seed), seed)
        except Exception:
            env.discard_episode()
            failed.append(EpisodeFailure(seed, traceback.format_exc()))
            continue
        done.append(EpisodeSummary(seed, r.success, r.failure, r.steps))
    env.close()
    if plan.dataset is not None and done:
        from bimanual_gym.demos import lerobot_export

        lerobot_export.export_session(
            build / "session",
            repo_id=plan.repo_id,
            root=build / "lerobot",
            progress=False,
            float_dtype=plan.float_dtype,
        )
    result = ShardResult(shard, tuple(done), tuple(failed))
    (build / SHARD_FILE).write_text(json.dumps(dataclasses.asdict(result), indent=1))
    os.replace(build, final)
    return result


def _load_shard(path: Path) -> ShardResult:
    raw = json.loads((path / SHARD_FILE).read_text())
    return ShardResult(
        raw["shard"],
        tuple(EpisodeSummary(**e) for e in raw["episodes"]),
        tuple(EpisodeFailure(**f) for f in raw["failures"]),
        resumed=True,
    )


def _check_setup(plan: CollectPlan) -> None:
    """Build the plan's recorder here once and take its first frame, so that a setup error (bad
    env kwargs, an unknown camera, no OpenGL) is raised as itself before any job, instead of
    failing every shard on the workers."""
    import tempfile

    from bimanual_gym.demos.recording import SessionRecorder
    from bimanual_gym.demos.scripted import make_env

    with tempfile.TemporaryDirectory(prefix="bimanual_gym_check_") as tmp:
        env = make_env(plan.env_id, None, plan.strategy, **dict(plan.env_kwargs))
        recorder = SessionRecorder(env, tmp, plan.camera, plan.width, plan.height)
        try:
            recorder.reset(seed=plan.seed)
        finally:
            recorder.discard_episode()
            recorder.close()


class PlanMismatchError(ValueError):
    """``out`` holds an interrupted collect of another plan."""


def _open_plan(plan: CollectPlan, out: Path) -> int:
    """Start or resume ``plan`` in ``out``; returns ``first`` (see :class:`CollectPlan`)."""
    staging = out / STAGING
    path = staging / PLAN_FILE
    if path.exists():
        pending = json.loads(path.read_text())
        if pending["options"] != plan.options():
            diff = sorted(k for k, v in plan.options().items() if pending["options"].get(k) != v)
            raise PlanMismatchError(
                f"{out} holds an interrupted collect with other options (differs in: "
                f"{', '.join(diff)}); rerun it with the same options to resume it, or remove "
                f"{staging} to drop it"
            )
        return int(pending["first"])
    first = len(episode_paths(out))
    staging.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".tmp")
    tmp.write_text(json.dumps({"options": plan.options(), "first": first}, indent=1))
    os.replace(tmp, path)
    return first


def collect(
    plan: CollectPlan, out: str | os.PathLike, config: runner.RunnerConfig | None = None
) -> CollectResult:
    """Record ``plan`` into the session ``out`` (module docstring). Shards are merged into the
    session as soon as they and every shard before them are complete, so an interrupt leaves
    the session with every episode up to the first unfinished shard. Raises
    :class:`PlanMismatchError` for another plan's remains; shards that failed as a whole (a
    worker that kept dying) are left for a resume, and then the dataset is not merged."""
    out = Path(out)
    if plan.dataset is not None:
        runner.require("lerobot", "lerobot")
        from bimanual_gym.demos import lerobot_export

        lerobot_export._refuse_existing(Path(plan.dataset), overwrite=False)
    _check_setup(plan)
    first = _open_plan(plan, out)
    shards = plan.shards(first)
    results: dict[int, ShardResult] = {}
    jobs = []
    for k, seeds in enumerate(shards):
        if (shard_dir(out, k) / SHARD_FILE).exists():
            results[k] = _load_shard(shard_dir(out, k))
        else:
            jobs.append(
                runner.Job(
                    record_shard,
                    {"plan": plan, "shard": k, "seeds": seeds, "out": str(out)},
                    seed=seeds[0],
                    label=f"shard {k} (seeds {seeds[0]}..{seeds[-1]})",
                    weight=len(seeds),
                )
            )
    merged = _merge_ready(out, results, len(shards), 0)

    def arrived(r: runner.JobResult) -> None:
        nonlocal merged
        if r.ok:
            results[r.value.shard] = r.value
            merged = _merge_ready(out, results, len(shards), merged)

    ran = runner.run(jobs, config or runner.RunnerConfig(desc="collect"), on_result=arrived)
    complete = merged == len(shards)
    if complete:
        if plan.dataset is not None:
            datasets = [shard_dir(out, k) / "lerobot" for k in range(len(shards))]
            if config is not None and config.uses_ray:  # the merge on the workers too
                merge_tree(datasets, plan.dataset, plan.repo_id, config, source_session=out)
            else:
                merge_datasets(datasets, plan.dataset, plan.repo_id, source_session=out)
        shutil.rmtree(out / STAGING)
    return CollectResult(
        session=out,
        dataset=plan.dataset if complete else None,
        shards=tuple(results[k] for k in sorted(results)),
        jobs=tuple(ran),
        first_index=first,
    )


def _merge_ready(out: Path, results: Mapping[int, ShardResult], n: int, merged: int) -> int:
    """Merge every complete shard from ``merged`` on that has no gap before it; returns the
    number of shards merged so far."""
    while merged < n and merged in results:
        merge_shard_session(out, merged)
        merged += 1
    return merged


def merge_shard_session(out: Path, shard: int) -> None:
    """Move shard ``shard``'s episodes into the session ``out``, after the episodes it holds
    (shards are merged in order). Idempotent: a merge cut short by a crash finishes on resume
    (the moved files are gone from the shard, a marker says it is done)."""
    final = shard_dir(out, shard)
    if (final / MERGED_FILE).exists():
        return
    session = final / "session"
    if (session / SESSION_FILE).exists():
        reference = load_session(session)
        target = out / SESSION_FILE
        if target.exists():
            existing = json.loads(target.read_text())
            if existing != reference:
                diff = sorted(k for k in reference if existing.get(k) != reference[k])
                raise ValueError(
                    f"{out} holds a session of a different env or layout (differs in: "
                    f"{', '.join(diff)}); record into a new folder"
                )
        else:
            tmp = target.with_suffix(".tmp")
            tmp.write_text((session / SESSION_FILE).read_text())
            os.replace(tmp, target)
        index = len(episode_paths(out))
        for path in episode_paths(session):
            os.replace(path, out / f"episode_{index:06d}.npz")
            index += 1
    (final / MERGED_FILE).write_text("")


def merge_datasets(
    shards: Sequence[Path], root: Path, repo_id: str, source_session: Path | None = None
) -> Path:
    """Merge shard datasets (in order) into the LeRobot dataset ``root`` with lerobot's
    ``aggregate_datasets``; our metadata (``meta/bimanual_gym.json``, the exact actions) is
    merged beside, episodes re-indexed in the same order. Built in a staging folder, moved into
    place when complete."""
    import numpy as np

    from bimanual_gym.demos import lerobot_export as lx

    runner.require("lerobot.datasets.aggregate", "lerobot")
    from lerobot.datasets import aggregate

    shards = [Path(s) for s in shards if (Path(s) / "meta" / "info.json").exists()]
    if not shards:
        raise ValueError("no shard dataset to merge")
    root = Path(root)
    lx._refuse_existing(root, overwrite=False)
    root.parent.mkdir(parents=True, exist_ok=True)
    build = root.with_name(f".{root.name}.merge")
    shutil.rmtree(build, ignore_errors=True)
    metas = [lx.export_metadata(s) for s in shards]
    sessions = [m["session"] for m in metas]
    if any(s != sessions[0] for s in sessions):
        raise ValueError("the shards hold sessions of different envs or layouts: not merging")
    with lx._quiet_lerobot(), _no_tqdm(aggregate):
        aggregate.aggregate_datasets(
            repo_ids=[m["repo_id"] for m in metas],
            aggr_repo_id=repo_id,
            roots=shards,
            aggr_root=build,
        )
    episodes, actions = [], {}
    for shard, meta in zip(shards, metas, strict=True):
        for i, episode in enumerate(meta["episodes"]):
            index = len(episodes)
            origin = episode.get("shard", shard.parent.name)  # a group of a tree keeps its shards'
            episodes.append({**episode, "episode_index": index, "shard": origin})
            exact = lx.exact_actions(shard, i)
            if exact is not None:
                actions[lx._episode_key(index)] = exact
    metadata = {
        **metas[0],
        "repo_id": repo_id,
        "source_session": None if source_session is None else str(Path(source_session).resolve()),
        "merged_from_shards": sum(m.get("merged_from_shards", 1) for m in metas),
        "episodes": episodes,
    }
    (build / lx.METADATA_FILE).write_text(json.dumps(metadata, indent=1))
    if actions:
        np.savez_compressed(build / lx.ACTIONS_FILE, **actions)
    os.replace(build, root)
    return root


def merge_tree(
    shards: Sequence[Path],
    root: Path,
    repo_id: str,
    config: runner.RunnerConfig,
    fan_in: int = 16,
    source_session: Path | None = None,
) -> Path:
    """:func:`merge_datasets` in a tree for many shards: groups of ``fan_in`` shards merged in
    parallel as runner jobs, then the groups, until one merge into ``root`` is left. lerobot's
    aggregation loads each source's metadata in turn (about a second a source, whatever its
    size), so a flat merge of thousands of shards is hours on the driver; the tree spreads it
    over the workers. The content and order are those of the flat merge."""
    if fan_in < 2:
        raise ValueError(f"fan_in must be >= 2, got {fan_in}")
    root = Path(root)
    work = root.with_name(f".{root.name}.tree")
    shutil.rmtree(work, ignore_errors=True)
    sources, level = [Path(s) for s in shards], 0
    try:
        while len(sources) > fan_in:
            groups = [sources[i : i + fan_in] for i in range(0, len(sources), fan_in)]
            targets = [work / f"level{level}_{k:05d}" for k in range(len(groups))]
            jobs = [
                runner.Job(
                    merge_datasets,
                    {"shards": [str(g) for g in group], "root": str(t), "repo_id": repo_id},
                    seed=k,
                    label=f"merge level {level} group {k}",
                    weight=len(group),
                )
                for k, (group, t) in enumerate(zip(groups, targets, strict=True))
            ]
            level_config = dataclasses.replace(config, desc=f"merge level {level}", partial=None)
            results = runner.run(jobs, level_config)
            if runner.failures(results):
                raise RuntimeError(f"merging shards failed:\n{runner.summary_table(results)}")
            sources, level = targets, level + 1
        return merge_datasets(sources, root, repo_id, source_session)
    finally:
        shutil.rmtree(work, ignore_errors=True)


@contextlib.contextmanager
def _no_tqdm(module):
    """lerobot's aggregation draws its own tqdm bars (``module.tqdm.tqdm``): off while it runs;
    the runner's bar is the one bar of a collect."""
    import functools
    import types

    real = module.tqdm
    module.tqdm = types.SimpleNamespace(tqdm=functools.partial(real.tqdm, disable=True))
    try:
        yield
    finally:
        module.tqdm = real


def summary(result: CollectResult) -> str:
    """The table at the end of a collect: episodes, successes, failures with their seeds."""
    eps = result.episodes
    ok = sum(e.success for e in eps)
    resumed = sum(s.resumed for s in result.shards)
    held = len(episode_paths(result.session))
    lines = [
        f"{len(eps)} episode(s) recorded in {result.session} ({ok} successful; session now "
        f"holds {held})",
        f"episodes     {len(eps)} recorded, {ok} successful, {len(result.failures)} raised",
        f"shards       {len(result.shards)} complete ({resumed} from an earlier run)",
    ]
    if result.dataset is not None:
        lines.append(f"dataset      {result.dataset} (LeRobot v3.0, merged)")
    for f in result.failures:
        lines.append(f"raised: seed {f.seed}: {f.error.strip().splitlines()[-1]}")
    bad = runner.failures(result.jobs)
    for r in bad:
        lines.append(f"shard failed: {r.label}: {(r.error or '').strip().splitlines()[-1]}")
    if bad:
        lines.append("incomplete: rerun the same command to resume from the complete shards")
    return "\n".join(lines)
