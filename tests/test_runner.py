"""The runner (bimanual_gym.runner) and sharded collect (bimanual_gym.demos.collect): in
process and on a local Ray of 2 CPUs that these tests start and stop themselves."""

from __future__ import annotations

import json
import os
import sys
from pathlib import Path

import numpy as np
import pytest

from bimanual_gym import runner
from bimanual_gym.demos import collect
from bimanual_gym.demos.recording import episode_paths, load_episode

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
import runner_jobs  # noqa: E402  (Ray workers import it by name: see local_ray)

ENV = "bimanual_gym/BoxPickPlace-v0"
SHORT = {"max_episode_steps": 20}


@pytest.fixture(scope="module")
def local_ray():
    """A local Ray instance of 2 CPUs for this module; its workers import this worktree's
    package and tests/runner_jobs.py (PYTHONPATH, inherited by the processes Ray starts)."""
    ray = pytest.importorskip("ray")
    old = os.environ.get("PYTHONPATH")
    os.environ["PYTHONPATH"] = os.pathsep.join([str(HERE.parent), str(HERE), *filter(None, [old])])
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False, configure_logging=False)
    yield ray
    ray.shutdown()
    if old is None:
        os.environ.pop("PYTHONPATH")
    else:
        os.environ["PYTHONPATH"] = old


def _episode_jobs(seeds, **kwargs):
    return [runner.Job(runner_jobs.short_episode, {"seed": s, **kwargs}, seed=s) for s in seeds]


def _same(a: dict, b: dict) -> bool:
    return np.array_equal(a["actions"], b["actions"]) and a["metrics"] == b["metrics"]


def test_in_process_results_in_order_and_a_raising_job_is_reported_with_its_seed(tmp_path):
    jobs = _episode_jobs([3, 4])
    jobs.insert(1, runner.Job(runner_jobs.raises, {"seed": 7}, seed=7, label="bad"))
    partial = tmp_path / "partial.jsonl"
    results = runner.run(jobs, runner.RunnerConfig(progress=False, partial=partial))
    assert [r.seed for r in results] == [3, 7, 4] and [r.ok for r in results] == [1, 0, 1]
    assert "RuntimeError: episode 7 diverged" in results[1].error
    rows = runner.read_partial(partial)
    assert [(r["index"], r["ok"]) for r in rows] == [(0, True), (1, False), (2, True)]
    assert len(rows[0]["value"]["actions"]) == runner_jobs.STEPS
    table = runner.summary_table(results, wall_s=1.0)
    assert "failed: job 1 bad seed 7: RuntimeError: episode 7 diverged" in table
    with pytest.raises(ValueError, match="workers"):
        runner.RunnerConfig(workers=0)


def test_one_and_two_workers_give_the_same_episodes_bit_for_bit(local_ray):
    seeds = [0, 1, 2, 3]
    alone = runner.run(_episode_jobs(seeds), runner.RunnerConfig(progress=False))
    split = runner.run(_episode_jobs(seeds), runner.RunnerConfig(workers=2, progress=False))
    assert [r.seed for r in split] == seeds and all(r.ok for r in split)
    assert all(_same(a.value, b.value) for a, b in zip(alone, split, strict=True))
    assert {r.value["pid"] for r in split}.isdisjoint({os.getpid()})  # ran on Ray's workers


def test_a_killed_worker_s_episode_is_run_again_elsewhere(local_ray, tmp_path):
    marker = tmp_path / "killed"
    jobs = _episode_jobs([0, 2, 3])
    jobs.insert(
        1, runner.Job(runner_jobs.short_episode, {"seed": 1, "kill_marker": str(marker)}, 1)
    )
    partial = tmp_path / "partial.jsonl"
    results = runner.run(jobs, runner.RunnerConfig(workers=2, progress=False, partial=partial))
    assert marker.exists()  # the first attempt was killed mid-episode
    assert all(r.ok for r in results) and [r.seed for r in results] == [0, 1, 2, 3]
    assert results[1].value["pid"] != int(marker.read_text())  # another process finished it
    reference = runner_jobs.short_episode(1)
    assert _same(results[1].value, reference)  # nothing lost: the same episode
    assert sorted(r["index"] for r in runner.read_partial(partial)) == [0, 1, 2, 3]  # once each


