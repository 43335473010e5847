"""003's study in simulation: haptic assistance off vs on in the whiteboard tasks (see the module
bimanual_gym.studies.assistance_003 for the protocol); ``--sensitivity`` runs the table of each
subject parameter x0.5 and x1.5 (T2's headline figures) instead."""

from __future__ import annotations

import argparse
from pathlib import Path

from bimanual_gym import runner
from bimanual_gym.envs.whiteboard_cell.magnets import DETACH_FORCE_N
from bimanual_gym.studies import assistance_003 as study


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument(
        "--subjects", type=int, default=None, help="003 had 22 (default); sensitivity: 1"
    )
    parser.add_argument("--tasks", nargs="+", default=list(study.TASKS), choices=study.TASKS)
    parser.add_argument("--seed", type=int, default=0)
    runner.add_arguments(parser)  # --workers (1: in process), --ray-address
    parser.add_argument("--out", type=Path, default=Path("outputs/study_003"))
    parser.add_argument(
        "--detach-force",
        type=float,
        default=DETACH_FORCE_N,
        help=f"the magnets' limit [N]; {DETACH_FORCE_N:g} is calibrated on 003's outcomes",
    )
    parser.add_argument(
        "--sensitivity", action="store_true", help="each subject parameter x0.5 and x1.5 (T2)"
    )
    parser.add_argument(
        "--parameters", nargs="+", default=None, help="sensitivity: default every parameter"
    )
    parser.add_argument(
        "--factors", nargs="+", type=float, default=[0.5, 1.5], help="sensitivity: factors"
    )
    args = parser.parse_args()
    if args.subjects is None:
        args.subjects = 1 if args.sensitivity else 22
    if args.subjects < 1:
        parser.error("--subjects must be >= 1")
    if not args.detach_force > 0.0:
        parser.error("--detach-force must be > 0")
    if args.sensitivity:
        rows = study.sensitivity(
            args.parameters,
            args.factors,
            n_subjects=args.subjects,
            seed=args.seed,
            workers=args.workers,
            ray_address=args.ray_address,
            partial=args.out / "sensitivity_trials.jsonl",
            detach_force_n=args.detach_force,
        )
        path = study.write_sensitivity(rows, args.out)
        print(path.read_text())
        print(f"sensitivity: {path}")
        return
    subjects, trials = study.run_study(
        args.subjects,
        args.tasks,
        args.seed,
        args.workers,
        ray_address=args.ray_address,
        partial=args.out / "trials.jsonl",
        detach_force_n=args.detach_force,
    )
    paths = study.write_outputs(subjects, trials, args.out, args.detach_force)
    print(paths["summary"].read_text())
    for name, path in paths.items():
        print(f"{name}: {path}")


if __name__ == "__main__":
    main()
