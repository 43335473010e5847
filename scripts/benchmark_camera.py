"""The env's camera frame against a bare mujoco.Renderer of the same scene, size and settings,
in one run (target: ratio <= 1.1, docs/architecture.md "Performance targets"), and what the
default render quality of small cameras saves over MuJoCo's defaults."""

from __future__ import annotations

import argparse

from bimanual_gym.benchmark import camera_benchmark
from bimanual_gym.rendering import RenderQuality


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.ArgumentDefaultsHelpFormatter
    )
    parser.add_argument("--env", default="bimanual_gym/BoxPickPlace-v0", help="env id")
    parser.add_argument("--width", type=int, default=128, help="frame width [px]")
    parser.add_argument("--height", type=int, default=96, help="frame height [px]")
    parser.add_argument("--frames", type=int, default=40, help="frames timed per repeat")
    parser.add_argument("--repeats", type=int, default=5, help="passes over the episode")
    parser.add_argument("--seed", type=int, default=0, help="seed of the scripted episode")
    parser.add_argument(
        "--full-quality",
        action="store_true",
        help="render with shadows, reflections and multisampling (MuJoCo's defaults) instead "
        "of the size's default",
    )
    args = parser.parse_args()
    quality = RenderQuality.full() if args.full_quality else None
    print(f"timing {args.frames} frames x {args.repeats} repeats of {args.env} ...", flush=True)
    result = camera_benchmark(
        args.env, args.width, args.height, args.seed, args.repeats, args.frames, quality
    )
    print(result.table())


if __name__ == "__main__":
    main()
