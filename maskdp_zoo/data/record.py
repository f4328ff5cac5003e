"""Episodes recorded as a trainer runs, in the ExoRL format: how an explorer's experience
becomes a dataset."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from maskdp_zoo.data.episodes import write_episode


class EpisodeRecorder:
    """Receives a training loop's transitions (`begin` at each reset, `step` after each env
    step, `end` when the episode ends) and writes each finished episode as
    `episode_<index>_<length>.npz` in `directory`, atomically. A run resumed from a
    checkpoint writes the episodes after it again, under the same indices."""

    def __init__(self, directory: str | os.PathLike):
        self.directory = Path(directory)
        self.directory.mkdir(parents=True, exist_ok=True)
        self._rows: dict[str, list] | None = None
        self._index = -1

    def begin(self, index: int, obs: np.ndarray, info: dict) -> None:
        self._index = int(index)
        self._rows = {
            "observation": [np.asarray(obs, np.float32)],
            "action": [None],  # the reset row's action: zeros, as in ExoRL (filled in at `end`)
            "reward": [0.0],
            "discount": [1.0],
            "physics": [np.asarray(info["physics"], np.float64)],
        }

    def step(self, obs: np.ndarray, action: np.ndarray, reward: float, info: dict) -> None:
        rows = self._rows
        rows["observation"].append(np.asarray(obs, np.float32))
        rows["action"].append(np.asarray(action, np.float32))
        rows["reward"].append(float(reward))
        rows["discount"].append(float(info.get("discount", 1.0)))
        rows["physics"].append(np.asarray(info["physics"], np.float64))

    def end(self) -> Path:
        rows = self._rows
        rows["action"][0] = np.zeros_like(rows["action"][1])
        episode = {
            "observation": np.stack(rows["observation"]),
            "action": np.stack(rows["action"]),
            "reward": np.asarray(rows["reward"], np.float32)[:, None],
            "discount": np.asarray(rows["discount"], np.float32)[:, None],
            "physics": np.stack(rows["physics"]),
        }
        self._rows = None
        return write_episode(self.directory, self._index, episode)
