"""`collect`: roll a policy out in a task env and write ExoRL-format episodes."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any, Callable

import gymnasium as gym
import numpy as np
from tqdm.auto import tqdm

from maskdp_zoo.data.episodes import write_episode


def as_action_fn(policy: Any) -> Callable[[np.ndarray], np.ndarray]:
    """Accept a callable obs -> action, an object with `act(obs)`, or SB3-style `predict`."""
    if policy is None or policy == "random":
        return None
    if hasattr(policy, "act"):
        return policy.act
    if hasattr(policy, "predict"):
        return lambda obs: policy.predict(obs, deterministic=True)[0]
    if callable(policy):
        return policy
    raise TypeError(f"policy must be callable, have act() or predict(), or be 'random'; got {type(policy).__name__}")


def collect(
    env: gym.Env | str,
    policy: Any,
    episodes: int,
    action_noise: float,
    seed: int,
    out_dir: str | os.PathLike,
    start_index: int = 0,
    progress: bool = True,
) -> list[Path]:
    """Roll out `episodes` full episodes and write one `episode_{idx}_{len}.npz` each.

    Episode e is reset with seed `seed + e`, and exploration noise N(0, action_noise) per
    action dimension comes from a generator seeded by (seed, e), so any single episode can be
    rebuilt on its own, byte for byte. The stored action is the executed one (noisy, clipped
    to [-1, 1]). `policy` may be "random" for uniform actions.
    """
    if isinstance(env, str):
        env = gym.make(env)
    if episodes < 1:
        raise ValueError(f"episodes must be >= 1; got {episodes}")
    if action_noise < 0:
        raise ValueError(f"action_noise must be >= 0; got {action_noise}")
    act = as_action_fn(policy)
    space = env.action_space
    paths = []
    bar = tqdm(
        total=episodes, desc=f"collect {env.spec.id if env.spec else ''}".strip(), unit="ep", disable=not progress
    )
    for e in range(episodes):
        idx = start_index + e
        rng = np.random.default_rng([seed, idx])
        obs, info = env.reset(seed=seed + idx)
        rows = {
            "observation": [obs],
            "action": [np.zeros(space.shape, np.float32)],
            "reward": [0.0],
            "discount": [1.0],
            "physics": [info["physics"]],
        }
        done = False
        while not done:
            if act is None:
                a = rng.uniform(space.low, space.high).astype(np.float32)
            else:
                a = np.asarray(act(obs), dtype=np.float32)
                if action_noise > 0:
                    a = a + rng.normal(0.0, action_noise, size=a.shape).astype(np.float32)
            a = np.clip(a, space.low, space.high).astype(np.float32)
            obs, reward, terminated, truncated, info = env.step(a)
            for k, v in (
                ("observation", obs),
                ("action", a),
                ("reward", reward),
                ("discount", info.get("discount", 1.0)),
                ("physics", info["physics"]),
            ):
                rows[k].append(v)
            done = terminated or truncated
        episode = {
            "observation": np.asarray(rows["observation"], np.float32),
            "action": np.asarray(rows["action"], np.float32),
            "reward": np.asarray(rows["reward"], np.float32)[:, None],
            "discount": np.asarray(rows["discount"], np.float32)[:, None],
            "physics": np.asarray(rows["physics"], np.float64),
        }
        paths.append(write_episode(out_dir, idx, episode))
        bar.update(1)
        bar.set_postfix(ret=f"{episode['reward'].sum():.1f}")
    bar.close()
    return paths
