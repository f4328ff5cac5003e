"""Argument helpers shared by subcommands."""

from __future__ import annotations

import argparse
import json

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
