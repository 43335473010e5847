"""Env steps/s, real-time factor and env/raw-MuJoCo cost ratio (target: env step <= 1.2x the raw
mj_step x substeps from the same states, docs/architecture.md "Performance targets");
``--profile``: where a step's time goes instead, stage by stage (decode, autonomy, controller,
task, feedback, observation, info)."""

from __future__ import annotations

import argparse
import os

# The timing runs pinned to one core (bimanual_gym.benchmark): a multi-threaded BLAS would
# time-slice its threads on that core, and its threads' spinning after a call slows the raw
# physics timed next (ShelfBricks-v0's decode: env step 5.6 ms, raw 0.85 ms with OpenBLAS's
# threads; 3.0 ms and 0.55 ms with one). Set before numpy is first imported.
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import bimanual_gym  # noqa: E402
from bimanual_gym.benchmark import benchmark, profile  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument(
        "--env", default="bimanual_gym/BoxPickPlace-v0", help="an env id, or 'all' for every env"
    )
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument(
        "--profile",
        action="store_true",
        help="time each stage of the env step (CPU time per step) instead of the ratio",
    )
    args = parser.parse_args()
    env_ids = bimanual_gym.env_ids() if args.env == "all" else [args.env]
    for i, env_id in enumerate(env_ids):
        if i:
            print()
        run = profile if args.profile else benchmark
        print(run(env_id, args.seed, args.repeats).table(), flush=True)


if __name__ == "__main__":
    main()
