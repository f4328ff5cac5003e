"""Argument helpers shared by subcommands."""
from __future__ import annotations

import argparse

from envs.tasks import TASKS, check_task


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
