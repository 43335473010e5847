"""Train a stable-baselines3 agent (PPO or SAC) on one of our tasks through the task-space
action with normalised observations (bimanual_gym.baselines.sb3), evaluate it on seeded
episodes, write logs, curves and result.json.

Budget: --wall-clock-s caps a run (default 7200 s: the intended full budget is <= 2 h of this
2-core machine per run); --steps caps the environment steps. Example:

    nice -n 10 python scripts/train_sb3.py --env bimanual_gym/BoxPickPlace-v0 --algo ppo \
        --wall-clock-s 900 --out docs/results/rl/BoxPickPlace_ppo
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import bimanual_gym
from bimanual_gym.baselines import sb3


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawTextHelpFormatter
    )
    parser.add_argument(
        "--env", default="bimanual_gym/BoxPickPlace-v0", choices=bimanual_gym.env_ids()
    )
    parser.add_argument("--algo", default="ppo", choices=sb3.ALGOS)
    parser.add_argument("--steps", type=int, default=1_000_000, help="environment steps (cap)")
    parser.add_argument("--wall-clock-s", type=float, default=7200.0, help="training time cap [s]")
    parser.add_argument("--episode-s", type=float, default=20.0, help="RL horizon [s]")
    parser.add_argument("--n-envs", type=int, default=None, help="processes (default: cores)")
    parser.add_argument(
        "--vec-env", default="shared_memory", choices=sb3.VEC_ENVS, help="how sub-envs are stepped"
    )
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--eval-episodes", type=int, default=20)
    parser.add_argument("--eval-every", type=int, default=100_000, help="steps between evaluations")
    parser.add_argument("--out", type=Path, help="the run's folder")
    parser.add_argument(
        "--table",
        type=Path,
        help="instead of training: print the results table of the runs under this folder",
    )
    args = parser.parse_args()
    if args.table is not None:
        print(sb3.results_table(args.table), end="")
        return
    if args.out is None:
        parser.error("--out is needed to train")
    extra = {} if args.n_envs is None else {"n_envs": args.n_envs}
    config = sb3.RLConfig(
        env_id=args.env,
        algo=args.algo,
        total_steps=args.steps,
        wall_clock_s=args.wall_clock_s,
        episode_s=args.episode_s,
        vec_env=args.vec_env,
        seed=args.seed,
        eval_episodes=args.eval_episodes,
        eval_every_steps=args.eval_every,
        **extra,
    )
    result = sb3.train(config, args.out)
    print(json.dumps({k: result[k] for k in ("steps", "train_wall_s", "final")}, indent=2))


if __name__ == "__main__":
    main()
