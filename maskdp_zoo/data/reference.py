"""The expert's reference return for prompt suites: its own deterministic return from each
prompt's start state over the scored horizons (20 / 40 / 60 steps)."""

from __future__ import annotations

import numpy as np

from maskdp_envs.base import DMControlEnv


def expert_reference_returns(suite, expert, horizons=None) -> np.ndarray:
    """[N, H] cumulative task reward of `expert` (anything with `act`) from each start state."""
    horizons = tuple(horizons or suite.horizons)
    env = DMControlEnv(suite.domain, suite.task)
    env.reset(seed=0)
    out = np.zeros((len(suite), len(horizons)))
    for i, start in enumerate(suite.arrays["start_physics"]):
        obs, _ = env.reset(options={"physics": start})
        rewards = []
        for _ in range(max(horizons)):
            obs, r, *_ = env.step(expert.act(obs))
            rewards.append(r)
        out[i] = [np.sum(rewards[:h]) for h in horizons]
    return out
