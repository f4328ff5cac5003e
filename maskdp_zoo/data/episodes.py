"""The ExoRL / MaskDP episode format.

One `episode_{idx}_{len}.npz` per episode with keys observation [L+1, D] float32,
action [L+1, A] float32, reward [L+1, 1] float32, discount [L+1, 1] float32 and
physics [L+1, P] float64. Index 0 is the reset step (zero action, zero reward); `len` is
L, the number of steps taken.
"""

from __future__ import annotations

import json
import os
import re
import zipfile
import zlib
from pathlib import Path

import numpy as np

from maskdp_envs import stack
from maskdp_envs.npz import atomic_write, write_npz
from maskdp_zoo.fileio import read_json_record

KEYS = ("observation", "action", "reward", "discount", "physics")
_NAME = re.compile(r"episode_(\d+)_(\d+)\.npz$")
METADATA_FILE = "metadata.json"
FORMAT_VERSION = 1


class EpisodeFormatError(ValueError):
    """An episode file that is not in the ExoRL format (missing keys, truncated, inconsistent)."""


def episode_filename(index: int, length: int) -> str:
    return f"episode_{index:06d}_{length}.npz"


def write_episode(directory: str | os.PathLike, index: int, episode: dict[str, np.ndarray]) -> Path:
    """Atomically write one episode; returns its path."""
    validate_episode(episode, where=f"episode {index}")
    length = len(episode["observation"]) - 1
    arrays = {k: np.asarray(episode[k]) for k in KEYS}
    return write_npz(Path(directory) / episode_filename(index, length), arrays)


def validate_episode(ep: dict[str, np.ndarray], where: str, dims: tuple[int, int, int] | None = None) -> None:
    missing = [k for k in KEYS if k not in ep]
    if missing:
        raise EpisodeFormatError(f"{where}: missing key(s) {missing}; ExoRL episodes hold {list(KEYS)}")
    n = len(ep["observation"])
    for k in KEYS:
        if len(ep[k]) != n:
            raise EpisodeFormatError(
                f"{where}: {k!r} has {len(ep[k])} rows but observation has {n}; "
                "every key needs one row per state (index 0 = reset)"
            )
        if not np.issubdtype(np.asarray(ep[k]).dtype, np.floating):
            raise EpisodeFormatError(f"{where}: {k!r} has dtype {np.asarray(ep[k]).dtype}; expected floats")
    if n < 2:
        raise EpisodeFormatError(f"{where}: {n} state(s); an episode needs the reset state and at least one step")
    for k in ("observation", "action", "physics"):
        if np.ndim(ep[k]) != 2:
            raise EpisodeFormatError(f"{where}: {k!r} has shape {np.shape(ep[k])}; expected (L+1, width)")
    for k in ("reward", "discount"):  # one value per row
        if np.shape(ep[k]) not in ((n,), (n, 1)):
            raise EpisodeFormatError(f"{where}: {k!r} has shape {np.shape(ep[k])}; expected ({n}, 1) or ({n},)")
    if dims is not None:
        for k, want in zip(("observation", "action", "physics"), dims):
            if ep[k].shape[1] != want:
                raise EpisodeFormatError(f"{where}: {k!r} has shape {np.shape(ep[k])}; expected (L+1, {want})")


def read_episode(path: str | os.PathLike, dims: tuple[int, int, int] | None = None) -> dict[str, np.ndarray]:
    """Read one episode file; `dims` = (obs, action, physics) sizes to check against."""
    path = Path(path)
    try:
        with np.load(path, allow_pickle=False) as z:
            ep = {k: z[k] for k in z.files}
    except (zipfile.BadZipFile, EOFError, OSError, ValueError, zlib.error) as err:
        if isinstance(err, FileNotFoundError):
            raise
        # numpy takes any file that is not a zip archive for a pickle, whose advice does not apply
        detail = "it is not a zip archive" if "allow_pickle" in str(err) else str(err)
        raise EpisodeFormatError(f"{path}: not a readable .npz episode (truncated or corrupt): {detail}") from err
    validate_episode(ep, str(path), dims)
    m = _NAME.search(path.name)
    if m and int(m.group(2)) != len(ep["observation"]) - 1:
        raise EpisodeFormatError(
            f"{path}: the name says {m.group(2)} steps but the file holds "
            f"{len(ep['observation']) - 1}; the file may be truncated"
        )
    return ep


def episode_paths(directory: str | os.PathLike) -> list[Path]:
    """Episode files of a directory, ordered by episode index."""
    directory = Path(directory)
    if not directory.is_dir():
        raise FileNotFoundError(f"{directory} is not a directory of episode_*.npz files")
    paths = [p for p in directory.glob("*.npz") if _NAME.search(p.name)]
    return sorted(paths, key=lambda p: int(_NAME.search(p.name).group(1)))


def read_episodes(directory: str | os.PathLike, dims=None, limit: int | None = None) -> list[dict[str, np.ndarray]]:
    """The episodes of `directory` in index order (the first `limit`, if given)."""
    if limit is not None and (isinstance(limit, bool) or not isinstance(limit, (int, np.integer)) or limit < 1):
        raise ValueError(f"limit counts episodes and must be an int >= 1 (or None: all); got {limit!r}")
    paths = episode_paths(directory)[:limit]
    if not paths:
        raise FileNotFoundError(f"{directory} holds no episode_<idx>_<len>.npz files")
    return [read_episode(p, dims) for p in paths]


def write_metadata(directory: str | os.PathLike, meta: dict) -> Path:
    """Write a dataset's metadata.json, with the software stack it is being built on."""
    meta = {"stack": stack.current(), **meta}
    text = json.dumps(meta, indent=2, sort_keys=True) + "\n"
    return atomic_write(Path(directory) / METADATA_FILE, lambda tmp: Path(tmp).write_text(text))


def check_continues(directory: str | os.PathLike, recipe: dict, unrecorded_ok: bool = False) -> None:
    """A folder that already holds episodes takes more only from the same collection (every
    field of `recipe` as its metadata.json records it, e.g. the same task, policy, noise and
    seed with a later start index); anything else would mix two datasets under one record.
    `unrecorded_ok`: episodes with no metadata.json at all are taken as the collection's own
    (a recording an older version made, which kept no record)."""
    held = episode_paths(directory) if Path(directory).is_dir() else []
    if not held:
        return
    meta = read_metadata(directory)
    if not meta and unrecorded_ok:
        return
    if not meta:
        raise ValueError(
            f"{directory} already holds {len(held)} episodes and no metadata.json saying how they were "
            "collected; write into an empty folder"
        )
    differs = {k: (meta.get(k), v) for k, v in recipe.items() if meta.get(k) != v}
    if differs:
        raise ValueError(
            f"{directory} already holds {len(held)} episodes of another collection (it, this call: {differs}); "
            "write into an empty folder, or continue that collection with its own arguments"
        )


def read_metadata(directory: str | os.PathLike) -> dict:
    """A dataset's metadata.json ({} if it has none); warns if it was built on another software stack."""
    meta = read_json_record(Path(directory) / METADATA_FILE, "how the dataset was built")
    if not meta:
        return {}
    stack.check(meta.get("stack"), f"dataset {directory}")
    return meta
