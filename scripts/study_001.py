"""001's experiment in simulation: Test I (initial stiffness) and Test II (stiffness raised by a
fist, returned by a spread) on ShelfBricks-v0 (protocol: bimanual_gym.studies.kinect_001)."""

from __future__ import annotations

import argparse
from pathlib import Path

from bimanual_gym import runner
from bimanual_gym.studies import kinect_001 as study


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--subjects", type=int, default=10)
    parser.add_argument("--duration", type=float, default=14.0, help="seconds per run")
    parser.add_argument("--out", type=Path, default=Path("outputs/study_001"))
    runner.add_arguments(parser)
    args = parser.parse_args()
    runs = study.run_study(
        args.subjects, args.duration, runner.config_from_args(args, "study 001 runs")
    )
    args.out.mkdir(parents=True, exist_ok=True)
    table = study.table(runs)
    (args.out / "table.md").write_text(table + "\n")
    study.figure(runs, args.out / "fig13_tests.png")
    print(table)
    print(f"wrote {args.out}/table.md, {args.out}/fig13_tests.png")


if __name__ == "__main__":
    main()
