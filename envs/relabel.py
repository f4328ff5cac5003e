"""Task rewards recomputed from stored physics states, so one dataset serves every task of its
domain (ExoRL's relabelling): the states of a walker episode give its stand, walk and run
rewards alike."""

from __future__ import annotations

import numpy as np

from maskdp_envs.tasks import task_spec


def relabel_rewards(domain: str, task: str, physics) -> np.ndarray:
    """Rewards of `task` along stored physics states [T+1, P] (an episode's `physics` array,
    the reset state first): float32 [T+1, 1], 0 for the reset row, then the task's reward in
    each later state. It equals the reward the env gave when the states were recorded:
    dm-control's rewards here depend on positions and velocities only."""
    from maskdp_envs.base import DMControlEnv, check_array

    spec = task_spec(domain, task)
    physics = np.asarray(physics, dtype=np.float64)
    if physics.ndim != 2 or len(physics) < 1:
        raise ValueError(f"physics must be [T+1, {spec.physics_dim}] states of an episode; got shape {physics.shape}")
    check_array("physics states", physics, (len(physics), spec.physics_dim), f" for {spec.name}")
    env = DMControlEnv(domain, task)
    try:
        sim, task_obj = env.physics, env._dm.task
        rewards = np.zeros((len(physics), 1), np.float32)
        for t in range(1, len(physics)):
            with sim.reset_context():
                sim.set_state(physics[t])
            rewards[t, 0] = task_obj.get_reward(sim)
    finally:
        env.close()
    return rewards
