"""Gymnasium environments for MaskDP over dm-control.

Importing this package registers, for each of the eight tasks (see `maskdp_envs.tasks.TASKS`):

- ``maskdp/<domain>-<task>-v0``: the task itself (flat float32 observation in dm-control spec order);
- ``maskdp/<domain>-<task>-goal-v0``: single-goal reaching from a suite;
- ``maskdp/<domain>-<task>-multigoal-v0``: reaching 5 goals in sequence, each with its own budget;
- ``maskdp/<domain>-<task>-prompt-v0``: continuing a skill from a prompt of observed steps.

This package imports nothing from `maskdp_zoo`.
"""

import os

# Headless rendering by default; a user's own choice wins.
os.environ.setdefault("MUJOCO_GL", "egl")

# The CPU code paths the recorded numbers were made on, before numpy loads OpenBLAS.
from maskdp_envs import kernels  # noqa: E402

kernels.pin()

from maskdp_envs.registration import env_ids, register_all  # noqa: E402
from maskdp_envs.tasks import TASKS, all_tasks, task_spec  # noqa: E402

register_all()

__all__ = ["TASKS", "all_tasks", "task_spec", "env_ids"]
