"""How episode work scales (``scripts/benchmark_scaling.py``; issue 18 point 7): episodes per
second on the runner for 1 and N workers, vector-env steps per second against one in-process
env, the cost of merging 1, 10, 100 shard datasets, and from those a note on what a cluster
would take.

Every figure is measured here, on this machine, at the time of the run: the table says how
many CPUs the machine has and its load average before and after, since a machine shared with
other work gives lower and noisier rates.
"""

from __future__ import annotations

import os
import resource
import shutil
import tempfile
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from bimanual_gym import runner

ENV_ID = "bimanual_gym/BoxPickPlace-v0"


def scripted_episode(env_id: str, seed: int, max_episode_steps: int | None = None) -> dict:
    """A runner job: one scripted episode in a fresh env; its summary, wall time and the
    worker's peak memory (RSS) so far."""
    from bimanual_gym.demos.scripted import (
        default_strategy,
        make_env,
        run_episode,
        scripted_operator,
    )

    kwargs = {} if max_episode_steps is None else {"max_episode_steps": max_episode_steps}
    name = default_strategy(env_id)
    start = time.perf_counter()
    env = make_env(env_id, None, name, **kwargs)
    result = run_episode(env, scripted_operator(env, name, seed), seed)
    env.close()
    return {
        "seed": seed,
        "success": result.success,
        "steps": result.steps,
        "seconds": time.perf_counter() - start,
        "max_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0,
    }


@dataclass(frozen=True)
class RunnerRate:
    workers: int
    episodes: int
    wall_s: float
    steps: int
    max_rss_mb: float  # the largest worker's peak RSS

    @property
    def episodes_per_s(self) -> float:
        return self.episodes / self.wall_s


def runner_rate(
    workers: int, episodes: int, env_id: str = ENV_ID, max_episode_steps: int | None = None
) -> RunnerRate:
    """Episodes per second of the runner on ``workers`` (Ray started before the clock and
    warmed up with one job per worker, so what is timed is the episodes)."""
    ray = None
    if workers > 1:
        ray = runner.require("ray", runner.EXTRA)
        ray.init(
            num_cpus=workers, include_dashboard=False, log_to_driver=False, configure_logging=False
        )
    try:
        config = runner.RunnerConfig(workers=workers, progress=False)
        warm = [
            runner.Job(
                scripted_episode, {"env_id": env_id, "seed": -1 - i, "max_episode_steps": 5}, -1
            )
            for i in range(workers)
        ]
        runner.run(warm, config)
        jobs = [
            runner.Job(
                scripted_episode,
                {"env_id": env_id, "seed": s, "max_episode_steps": max_episode_steps},
                s,
            )
            for s in range(episodes)
        ]
        start = time.perf_counter()
        results = runner.run(jobs, config)
        wall = time.perf_counter() - start
    finally:
        if ray is not None:
            ray.shutdown()
    bad = runner.failures(results)
    if bad:
        raise RuntimeError(runner.summary_table(results))
    return RunnerRate(
        workers,
        episodes,
        wall,
        sum(r.value["steps"] for r in results),
        max(r.value["max_rss_mb"] for r in results),
    )


@dataclass(frozen=True)
class VecRate:
    kind: str  # "one env", "shared memory", "gymnasium async"
    workers: int
    num_envs: int
    steps_per_s: float  # env steps (sub-env steps) per second


def _home(env) -> np.ndarray:
    return np.asarray(env.unwrapped.home_action())


def single_env_rate(env_id: str = ENV_ID, steps: int = 1000) -> VecRate:
    """One env in this process, stepped with its rest action (episodes reset as they end)."""
    import gymnasium as gym

    import bimanual_gym  # noqa: F401

    env = gym.make(env_id)
    env.reset(seed=0)
    home = _home(env)
    start = time.perf_counter()
    for _ in range(steps):
        _, _, term, trunc, _ = env.step(home)
        if term or trunc:
            env.reset()
    rate = steps / (time.perf_counter() - start)
    env.close()
    return VecRate("one env", 1, 1, rate)


