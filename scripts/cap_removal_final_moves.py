"""002 §IV's final moves (CapRemovalConfig.final_moves): the default simulated operator's
success count over seeded episodes, the whole sequence through to the A1 past the Aliengo:
``python scripts/cap_removal_final_moves.py --episodes 50`` (about 6 s per episode)."""

import argparse

import numpy as np

from bimanual_gym.demos.scripted import run_scripted
from bimanual_gym.envs.cap_removal import FINAL_PHASES, PHASES, CapRemovalConfig

if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--episodes", type=int, default=50)
    parser.add_argument("--seed", type=int, default=0, help="first seed")
    args = parser.parse_args()
    seeds = range(args.seed, args.seed + args.episodes)
    results = run_scripted(
        "bimanual_gym/CapRemoval-v0",
        seeds,
        strategy_name="triggers",
        progress=True,
        task=CapRemovalConfig(final_moves=True),
    )
    ok = [r for r in results if r.success]
    failures = {r.seed: r.failure or "time" for r in results if not r.success}
    print(
        f"CapRemoval with the final moves: {len(ok)}/{len(results)} successes; failures: {failures}"
    )
    for phase in FINAL_PHASES:
        d = [r.metrics[f"duration_{phase}_s"] for r in ok]
        if d:
            print(
                f"  {phase}: {np.mean(d):.1f} s mean ({min(d):.1f}-{max(d):.1f}) over the successes"
            )
    # A failure's phase durations as the metrics give them: 0 s is a phase not reached or one
    # reached in the step that ended the one before (the metrics do not tell which, so no
    # phase is called done from its duration).
    for r in results:
        if not r.success:
            phases = (*PHASES, *FINAL_PHASES)
            durations = ", ".join(f"{p} {r.metrics[f'duration_{p}_s']:.1f} s" for p in phases)
            print(f"  seed {r.seed}: {r.failure or 'time'}; phase durations: {durations}")
    open_commands = sum(r.metrics["commands_while_hands_open"] for r in results)
    print(f"  commands while both hands were open: {open_commands:g}")
