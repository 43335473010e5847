"""One results table of several ``bimanual-gym train`` runs (their test evaluations), e.g.
the variable- vs fixed-stiffness comparison: python scripts/bc_table.py runs/mlp runs/mlp_fixedK"""

from __future__ import annotations

import argparse
from pathlib import Path

from bimanual_gym.learning.evaluate import (
    FORCE_METRICS,
    demonstrator_row,
    results_table,
    tabulate_runs,
)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("runs", type=Path, nargs="+", help="train --out folders")
    parser.add_argument(
        "--metrics", nargs="*", default=list(FORCE_METRICS), help="info['metrics'] columns"
    )
    parser.add_argument(
        "--scripted",
        type=int,
        default=0,
        help="also the demonstrator (the scripted operator) on the first N test seeds",
    )
    parser.add_argument("--env", default="bimanual_gym/BoxPickPlace-v0")
    parser.add_argument("--seed", type=int, default=200_000, help="first test seed")
    args = parser.parse_args()
    table = tabulate_runs(args.runs, args.metrics)
    if args.scripted:
        row = demonstrator_row(args.env, range(args.seed, args.seed + args.scripted))
        table += "\n" + results_table([row], args.metrics).splitlines()[-1]
    print(table)


if __name__ == "__main__":
    main()