def vector_rate(
    kind: str, workers: int, envs_per_worker: int, env_id: str = ENV_ID, steps: int = 300
) -> VecRate:
    """Sub-env steps per second of a vector env: ``"shared memory"``
    (:class:`~bimanual_gym.vector_env.SharedMemoryVectorEnv`, ``info_keys`` = is_success) or
    ``"gymnasium async"`` (``gym.make_vec(..., vectorization_mode="async")``, one env per
    worker: its only layout)."""
    import gymnasium as gym

    from bimanual_gym.vector_env import make_shared_memory_vec

    if kind == "shared memory":
        venv = make_shared_memory_vec(
            env_id, workers * envs_per_worker, workers, info_keys=("is_success",)
        )
    elif kind == "gymnasium async":
        venv = gym.make_vec(env_id, num_envs=workers, vectorization_mode="async")
        envs_per_worker = 1
    else:
        raise ValueError(f"unknown kind {kind!r}; kinds: shared memory, gymnasium async")
    venv.reset(seed=0)
    home = np.stack(venv.call("home_action"))
    for _ in range(10):  # warm-up
        venv.step(home)
    start = time.perf_counter()
    for _ in range(steps):
        venv.step(home)
    rate = steps * venv.num_envs / (time.perf_counter() - start)
    venv.close()
    return VecRate(kind, workers, workers * envs_per_worker, rate)


@dataclass(frozen=True)
class MergeCost:
    shards: int
    episodes: int
    seconds: float
    shard_mb: float  # mean size of one shard dataset
    how: str = "flat"  # or "tree N": merge_tree with fan-in N
    workers: int = 1


SHORT_STEPS = 10  # steps of the merge benchmark's one-episode shards


def merge_costs(
    counts: Sequence[int] = (1, 10, 100),
    steps: int = SHORT_STEPS,
    env_id: str = ENV_ID,
    tree_workers: int = 2,
    fan_in: int = 16,
) -> list[MergeCost]:
    """Merge 1, 10, 100 small shard datasets (one ``steps``-step episode each, no camera)
    with :func:`bimanual_gym.demos.collect.merge_datasets` (lerobot's aggregate_datasets), and
    the most of them with :func:`~bimanual_gym.demos.collect.merge_tree` on ``tree_workers``
    (Ray started, the shards built on its workers, before the clock)."""
    from bimanual_gym.demos import collect

    tmp = Path(tempfile.mkdtemp(prefix="bimanual_gym_merge_"))
    ray = runner.require("ray", runner.EXTRA) if tree_workers > 1 else None
    if ray is not None:
        ray.init(num_cpus=tree_workers, include_dashboard=False, log_to_driver=False)
    try:
        n = max(counts)
        plan = collect.CollectPlan(
            env_id,
            n,
            shard_episodes=1,
            env_kwargs={"max_episode_steps": steps},
            dataset=tmp / "all",
        )
        # The plan's shards, recorded and exported (on the workers, not timed) but not merged:
        # the timed merges take the first k of them.
        build = runner.RunnerConfig(workers=max(1, tree_workers), desc="shards to merge")
        shards = [collect.shard_dir(tmp / "session", k) / "lerobot" for k in range(n)]
        jobs = [
            runner.Job(
                collect.record_shard,
                {"plan": plan, "shard": k, "seeds": seeds, "out": str(tmp / "session")},
                seeds[0],
            )
            for k, seeds in enumerate(plan.shards(0))
        ]
        runner.run(jobs, build)
        size = float(np.mean([_mb(s) for s in shards]))
        # lerobot's import and first use in this process, not timed (the workers that built
        # the shards have theirs behind them already)
        collect.merge_datasets(shards[:1], tmp / "warm-up", "local/merge_benchmark")
        out = []
        for k in counts:
            start = time.perf_counter()
            collect.merge_datasets(shards[:k], tmp / f"merged_{k}", "local/merge_benchmark")
            out.append(MergeCost(k, k, time.perf_counter() - start, size))
        if ray is not None and n > fan_in:
            config = runner.RunnerConfig(workers=tree_workers, progress=False)
            start = time.perf_counter()
            collect.merge_tree(shards, tmp / "tree", "local/merge_benchmark", config, fan_in)
            out.append(
                MergeCost(n, n, time.perf_counter() - start, size, f"tree {fan_in}", tree_workers)
            )
        return out
    finally:
        if ray is not None:
            ray.shutdown()
        shutil.rmtree(tmp, ignore_errors=True)


