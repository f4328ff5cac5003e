"""What a task policy (a TD3 expert, an offline-RL actor) acts on: the current state."""

from __future__ import annotations

import numpy as np


def task_state(observation, who: str) -> tuple[np.ndarray, str]:
    """What a task policy (a TD3 expert, an offline-RL actor) acts on, as a finite float32 array,
    and its name for errors: a plain task env's flat observation, or the current state, the
    "observation" entry, of a goal, multigoal or prompt env's Dict observation (goals and
    prompts unread). The caller checks the shape."""
    name = "observation"
    if isinstance(observation, dict):
        if "observation" not in observation:
            raise ValueError(
                f"{who} acts on the current state, 'observation', of a Dict observation; got keys {sorted(observation)}"
            )
        observation, name = observation["observation"], "observation['observation']"
    try:
        x = np.asarray(observation, dtype=np.float32)
    except (TypeError, ValueError) as err:
        raise ValueError(f"{name} is not a numeric array: {err}") from None
    if not np.isfinite(x).all():
        raise ValueError(f"{name} contains NaN or inf")
    if x.ndim == 2 and len(x) == 0:
        raise ValueError(f"{name} is an empty batch, shape {x.shape}; {who} acts on at least one env's")
    return x, name
