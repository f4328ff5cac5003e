"""Load a bundled zoo model and drop it into ordinary Gymnasium loops.

    python examples/quickstart.py [--model maskdp-walker] [--baseline goal-mlp-walker] [--task walker-walk]

1. a plain gym loop on one goal-reaching episode;
2. the same policy on 4 goal envs in a `gymnasium.vector.SyncVectorEnv`, through the SB3-style
   `predict(obs, state, episode_start)`;
3. the one-line comparison against a baseline on the bundled suite (seed 0, first 8 entries).
"""

from __future__ import annotations

import argparse

import gymnasium as gym
import numpy as np

import maskdp_zoo  # registers the maskdp/... env ids
from maskdp_zoo.evaluation import evaluate


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--model", default="maskdp-walker")
    p.add_argument("--baseline", default="goal-mlp-walker")
    p.add_argument("--task", default="walker-walk")
    args = p.parse_args()

    policy = maskdp_zoo.from_pretrained(args.model)  # MaskDP.from_pretrained(...) for a MaskDP checkpoint
    env_id = f"maskdp/{args.task}-goal-v0"

    # 1. A plain gym loop.
    env = gym.make(env_id)  # the bundled goal suite of this task, seed 0
    obs, info = env.reset(seed=0)
    policy.reset()
    done = False
    while not done:
        obs, reward, terminated, truncated, info = env.step(policy.act(obs))
        done = terminated or truncated
    print(f"1. {args.model} on {env_id}: min distance to the goal {info['min_distance']:.3f} in {info['step']} steps")

    # 2. A vector env: 4 episodes side by side, one batched call per step.
    envs = gym.vector.SyncVectorEnv([lambda: gym.make(env_id) for _ in range(4)])
    obs, _ = envs.reset(seed=0)
    starts, ended, finished, state = np.ones(4, bool), np.zeros(4, bool), {}, None
    while len(finished) < 4:
        actions, state = policy.predict(obs, state, episode_start=starts)
        obs, rewards, terminated, truncated, infos = envs.step(actions)
        # Gymnasium's default NEXT_STEP autoreset: a sub-env that ended resets in the step after,
        # whose observation is its new episode's first (the action in between is ignored)
        starts, ended = ended, terminated | truncated
        for k in np.flatnonzero(ended):
            finished.setdefault(int(k), round(float(infos["min_distance"][k]), 3))  # each sub-env's first episode
    print(f"2. vector env, sub-envs seeded 0..3: min distances {[finished[k] for k in range(4)]}")

    # 3. One line per method: the same suite entries and budgets for both.
    for name in (args.model, args.baseline):
        summary = evaluate(maskdp_zoo.from_pretrained(name), args.task, "goal", seeds=(0,), limit=8, progress=False)
        print(f"3. {name}: mean min distance {summary['summary']['distance']['mean']:.3f} (suite seed 0, 8 entries)")


if __name__ == "__main__":
    main()