def _mb(path: Path) -> float:
    return sum(f.stat().st_size for f in path.rglob("*") if f.is_file()) / 2**20


@dataclass(frozen=True)
class ScalingReport:
    cpus: int
    load_before: tuple[float, float, float]
    load_after: tuple[float, float, float]
    runner: list[RunnerRate]
    vector: list[VecRate]
    merge: list[MergeCost]
    session_mb_per_episode: float
    notes: list[str] = field(default_factory=list)


def session_mb_per_episode(env_id: str = ENV_ID) -> float:
    """Size of one full recorded episode (session ``.npz``, no camera)."""
    from bimanual_gym.demos import collect

    tmp = Path(tempfile.mkdtemp(prefix="bimanual_gym_size_"))
    try:
        collect.collect(
            collect.CollectPlan(env_id, 1), tmp / "s", runner.RunnerConfig(progress=False)
        )
        return _mb(tmp / "s")
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def measure(
    workers: Sequence[int] = (1, 2),
    episodes: int = 8,
    envs_per_worker: int = 8,
    merge_counts: Sequence[int] = (1, 10, 100),
    repeats: int = 3,
    env_id: str = ENV_ID,
) -> ScalingReport:
    """Every rate ``repeats`` times, the configurations interleaved (so a burst of other work
    on the machine hits them alike); the report gives the median and the best of each."""
    load_before = os.getloadavg()
    rates, vec = [], []
    for _ in range(repeats):
        rates += [runner_rate(w, episodes, env_id) for w in workers]
        vec.append(single_env_rate(env_id))
        for w in workers:
            vec.append(vector_rate("shared memory", w, envs_per_worker, env_id))
            vec.append(vector_rate("gymnasium async", w, 1, env_id))
    merge = merge_costs(merge_counts, env_id=env_id, tree_workers=max(workers))
    size = session_mb_per_episode(env_id)
    return ScalingReport(os.cpu_count() or 1, load_before, os.getloadavg(), rates, vec, merge, size)


def _stats(values: Sequence[float]) -> tuple[float, float]:
    return float(np.median(values)), float(np.max(values))


