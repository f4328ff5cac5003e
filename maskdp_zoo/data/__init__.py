"""Trajectory data: the ExoRL episode format, an in-memory windowed dataset, and `collect`."""

from maskdp_zoo.data.collect import collect
from maskdp_zoo.data.dataset import Stats, TrajectoryDataset
from maskdp_zoo.data.episodes import (
    EpisodeFormatError,
    episode_paths,
    read_episode,
    read_episodes,
    read_metadata,
    write_episode,
    write_metadata,
)

__all__ = [
    "collect",
    "TrajectoryDataset",
    "Stats",
    "EpisodeFormatError",
    "read_episode",
    "read_episodes",
    "write_episode",
    "episode_paths",
    "read_metadata",
    "write_metadata",
]
