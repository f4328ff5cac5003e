"""Argument helpers shared by subcommands."""

from __future__ import annotations

import argparse
import json
import tempfile
from pathlib import Path

from maskdp_envs.tasks import TASKS, check_task


def _number(cast, minimum, inclusive: bool, what: str):
    """An argparse type: a finite `cast` number above `minimum` (or equal, if `inclusive`)."""

    def parse(value: str):
        try:
            x = cast(value)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected {what}; got {value!r}") from None
        if not (x >= minimum if inclusive else x > minimum) or x == float("inf"):
            raise argparse.ArgumentTypeError(f"expected {what}; got {x}")
        return x

    parse.__name__ = what.replace(" ", "_")
    return parse


positive_int = _number(int, 1, True, "a positive integer")  # counts, steps, horizons, sizes
nonnegative_int = _number(int, 0, True, "an integer >= 0")  # seeds, indices
positive_float = _number(float, 0.0, False, "a positive number")  # learning rates
nonnegative_float = _number(float, 0.0, True, "a number >= 0")  # noise scales


def parse_task(value: str) -> tuple[str, str]:
    """'walker-walk' -> ('walker', 'walk'); tasks may contain underscores (cheetah-run_backward)."""
    domain, sep, task = value.partition("-")
    try:
        if not sep:
            raise ValueError(f"expected <domain>-<task>, e.g. walker-walk; got {value!r}")
        check_task(domain, task)
    except ValueError as err:
        raise argparse.ArgumentTypeError(str(err)) from None
    return domain, task


def parse_tasks(value: str) -> list[tuple[str, str]]:
    """A task ('walker-walk') or a whole domain ('walker')."""
    if value in TASKS:
        return [(value, t) for t in TASKS[value]]
    return [parse_task(value)]


TASK_HELP = "task as <domain>-<task>: " + ", ".join(f"{d}-{t}" for d, ts in TASKS.items() for t in ts)
TASKS_HELP = TASK_HELP + "; or a domain (" + ", ".join(TASKS) + ") for all its tasks"


def parse_overrides(text: str | None) -> dict:
    """--set's JSON object of config fields ('{"goal_slack": 0}'), or {} when not given."""
    if not text:
        return {}
    try:
        value = json.loads(text)
    except ValueError as e:
        raise SystemExit(f"--set needs a JSON object such as '{{\"goal_slack\": 0}}'; got {text!r} ({e})")
    if not isinstance(value, dict):
        raise SystemExit(f"--set needs a JSON object of config fields; got {text!r}")
    return value


def parse_device(value: str) -> str:
    """A torch device that exists here: 'cpu', 'cuda', 'cuda:1', 'mps'..."""
    import torch

    try:
        device = torch.device(value)
    except (RuntimeError, ValueError):
        raise argparse.ArgumentTypeError(f"expected a torch device such as cpu or cuda; got {value!r}") from None
    available = {
        "cpu": True,
        "cuda": torch.cuda.is_available() and (device.index or 0) < torch.cuda.device_count(),
        "mps": getattr(torch.backends, "mps", None) is not None and torch.backends.mps.is_available(),
    }
    if not available.get(device.type, False):
        raise argparse.ArgumentTypeError(f"device {value!r} is not available on this machine")
    return value


def _unwritable(folder: Path) -> str | None:
    """Why `folder` cannot be made and written into, or None. It tries (the folder with its
    missing parents, a temporary file in it), then removes what it made."""
    if folder.exists() and not folder.is_dir():
        return f"{folder} is a file"
    made = [p for p in (folder, *folder.parents) if not p.exists()]  # deepest first
    try:
        folder.mkdir(parents=True, exist_ok=True)
        tempfile.NamedTemporaryFile(dir=folder, prefix=".write-check-").close()
    except OSError as err:
        return err.strerror or str(err)
    finally:
        for p in made:
            try:
                p.rmdir()
            except OSError:
                pass
    return None


def check_writable_dir(path, option: str) -> Path:
    """Refuse, before any work, an output directory that cannot be made or written into."""
    path = Path(path)
    why = _unwritable(path)
    if why:
        raise ValueError(
            f"{option} {path}: cannot write there ({why}); expected a directory you can create and write to"
        )
    return path


def check_writable_dirs(*pairs: tuple[str, object]) -> None:
    """`check_writable_dir` on each (option, directory) pair; a None directory was not asked for."""
    for option, folder in pairs:
        if folder is not None:
            check_writable_dir(folder, option)


def check_writable_file(path, option: str) -> Path:
    """Refuse, before any work, an output file that cannot be written."""
    path = Path(path)
    why = f"{path} is a directory" if path.is_dir() else _unwritable(path.parent)
    if why:
        raise ValueError(f"{option} {path}: cannot write there ({why}); expected a file in a folder you can write to")
    return path


def check_distinct(option: str, values) -> None:
    """Refuse a value given twice to a list option (it would run, and count, the same work twice)."""
    values = list(values or [])
    twice = sorted({str(v) for v in values if values.count(v) > 1})
    if twice:
        raise ValueError(f"{option} lists {', '.join(twice)} more than once; give each value once")


def bundled_models_in(paths) -> list[str]:
    """The names of the bundled models (folders of `checkpoints/` with a config.json) that
    `paths` point at: what an export there would replace."""
    from maskdp_zoo.hub import bundled_dir

    bundled = bundled_dir().resolve()
    targets = [Path(p).resolve() for p in paths]
    return [t.name for t in targets if (t == bundled or bundled in t.parents) and (t / "config.json").exists()]
