"""000's study in simulation: dual- vs single-arm strategy on the box tasks (see the module
bimanual_gym.studies.strategies_000 for the protocol); ``--sensitivity`` runs the table of
every human-model parameter at ±50 % instead."""

from __future__ import annotations

import argparse
from pathlib import Path

import bimanual_gym
from bimanual_gym import runner
from bimanual_gym.policies.human_model import PARAMETER_SOURCES
from bimanual_gym.studies import strategies_000 as study


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--subjects", type=int, default=5)
    parser.add_argument("--tasks", nargs="+", default=None, help=f"default: {study.TASKS}")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path, default=Path("outputs/study_000"))
    parser.add_argument(
        "--sensitivity", action="store_true", help="each human-model parameter x0.5 and x1.5"
    )
    parser.add_argument(
        "--repetitions", type=int, default=1, help="sensitivity: per subject, task, strategy"
    )
    parser.add_argument(
        "--parameters", nargs="+", default=None, help="sensitivity: default every parameter"
    )
    parser.add_argument(
        "--factors", nargs="+", type=float, default=[0.5, 1.5], help="sensitivity: factors"
    )
    runner.add_arguments(parser)  # --workers (1: in process), --ray-address
    args = parser.parse_args()
    available = {i.split("/")[1].removesuffix("-v0") for i in bimanual_gym.env_ids()}
    tasks = args.tasks or [t for t in study.TASKS if t in available]
    unknown = sorted(set(tasks) - available)
    if unknown:
        parser.error(f"unknown task(s) {unknown}; available: {sorted(available)}")
    if args.sensitivity:
        rows = study.sensitivity(
            parameters=args.parameters or tuple(PARAMETER_SOURCES),
            factors=args.factors,
            n_subjects=args.subjects,
            repetitions=args.repetitions,
            tasks=tasks,
            seed=args.seed,
            on_row=lambda rows: study.write_sensitivity(rows, args.out, tasks),
            workers=args.workers,
            ray_address=args.ray_address,
        )
        path = study.write_sensitivity(rows, args.out, tasks)
        print(path.read_text())
        print(f"sensitivity: {path}")
        return
    subjects, blocks = study.run_study(
        args.subjects,
        tasks,
        seed=args.seed,
        workers=args.workers,
        ray_address=args.ray_address,
        partial=args.out / "blocks.partial.jsonl",
    )
    trace_task = "BoxTilt" if "BoxTilt" in tasks else tasks[0]
    paths = study.write_outputs(subjects, blocks, args.out, trace_task)
    print(paths["summary"].read_text())
    for name, path in paths.items():
        print(f"{name}: {path}")


if __name__ == "__main__":
    main()
