"""An in-memory trajectory dataset that samples training windows.

A window of T steps pairs each state with the action taken in it (ExoRL indexing):
    states  = observation[i-1 : i-1+T]     # [T, D]
    actions = action[i : i+T]              # [T, A]
for i in 1 .. L-T+1. Several directories (a domain's tasks) concatenate into one dataset.
"""

from __future__ import annotations

import hashlib
import os
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

import numpy as np

from maskdp_zoo.data.episodes import read_episodes


@dataclass(frozen=True)
class Stats:
    """Per-dimension mean and std (std floored so constant dimensions don't blow up)."""

    mean: np.ndarray
    std: np.ndarray

    @classmethod
    def of(cls, x: np.ndarray, floor: float = 1e-3) -> "Stats":
        x = x.reshape(-1, x.shape[-1]).astype(np.float64)
        return cls(x.mean(0).astype(np.float32), np.maximum(x.std(0), floor).astype(np.float32))


class TrajectoryDataset:
    """Episodes of one domain held as arrays: `states[e]` [L+1, D], `actions[e]` [L+1, A]."""

    def __init__(
        self, episodes: Sequence[dict], task_ids: Sequence[int] | None = None, task_names: Sequence[str] = ("task",)
    ):
        if not episodes:
            raise ValueError("a TrajectoryDataset needs at least one episode")
        self.states = [np.asarray(ep["observation"], np.float32) for ep in episodes]
        self.actions = [np.asarray(ep["action"], np.float32) for ep in episodes]
        self.rewards = [np.asarray(ep["reward"], np.float32).reshape(-1) for ep in episodes]
        dims = {(s.shape[1], a.shape[1]) for s, a in zip(self.states, self.actions)}
        if len(dims) != 1:
            raise ValueError(f"episodes mix observation/action sizes {sorted(dims)}; a dataset holds one domain")
        ((self.obs_dim, self.action_dim),) = dims
        self.task_ids = np.zeros(len(episodes), np.int64) if task_ids is None else np.asarray(task_ids, np.int64)
        self.task_names = list(task_names)
        self.lengths = np.array([len(s) - 1 for s in self.states])  # steps per episode
        self._warned_short: set[int] = set()  # window lengths some episodes are too short for (warned once)

    def check_values(self, action_bound: float = 1.0) -> None:
        """Raise a ValueError naming the episode if a state, action or reward is NaN/inf, or an
        action lies outside [-action_bound, action_bound] (dm-control's action space)."""
        for e, (s, a, r) in enumerate(zip(self.states, self.actions, self.rewards)):
            if not np.isfinite(r).all():
                raise ValueError(f"episode {e} has non-finite rewards (step {int(np.argwhere(~np.isfinite(r))[0, 0])})")
            if not np.isfinite(s).all():
                raise ValueError(
                    f"episode {e} has non-finite observations (step {int(np.argwhere(~np.isfinite(s))[0, 0])})"
                )
            if not np.isfinite(a).all():
                raise ValueError(f"episode {e} has non-finite actions (step {int(np.argwhere(~np.isfinite(a))[0, 0])})")
            if np.abs(a).max(initial=0.0) > action_bound * (1 + 1e-6):
                raise ValueError(
                    f"episode {e} has actions up to {np.abs(a).max():.3g}, outside the action space "
                    f"[-{action_bound}, {action_bound}]"
                )

    def fingerprint(self) -> str:
        """sha256 over every episode's states and actions (and the task ids): what a resumed run
        checks it is still training on."""
        h = hashlib.sha256()
        for s, a, t in zip(self.states, self.actions, self.task_ids):
            h.update(np.asarray(s.shape, np.int64).tobytes() + np.int64(t).tobytes())
            h.update(np.ascontiguousarray(s).tobytes())
            h.update(np.ascontiguousarray(a).tobytes())
        return h.hexdigest()

    @classmethod
    def from_directories(
        cls,
        directories: Sequence[str | os.PathLike] | str | os.PathLike,
        limit: int | None = None,
        names: Sequence[str] | None = None,
    ) -> "TrajectoryDataset":
        """Load one directory, or several (e.g. a domain's tasks) concatenated for multi-task
        training; `names` labels them (default: the directory names)."""
        if isinstance(directories, (str, os.PathLike)):
            directories = [directories]
        if names is not None and len(names) != len(directories):
            raise ValueError(f"{len(names)} names for {len(directories)} directories; give one name per directory")
        episodes, ids = [], []
        for i, d in enumerate(directories):
            eps = read_episodes(d, limit=limit)
            episodes += eps
            ids += [i] * len(eps)
        return cls(episodes, ids, list(names) if names else [Path(d).name for d in directories])

    @classmethod
    def from_minari(cls, dataset_id: str, root=None) -> "TrajectoryDataset":
        """Load a local Minari dataset (flat observations), e.g. one `maskdp-zoo export
        --format minari` wrote; `root` as in `maskdp_zoo.data.minari_io`."""
        from maskdp_zoo.data.minari_io import from_minari

        return cls(from_minari(dataset_id, root), task_names=[dataset_id])

    def __len__(self) -> int:
        return len(self.states)

    @property
    def num_steps(self) -> int:
        return int(self.lengths.sum())

    def state_stats(self) -> Stats:
        return Stats.of(np.concatenate(self.states))

    def action_stats(self) -> Stats:
        return Stats.of(np.concatenate([a[1:] for a in self.actions]))

    def window(self, episode: int, i: int, T: int) -> tuple[np.ndarray, np.ndarray]:
        """The window starting at action index i (1-based): states [T, D], actions [T, A]."""
        if not 1 <= i <= self.lengths[episode] - T + 1:
            raise ValueError(f"window start {i} out of range for T={T} in an episode of {self.lengths[episode]} steps")
        return self.states[episode][i - 1 : i - 1 + T], self.actions[episode][i : i + T]

    def sample(self, batch_size: int, T: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
        """B windows drawn uniformly over all valid (episode, start) pairs: states [B, T, D], actions [B, T, A].
        Episodes shorter than T steps hold no window and are never drawn (a warning says so, once per T)."""
        counts = np.maximum(self.lengths - T + 1, 0)
        if not counts.any():
            raise ValueError(
                f"window length T={T} exceeds every episode (the longest has {self.lengths.max()} steps); "
                f"this model needs episodes of at least {T} steps"
            )
        short = np.flatnonzero(counts == 0)
        if short.size and T not in self._warned_short:
            self._warned_short.add(T)
            warnings.warn(
                f"{short.size} of {len(self.lengths)} episodes are shorter than the {T}-step window and are never "
                f"sampled (episode {int(short[0])} has {int(self.lengths[short[0]])} steps)",
                stacklevel=3,
            )
        flat = rng.integers(0, counts.sum(), size=batch_size)
        ep = np.searchsorted(np.cumsum(counts), flat, side="right")
        start = flat - np.concatenate([[0], np.cumsum(counts)[:-1]])[ep] + 1
        states = np.stack([self.states[e][s - 1 : s - 1 + T] for e, s in zip(ep, start)])
        actions = np.stack([self.actions[e][s : s + T] for e, s in zip(ep, start)])
        return states, actions