def _plan(**kw) -> collect.CollectPlan:
    return collect.CollectPlan(
        ENV, **{"episodes": 4, "shard_episodes": 1, "env_kwargs": SHORT} | kw
    )


def _session_arrays(path: Path) -> list[dict]:
    out = []
    for p in episode_paths(path):
        episode = load_episode(p)
        out.append({**episode.arrays, "meta": json.dumps(episode.meta, sort_keys=True)})
    return out


def _same_sessions(a: Path, b: Path) -> bool:
    ea, eb = _session_arrays(a), _session_arrays(b)
    return len(ea) == len(eb) and all(
        x.keys() == y.keys() and all(np.array_equal(x[k], y[k]) for k in x)
        for x, y in zip(ea, eb, strict=True)
    )


def test_collect_on_two_workers_records_what_one_process_does(local_ray, tmp_path):
    quiet = runner.RunnerConfig(progress=False)
    one = collect.collect(_plan(), tmp_path / "one", quiet)
    two = collect.collect(_plan(), tmp_path / "two", runner.RunnerConfig(workers=2, progress=False))
    assert [e.seed for e in two.episodes] == [0, 1, 2, 3] == [e.seed for e in one.episodes]
    assert _same_sessions(tmp_path / "one", tmp_path / "two")
    assert not (tmp_path / "two" / collect.STAGING).exists()  # merged, staging removed
    seeds = [load_episode(p).meta["seed"] for p in episode_paths(tmp_path / "two")]
    assert seeds == [0, 1, 2, 3]


def test_an_interrupted_collect_resumes_from_its_complete_shards(tmp_path, monkeypatch):
    quiet = runner.RunnerConfig(progress=False)
    real = collect.record_shard
    ran = []

    def interrupted(plan, shard, seeds, out):
        if shard == 2:
            raise KeyboardInterrupt
        ran.append(shard)
        return real(plan, shard, seeds, out)

    monkeypatch.setattr(collect, "record_shard", interrupted)
    with pytest.raises(KeyboardInterrupt):
        collect.collect(_plan(), tmp_path / "s", quiet)
    assert len(episode_paths(tmp_path / "s")) == 2  # shards 0 and 1 merged as they finished
    with pytest.raises(collect.PlanMismatchError, match="episodes"):
        collect.collect(_plan(episodes=5), tmp_path / "s", quiet)
    monkeypatch.setattr(collect, "record_shard", lambda **kw: ran.append(kw["shard"]) or real(**kw))
    result = collect.collect(_plan(), tmp_path / "s", quiet)
    assert ran == [0, 1, 2, 3]  # nothing ran twice
    assert sum(s.resumed for s in result.shards) == 2 and len(result.jobs) == 2
    collect.collect(_plan(), tmp_path / "whole", quiet)
    assert _same_sessions(tmp_path / "s", tmp_path / "whole")  # nothing lost or duplicated
    # a later collect appends with new seeds, as before
    again = collect.collect(_plan(episodes=1), tmp_path / "s", quiet)
    assert again.first_index == 4 and [e.seed for e in again.episodes] == [4]


def test_an_episode_that_raises_is_reported_with_its_seed(tmp_path, monkeypatch):
    from bimanual_gym.demos import scripted

    real = scripted.run_episode

    def flaky(env, operator, seed, **kw):
        if seed == 1:
            raise FloatingPointError("simulation diverged")
        return real(env, operator, seed, **kw)

    monkeypatch.setattr(scripted, "run_episode", flaky)
    result = collect.collect(
        _plan(episodes=3, shard_episodes=3), tmp_path, runner.RunnerConfig(progress=False)
    )
    assert [f.seed for f in result.failures] == [1]
    assert [e.seed for e in result.episodes] == [0, 2]
    assert [load_episode(p).meta["seed"] for p in episode_paths(tmp_path)] == [0, 2]
    assert "raised: seed 1: FloatingPointError: simulation diverged" in collect.summary(result)


