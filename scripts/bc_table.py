"""One results table of several ``bimanual-gym train`` runs (their test evaluations), e.g.
the variable- vs fixed-stiffness comparison: python scripts/bc_table.py runs/mlp runs/mlp_fixedK"""

from __future__ import annotations

import argparse
from pathlib import Path

from bimanual_gym.learning.evaluate import FORCE_METRICS, tabulate_runs


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("runs", type=Path, nargs="+", help="train --out folders")
    parser.add_argument(
        "--metrics", nargs="*", default=list(FORCE_METRICS), help="info['metrics'] columns"
    )
    args = parser.parse_args()
    print(tabulate_runs(args.runs, args.metrics))


if __name__ == "__main__":
    main()
