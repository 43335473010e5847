"""scripts/learning_table.py: RL runs, BC runs and the scripted reference in one table."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _write(path: Path, data: dict) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(data))


def test_one_table_of_rl_bc_and_scripted(tmp_path):
    rl = tmp_path / "rl"
    _write(
        rl / "BoxPickPlace_ppo" / "result.json",
        {
            "config": {"env_id": "bimanual_gym/BoxPickPlace-v0", "algo": "ppo", "episode_s": 20.0},
            "steps": 123456,
            "train_wall_s": 1800.0,
            "final": {
                "episodes": 20,
                "success_rate": 0.1,
                "success_ci95": [0.028, 0.301],
                "metrics_mean": {"contact_time_s": 1.5},
            },
        },
    )
    _write(
        rl / "scripted_BoxPickPlace.json",
        {
            "strategy": "dual-arm",
            "episodes": 20,
            "success_rate": 1.0,
            "success_ci95": [0.84, 1.0],
            "metrics_mean": {"contact_time_s": 5.4},
        },
    )
    bc = tmp_path / "act_fixedK"
    _write(
        bc / "results.json",
        {
            "config": {"policy": "act", "target": "autonomy", "step_factor": 2.0},
            "test": {
                "name": "act fixed K",
                "target": "autonomy",
                "demos": 171,
                "train": "5000 steps, 20.0 min",
                "episodes": 100,
                "successes": 37,
                "ci95": [0.28, 0.47],
                "seeds": [200000, 200099],
                "metrics": {"contact_time_s": 4.0, "left/normal_force_var": 99.0},
                "task_options": {"start_jitter_rad": 0.03},
            },
        },
    )
    out = subprocess.run(
        [
            sys.executable,
            str(ROOT / "scripts" / "learning_table.py"),
            "--rl",
            str(rl),
            "--bc",
            f"BoxPickPlace={bc}",
        ],
        capture_output=True,
        text=True,
        check=True,
        cwd=ROOT,
    ).stdout.splitlines()
    assert out[0].startswith("| task | method |") and len(out) == 5
    ppo, scripted, act = out[2:]
    assert "RL: PPO" in ppo and "123,456 env steps, 30 min" in ppo and "2/20 = 10 % [3, 30]" in ppo
    assert "scripted operator (dual-arm)" in scripted and "20/20 = 100 % [84, 100]" in scripted
    assert "BC: act fixed K (autonomy)" in act and "37/100 = 37 % [28, 47]" in act
    assert "left/normal_force_var 99" in act and "seeds 200000-200099" in act
    assert "start_jitter_rad=0.03" in act  # the test's episodes, when not the demonstrations'
