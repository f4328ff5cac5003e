"""Task rewards recomputed from stored physics states, so one dataset serves every task of its
domain (ExoRL's relabelling): the states of a walker episode give its stand, walk and run
rewards alike."""

from __future__ import annotations

from typing import Sequence

import numpy as np

from maskdp_envs.tasks import task_spec


def relabel_rewards(domain: str, task: str, physics) -> np.ndarray:
    """Rewards of `task` along stored physics states [T+1, P] (an episode's `physics` array,
    the reset state first): float32 [T+1, 1], 0 for the reset row, then the task's reward in
    each later state. It equals the reward the env gave when the states were recorded:
    dm-control's rewards here depend on positions and velocities only."""
    return relabel_tasks(domain, [task], physics)[task]


def relabel_tasks(domain: str, tasks: Sequence[str], physics) -> dict[str, np.ndarray]:
    """`relabel_rewards` for several tasks of one domain in one pass over the states (each
    state is restored once): {task: float32 [T+1, 1]}."""
    from maskdp_envs.base import DMControlEnv, check_array

    tasks = list(dict.fromkeys(tasks))
    if not tasks:
        raise ValueError("relabel_tasks needs at least one task")
    specs = [task_spec(domain, t) for t in tasks]
    physics = np.asarray(physics, dtype=np.float64)
    dim = specs[0].physics_dim
    if physics.ndim != 2 or len(physics) < 1:
        raise ValueError(f"physics must be [T+1, {dim}] states of an episode; got shape {physics.shape}")
    check_array("physics states", physics, (len(physics), dim), f" for {specs[0].name}")
    envs = [DMControlEnv(domain, t) for t in tasks]
    try:
        # one domain, one model: every task's reward reads the first env's simulator
        first = envs[0]
        rewards = {t: np.zeros((len(physics), 1), np.float32) for t in tasks}
        for i in range(1, len(physics)):
            first._backend.write_state(first._dm, physics[i])
            for t, env in zip(tasks, envs):
                rewards[t][i, 0] = env._backend.reward_at(env._dm, first._dm.physics)
    finally:
        for env in envs:
            env.close()
    return rewards
