"""Issue 17 point 5's study: a degraded operator with and without the vision-based grasp
alignment (bimanual_gym.studies.bin_vision_004); writes a CSV and a summary."""

from __future__ import annotations

import argparse
import csv
import json
from pathlib import Path

from bimanual_gym.studies.bin_vision_004 import plot, run, summary


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--episodes", type=int, default=100)
    parser.add_argument("--out", type=Path, default=Path("docs/results/bin_vision"))
    args = parser.parse_args()
    rows = run(args.episodes, progress=lambda line: print(line, flush=True))
    args.out.mkdir(parents=True, exist_ok=True)
    with open(args.out / "episodes.csv", "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    result = summary(rows)
    (args.out / "summary.json").write_text(json.dumps(result, indent=2) + "\n")
    plot(rows, args.out / "success.png")
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
