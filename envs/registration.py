"""Registration of the `maskdp/...` ids with Gymnasium."""

from __future__ import annotations

import gymnasium as gym

from maskdp_envs.tasks import all_tasks

ENTRY_POINTS = {  # id suffix -> the env class (the task itself, then one per suite kind)
    "": "maskdp_envs.base:DMControlEnv",
    "-goal": "maskdp_envs.goal:GoalReachingEnv",
    "-multigoal": "maskdp_envs.multigoal:MultiGoalEnv",
    "-prompt": "maskdp_envs.prompt:PromptEnv",
}
# Step limits are enforced by the envs themselves (truncation), so no TimeLimit wrapper.


def env_ids() -> list[str]:
    return [f"maskdp/{d}-{t}{k}-v0" for d, t in all_tasks() for k in ENTRY_POINTS]


def register_all() -> None:
    for domain, task in all_tasks():
        for suffix, entry_point in ENTRY_POINTS.items():
            env_id = f"maskdp/{domain}-{task}{suffix}-v0"
            if env_id not in gym.registry:
                gym.register(
                    env_id, entry_point=entry_point, kwargs={"domain": domain, "task": task}, disable_env_checker=False
                )
