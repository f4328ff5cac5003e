"""Task returns of a policy that acts on flat observations (an offline-RL actor, a TD3 expert),
with all episodes stepped side by side so the policy acts on one batch per step."""

from __future__ import annotations

import numpy as np

from maskdp_zoo.threads import runs_on_threads


@runs_on_threads
def episode_returns(policy, domain: str, task: str, episodes: int, seed: int, max_steps: int = 1000) -> np.ndarray:
    """Undiscounted returns [episodes]: episode j starts from ``reset(seed=seed + j)`` of the
    task env and runs to truncation (or `max_steps`). `policy.act` takes a batch [N, D]; its
    `reset()` is called first, so windowed policies start every episode afresh. `threads`:
    torch CPU threads while it runs (default 1, see `maskdp_zoo.threads`)."""
    from maskdp_envs.base import DMControlEnv

    if episodes < 1:
        raise ValueError(f"episodes must be >= 1; got {episodes}")
    envs = [DMControlEnv(domain, task) for _ in range(int(episodes))]
    try:
        obs = np.stack([env.reset(seed=int(seed) + j)[0] for j, env in enumerate(envs)])
        if hasattr(policy, "reset"):
            policy.reset()
        returns = np.zeros(len(envs))
        running = np.ones(len(envs), bool)
        for _ in range(int(max_steps)):
            actions = np.asarray(policy.act(obs), np.float32).reshape(len(envs), -1)
            for j in np.flatnonzero(running):
                obs[j], reward, terminated, truncated, _ = envs[j].step(actions[j])
                returns[j] += reward
                running[j] = not (terminated or truncated)
            if not running.any():
                break
    finally:
        for env in envs:
            env.close()
    return returns