def report_markdown(
    r: ScalingReport, nodes: int = 100, cores_per_node: int = 8, total: int = 100_000
) -> str:
    """The tables (median and best of the repeats) and the cluster note (module docstring);
    the cluster's nodes are assumed to have ``cores_per_node`` cores."""
    by_workers: dict[int, list[RunnerRate]] = {}
    for x in r.runner:
        by_workers.setdefault(x.workers, []).append(x)
    base_w = r.runner[0].workers
    base_med, base_best = _stats([x.episodes_per_s for x in by_workers[base_w]])
    one_med, one_best = _stats([v.steps_per_s for v in r.vector if v.kind == "one env"])
    lines = [
        f"Machine: {r.cpus} CPUs; load average (1, 5, 15 min) {_load(r.load_before)} before, "
        f"{_load(r.load_after)} after. Each rate measured {len(by_workers[base_w])} times, "
        "interleaved: median (best).",
        "",
        "## Episodes on the runner (scripted BoxPickPlace, full episodes)",
        "",
        f"| workers | episodes/s | × {base_w} worker | target 0.85·N | peak RSS per worker [MB] |",
        "|---|---|---|---|---|",
    ]
    for w, xs in by_workers.items():
        med, best = _stats([x.episodes_per_s for x in xs])
        lines.append(
            f"| {w} | {med:.3f} ({best:.3f}) | {med / base_med:.2f} ({best / base_best:.2f}) | "
            f"{0.85 * w / base_w:.2f} | {max(x.max_rss_mb for x in xs):.0f} |"
        )
    lines += [
        "",
        "## Vector envs (sub-env steps per second, rest action)",
        "",
        "| kind | workers | sub-envs | steps/s | ÷ (workers × one env) |",
        "|---|---|---|---|---|",
    ]
    kinds: dict[tuple[str, int, int], list[float]] = {}
    for v in r.vector:
        kinds.setdefault((v.kind, v.workers, v.num_envs), []).append(v.steps_per_s)
    for (kind, w, n), values in kinds.items():
        med, best = _stats(values)
        lines.append(
            f"| {kind} | {w} | {n} | {med:.0f} ({best:.0f}) | {med / (w * one_med):.2f} "
            f"({best / (w * one_best):.2f}) |"
        )
    lines += [
        "",
        "## Merging shard datasets (lerobot aggregate_datasets + our metadata)",
        "",
        "| shards | merge | workers | seconds | per shard [s] |",
        "|---|---|---|---|---|",
    ]
    for m in r.merge:
        lines.append(
            f"| {m.shards} | {m.how} | {m.workers} | {m.seconds:.2f} | {m.seconds / m.shards:.3f} |"
        )
    base = by_workers[base_w]
    per_ep = base_w / base_med  # core-seconds per episode
    rss = max(x.max_rss_mb for x in r.runner)
    flat = [m for m in r.merge if m.how == "flat"]
    per_shard = flat[-1].seconds / flat[-1].shards
    steps = np.mean([x.steps / x.episodes for x in base])
    shards = total // 10
    cores = nodes * cores_per_node
    lines += [
        "",
        f"## On paper: {total:,} episodes on a {nodes}-node cluster",
        "",
        f"Measured here: {per_ep:.2f} core-seconds per full episode ({steps:.0f} steps), "
        f"{rss:.0f} MB peak RSS per worker, {r.session_mb_per_episode:.2f} MB per recorded "
        f"episode (session .npz, no camera), {r.merge[0].shard_mb:.2f} MB per one-episode "
        f"shard dataset of {SHORT_STEPS} steps, merge {per_shard:.2f} s per small shard.",
        "",
        f"* Compute: {total:,} × {per_ep:.2f} s = {total * per_ep / 3600:.0f} core-hours; on "
        f"{nodes} nodes of {cores_per_node} cores ({cores} workers) at 0.85 efficiency: "
        f"{total * per_ep / (cores * 0.85) / 60:.0f} min.",
        f"* Memory: {cores_per_node} workers × {rss:.0f} MB = "
        f"{cores_per_node * rss / 1024:.1f} GB per node.",
        f"* Data: {total * r.session_mb_per_episode / 1024:.0f} GB of sessions, about as much "
        "again in the shards' LeRobot files; cameras add their videos.",
        f"* Merge: shards of 10 episodes → {shards:,} shards; lerobot's aggregate_datasets "
        f"loads each shard's metadata in turn on the driver, {per_shard:.2f} s per shard here "
        f"≈ {shards * per_shard / 3600:.1f} h serial — longer than the episodes. Use shards of "
        "1,000 episodes (100 shards) or merge in a tree (groups of shards merged in parallel on "
        "the cluster, then the groups).",
    ]
    return "\n".join(lines) + "\n"


def _load(load: Sequence[float]) -> str:
    return ", ".join(f"{x:.2f}" for x in load)


def as_dict(r: ScalingReport) -> dict[str, Any]:
    import dataclasses

    return dataclasses.asdict(r)