def test_shard_datasets_merge_into_one_lerobot_dataset_that_replays_bit_exact(tmp_path):
    pytest.importorskip("lerobot")
    from bimanual_gym.demos import lerobot_export as lx

    plan = _plan(episodes=3, shard_episodes=1, dataset=tmp_path / "unused")
    out = tmp_path / "s"
    shards = []
    for k, seeds in enumerate(plan.shards(0)):
        collect.record_shard(plan, k, seeds, str(out))
        collect.merge_shard_session(out, k)
        shards.append(collect.shard_dir(out, k) / "lerobot")
    # groups [0, 1] and [2] merged, then the two groups: both of merge_tree's levels, and
    # merge_datasets (its last level, the flat merge of collect) on merged datasets too
    tree = collect.merge_tree(
        shards, tmp_path / "tree", "local/bimanual_gym", runner.RunnerConfig(progress=False), 2
    )
    lx.export_session(out, "local/bimanual_gym", tmp_path / "single", progress=False)
    single = lx.read_back(tmp_path / "single")
    dataset = lx.read_back(tree)  # lerobot's LeRobotDataset
    assert dataset.num_episodes == 3 and dataset.num_frames == 3 * 20
    meta = lx.export_metadata(tree)
    assert [e["seed"] for e in meta["episodes"]] == [0, 1, 2]
    assert [e["episode_index"] for e in meta["episodes"]] == [0, 1, 2]
    assert [e["shard"] for e in meta["episodes"]] == [s.parent.name for s in shards]
    assert meta["merged_from_shards"] == 3
    for i in range(3):  # what one export of the merged session holds, frame for frame
        a, b = lx.episode_arrays(dataset, i), lx.episode_arrays(single, i)
        assert a.keys() == b.keys() and all(np.array_equal(a[k], b[k]) for k in a)
        assert np.array_equal(lx.exact_actions(tree, i), lx.exact_actions(single.root, i))
    recorded, replayed = lx.replay_dataset_episode(tree, 2)  # from the merged dataset alone
    assert np.array_equal(recorded, replayed)


def test_cli_collect_on_two_workers(local_ray, tmp_path, capsys):
    from bimanual_gym.cli import main
    from bimanual_gym.demos.serialize import save_env_kwargs

    kwargs = save_env_kwargs(tmp_path / "short.json", max_episode_steps=10)
    out = tmp_path / "s"
    args = ["collect", "--episodes", "3", "--shard-episodes", "2", "--out", str(out)]
    assert main([*args, "--env-kwargs", str(kwargs), "--workers", "2"]) == 0
    text = capsys.readouterr().out
    assert f"3 episode(s) recorded in {out}" in text and "2 complete" in text
    assert [load_episode(p).meta["seed"] for p in episode_paths(out)] == [0, 1, 2]
    assert not (out / collect.STAGING).exists()


def test_without_ray_the_error_names_the_extra(tmp_path, monkeypatch, capsys):
    from bimanual_gym.cli import main

    monkeypatch.setitem(sys.modules, "ray", None)  # import ray -> ImportError
    with pytest.raises(ImportError, match=r"bimanual_gym\[ray\]"):
        runner.run(_episode_jobs([0]), runner.RunnerConfig(workers=2, progress=False))
    out = tmp_path / "s"
    assert main(["collect", "--episodes", "1", "--workers", "2", "--out", str(out)]) == 1
    assert "pip install 'bimanual_gym[ray]'" in capsys.readouterr().err
    assert not out.exists()  # nothing recorded, nothing to resume: the folder is removed
