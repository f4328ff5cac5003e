"""Episodes recorded as a trainer runs, in the ExoRL format: how an explorer's experience
becomes a dataset."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from maskdp_zoo.data.episodes import FORMAT_VERSION, check_continues, episode_paths, write_episode, write_metadata


class EpisodeRecorder:
    """Receives a training loop's transitions (`begin` at each reset, `step` after each env
    step, `end` when the episode ends) and writes each finished episode as
    `episode_<index>_<length>.npz` in `directory`, atomically. A run resumed from a
    checkpoint writes the episodes after it again, under the same indices.

    With a `recipe` (what identifies the collection, e.g. the task and the run), the folder
    gets a metadata.json recording it and the episodes it holds, updated after each episode;
    a folder holding another collection's episodes is refused before anything is written.
    `resuming`: the run continues one begun before, so episodes with no record at all are its
    own, recorded by a version that kept none."""

    def __init__(self, directory: str | os.PathLike, recipe: dict | None = None, resuming: bool = False):
        self.directory = Path(directory)
        if recipe is not None:
            check_continues(self.directory, recipe, unrecorded_ok=resuming)
        self.directory.mkdir(parents=True, exist_ok=True)
        self.recipe = recipe
        self._rows: dict[str, list] | None = None
        self._index = -1
        self._record()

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
        path = write_episode(self.directory, self._index, episode)
        self._record()
        return path

    def _record(self) -> None:
        if self.recipe is not None:
            held = episode_paths(self.directory)
            write_metadata(self.directory, {"format_version": FORMAT_VERSION, **self.recipe, "episodes": len(held)})
