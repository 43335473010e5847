"""Main job: record scripted BoxPickPlace demonstrations, export them to a LeRobot dataset,
read it back and print a summary; also writes a rendered image of the scene."""

from __future__ import annotations

import argparse
from pathlib import Path

import bimanual_gym  # noqa: F401  (registers the envs)
from bimanual_gym import runner
from bimanual_gym.demos import render_scene
from bimanual_gym.demos.main_job import describe, run_main_job


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--env", default="bimanual_gym/BoxPickPlace-v0")
    parser.add_argument("--episodes", type=int, default=3)
    parser.add_argument("--out", type=Path, default=Path("outputs/demo"))
    parser.add_argument("--camera", default="overview", help="recorded camera ('' for none)")
    runner.add_arguments(parser)  # --workers (1: in process), --ray-address
    args = parser.parse_args()
    config = runner.config_from_args(args, "record")
    summary = run_main_job(args.env, args.episodes, args.out, args.camera or None, config)
    print(describe(summary))
    try:
        print(f"scene image      {render_scene(args.env, args.out / 'scene.png')}")
    except Exception as exc:  # no OpenGL here: the dataset above still stands
        print(f"scene image skipped: off-screen rendering unavailable ({exc})")


if __name__ == "__main__":
    main()
