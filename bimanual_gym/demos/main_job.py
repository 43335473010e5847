"""The README's main job: record scripted demonstrations in shards on the runner (each shard
exported to LeRobot), merge the shards into one dataset, read it back."""

from __future__ import annotations

import dataclasses
import shutil
import sys
from dataclasses import dataclass
from pathlib import Path

from bimanual_gym import runner
from bimanual_gym.demos.collect import CollectPlan, collect, summary
from bimanual_gym.demos.recording import episode_paths


@dataclass(frozen=True)
class DemoSummary:
    session: Path
    dataset: Path | None
    episodes: int
    frames: int
    successes: int
    fps: int
    features: tuple[str, ...]


def record_demonstrations(
    env_id: str,
    episodes: int,
    session: Path,
    strategy_name: str = "dual-arm",
    camera: str | None = None,
    progress: bool = True,
    config: runner.RunnerConfig | None = None,
    dataset: Path | None = None,
) -> int:
    """Scripted episodes (seeds 0 .. episodes - 1) into a fresh session folder, and into the
    LeRobot dataset ``dataset`` when given, through the runner (``config``: in process by
    default); returns the number of successes."""
    for path in (session, dataset):
        if path is not None and path.exists():
            shutil.rmtree(path)
    plan = CollectPlan(
        env_id,
        episodes,
        strategy=strategy_name,
        camera=camera,
        dataset=dataset,
        repo_id="local/bimanual_gym_demo",
    )
    config = config or runner.RunnerConfig(desc="record")
    result = collect(plan, session, dataclasses.replace(config, progress=progress))
    if progress:
        print(summary(result), file=sys.stderr)
    if result.failures or runner.failures(result.jobs):
        raise RuntimeError(f"the main job's recording failed:\n{summary(result)}")
    return sum(e.success for e in result.episodes)


def run_main_job(
    env_id: str,
    episodes: int,
    out: Path,
    camera: str | None = "overview",
    config: runner.RunnerConfig | None = None,
) -> DemoSummary:
    """Record in shards (each exported through lerobot's LeRobotDataset), merge them into one
    dataset (lerobot's aggregate_datasets), read the dataset back."""
    from bimanual_gym.demos import lerobot_export

    session, dataset_root = out / "session", out / "lerobot"
    record_demonstrations(
        env_id, episodes, session, camera=camera, config=config, dataset=dataset_root
    )
    dataset = lerobot_export.read_back(dataset_root)
    meta = lerobot_export.export_metadata(dataset_root)
    successes = sum(bool(e["success"]) for e in meta["episodes"])
    return DemoSummary(
        session=session,
        dataset=dataset_root,
        episodes=dataset.num_episodes,
        frames=dataset.num_frames,
        successes=successes,
        fps=dataset.fps,
        features=tuple(dataset.features),
    )


def describe(summary: DemoSummary) -> str:
    n = summary.episodes
    return "\n".join(
        [
            f"LeRobot dataset  {summary.dataset}",
            f"episodes         {n} ({len(episode_paths(summary.session))} recorded in "
            f"{summary.session})",
            f"frames           {summary.frames} at {summary.fps} fps",
            f"success rate     {summary.successes}/{n} ({100.0 * summary.successes / n:.0f} %)",
            f"features         {', '.join(summary.features)}",
        ]
    )
