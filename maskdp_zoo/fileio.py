"""Files: atomic writes (a temporary file in the target folder, fsynced, then renamed into
place, so a reader or a crash never sees half a file; `atomic_write` is the envs package's,
which imports nothing from maskdp_zoo), `sha256` of a file's exact bytes, and the one CSV log
every trainer appends to."""

from __future__ import annotations

import csv
import hashlib
import json
import os
from pathlib import Path

from maskdp_envs.npz import atomic_write

__all__ = ["append_csv", "atomic_write", "atomic_write_text", "cut_csv", "read_csv", "read_json_record", "sha256"]


def atomic_write_text(path: str | os.PathLike, text: str) -> Path:
    return atomic_write(path, lambda tmp: Path(tmp).write_text(text))


def sha256(path: str | os.PathLike) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def append_csv(path: str | os.PathLike, row: dict, columns: list[str] | None = None) -> None:
    """Append `row` to the CSV log at `path`. A new file gets a header (`columns`, else the
    row's keys); an existing one keeps its own columns (a missing value is left empty, a key
    it lacks is dropped)."""
    path = Path(path)
    new = not path.exists() or path.stat().st_size == 0
    if new:
        fields = list(columns or row)
    else:
        with open(path, newline="") as f:
            fields = next(csv.reader(f))
    with open(path, "a", newline="") as f:
        w = csv.DictWriter(f, fieldnames=fields, extrasaction="ignore", restval="")
        if new:
            w.writeheader()
        w.writerow(row)


def cut_csv(path: str | os.PathLike, last_step: int) -> None:
    """Drop the rows of a CSV log logged after `last_step` (its "step" column), atomically: a run
    resumed from the checkpoint at that step logs them again."""
    path = Path(path)
    if not path.exists() or path.stat().st_size == 0:
        return
    with open(path, newline="") as f:
        reader = csv.DictReader(f)
        fields, rows = reader.fieldnames or [], list(reader)
    kept = [r for r in rows if int(float(r["step"])) <= last_step]
    if len(kept) == len(rows):
        return

    def write(tmp: str) -> None:
        with open(tmp, "w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=fields, extrasaction="ignore", restval="")
            w.writeheader()
            w.writerows(kept)

    atomic_write(path, write)


def read_csv(path: str | os.PathLike) -> list[dict]:
    """The rows of a CSV log as dicts of strings ([] when there is no file)."""
    if not Path(path).exists():
        return []
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def read_json_record(path: str | os.PathLike, what: str) -> dict:
    """A small JSON object kept beside results ({} when there is no file); `what` says what it
    records, for the error a corrupt or foreign file gets."""
    path = Path(path)
    if not path.exists():
        return {}
    try:
        record = json.loads(path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as e:
        raise ValueError(f"{path} is not valid JSON ({e}); it records {what}") from e
    if not isinstance(record, dict):
        raise ValueError(f"{path} holds a JSON {type(record).__name__}; expected an object that records {what}")
    return record
