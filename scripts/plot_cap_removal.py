"""002 Fig. 5-10 from one simulated CapRemoval run: ``python scripts/plot_cap_removal.py``."""

import argparse
from pathlib import Path

from bimanual_gym.studies.cap_removal_002 import plot_traces, run_traces

if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument(
        "--out", type=Path, default=Path(__file__).parents[1] / "docs/results/cap_removal_002"
    )
    args = parser.parse_args()
    traces = run_traces(args.seed)
    path = plot_traces(traces, args.out / f"fig5-10_seed{args.seed}.png")
    print(f"wrote {path} (success: {bool(traces['success'])})")
