"""Argument helpers shared by subcommands."""

from __future__ import annotations

import argparse
import json

from maskdp_envs.tasks import TASKS, check_task


def positive_int(value: str) -> int:
    """An argparse type: an integer >= 1 (counts, steps, horizons, sizes)."""
    try:
        n = int(value)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive integer; got {value!r}") from None
    if n < 1:
        raise argparse.ArgumentTypeError(f"expected a positive integer; got {n}")
    return n


def nonnegative_int(value: str) -> int:
    """An argparse type: an integer >= 0 (seeds, indices)."""
    try:
        n = int(value)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer >= 0; got {value!r}") from None
    if n < 0:
        raise argparse.ArgumentTypeError(f"expected an integer >= 0; got {n}")
    return n


def positive_float(value: str) -> float:
    """An argparse type: a finite number > 0 (learning rates)."""
    try:
        x = float(value)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive number; got {value!r}") from None
    if not (x > 0 and x < float("inf")):
        raise argparse.ArgumentTypeError(f"expected a positive number; got {x}")
    return x


def nonnegative_float(value: str) -> float:
    """An argparse type: a finite number >= 0 (noise scales)."""
    try:
        x = float(value)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number >= 0; got {value!r}") from None
    if not (0 <= x < float("inf")):
        raise argparse.ArgumentTypeError(f"expected a number >= 0; got {x}")
    return x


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
