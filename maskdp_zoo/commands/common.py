"""Argument helpers shared by subcommands."""

from __future__ import annotations

import argparse
import json

from maskdp_envs.tasks import TASKS, check_task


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
