"""How episode work scales on this machine: episodes/s on the runner for 1 and 2 workers, the
shared-memory vector env against one in-process env and Gymnasium's async one, the merge cost
of 1, 10, 100 shard datasets, and a note on what a 100-node cluster would take for 100,000
episodes (bimanual_gym.scaling). Not a test: it takes a few minutes."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from bimanual_gym import scaling


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--workers", type=int, nargs="+", default=[1, 2], help="first is the base")
    parser.add_argument("--episodes", type=int, default=8, help="full episodes per runner rate")
    parser.add_argument("--envs-per-worker", type=int, default=8, help="shared-memory vector env")
    parser.add_argument("--merge", type=int, nargs="+", default=[1, 10, 100], help="shard counts")
    parser.add_argument("--repeats", type=int, default=3, help="times each rate is measured")
    parser.add_argument("--out", type=Path, default=Path("outputs/scaling"))
    args = parser.parse_args()
    report = scaling.measure(
        args.workers, args.episodes, args.envs_per_worker, args.merge, args.repeats
    )
    text = scaling.report_markdown(report)
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "results.md").write_text(text)
    (args.out / "results.json").write_text(json.dumps(scaling.as_dict(report), indent=1))
    print(text)
    print(f"written to {args.out / 'results.md'} and results.json")


if __name__ == "__main__":
    main()
