"""The bundled offline-RL actors in ordinary evaluation loops.

    python examples/offline_rl.py [--task walk] [--episodes 10]

Each of `maskdp-td3-walker-<task>`, `gpt-td3-walker-<task>` and `scratch-td3-walker-<task>`
(a transformer trained by offline TD3 on walker's exploratory data, from MaskDP's weights,
GPT's or random ones):

1. on its card's episodes, `episode_returns` (reset seeds 500000 + j, the episodes side by
   side, one batched call per step): this prints the return the card states;
2. in Stable-Baselines3's `evaluate_policy` on `gym.make("maskdp/walker-<task>-v0")`, as
   any SB3 agent would be (stable-baselines3 comes with the `bench` and `test` extras;
   `--sb3-episodes 0` skips this; SB3 seeds the env once and lets it reseed itself, so these
   episodes differ from the card's).

Both run on one torch thread (`threads=`, see `maskdp_zoo.threads`).
"""

from __future__ import annotations

import argparse

import gymnasium as gym

import maskdp_zoo  # registers the maskdp/... env ids
from maskdp_zoo.evaluation.returns import episode_returns
from maskdp_zoo.threads import torch_threads

CARD_SEED = 500_000  # the cards' evaluation episodes start from these reset seeds


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--task", default="walk", choices=("stand", "walk", "run"))
    p.add_argument("--episodes", type=int, default=10)
    p.add_argument("--sb3-episodes", type=int, default=3, help="episodes for evaluate_policy (0: skip it)")
    args = p.parse_args()

    for method in ("maskdp", "gpt", "scratch"):
        name = f"{method}-td3-walker-{args.task}"
        policy = maskdp_zoo.from_pretrained(name)
        returns = episode_returns(policy, "walker", args.task, args.episodes, CARD_SEED)
        seeds = f"reset seeds {CARD_SEED}..{CARD_SEED + args.episodes - 1}"
        print(f"1. {name}: {returns.mean():.1f} ± {returns.std():.1f} over {args.episodes} episodes ({seeds})")
        if args.sb3_episodes:
            try:
                from stable_baselines3.common.evaluation import evaluate_policy
            except ImportError:
                raise SystemExit(
                    "part 2 needs stable-baselines3: pip install -c constraints.txt -e '.[bench]' "
                    "(or run with --sb3-episodes 0)"
                ) from None
            from stable_baselines3.common.monitor import Monitor

            env = Monitor(gym.make(f"maskdp/walker-{args.task}-v0"))
            env.reset(seed=0)
            with torch_threads():
                mean, std = evaluate_policy(policy, env, n_eval_episodes=args.sb3_episodes)
            print(f"2. {name} in SB3's evaluate_policy: {mean:.1f} ± {std:.1f} over {args.sb3_episodes} episodes")


if __name__ == "__main__":
    main()
