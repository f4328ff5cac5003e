"""The software stack that decides the numbers: exact versions, recorded and compared.

MuJoCo rollouts are chaotic: a 1e-14 change in one step grows to an entirely different
trajectory within a few hundred steps. So a dataset, suite or model card is only
reproducible on the stack it was made with. `PINNED` is the stack the bundled suites and
zoo were built and measured on; `constraints.txt` at the repository root installs it
(`pip install -c constraints.txt ...`), and a test keeps the two in step.

Every dataset's `metadata.json`, every suite's `meta` and every model card records
`current()`; loading or rebuilding on a different stack warns once per process, naming both.
"""

from __future__ import annotations

import functools
import warnings
from importlib import metadata

PACKAGES = ("mujoco", "dm-control", "numpy", "torch", "gymnasium", "shimmy", "safetensors", "huggingface-hub")
PINNED = {
    "mujoco": "4.1.0",
    "dm-control": "1.0.53",
    "numpy": "2.4.6",
    "torch": "2.13.0",
    "gymnasium": "1.4.0",
    "shimmy": "2.1.0",
    "safetensors": "0.8.0",
    "huggingface-hub": "2.7.0",
}


class StackMismatchWarning(UserWarning):
    """Numbers made on one software stack are being reproduced on another."""


def _version(package: str) -> str:
    try:
        return metadata.version(package).split("+")[0]  # torch's "2.13.0+cpu" is release 2.13.0
    except metadata.PackageNotFoundError:
        return "not installed"


def current() -> dict[str, str]:
    """The installed versions of `PACKAGES` (looked up once per process: every suite load asks)."""
    return dict(_installed())


@functools.lru_cache(maxsize=1)
def _installed() -> tuple[tuple[str, str], ...]:
    return tuple((p, _version(p)) for p in PACKAGES)


def describe(stack: dict) -> str:
    return ", ".join(f"{p} {stack[p]}" for p in PACKAGES if p in stack)


def differences(recorded: dict, now: dict | None = None) -> dict[str, tuple[str, str]]:
    """{package: (recorded, installed)} for every recorded package whose version differs."""
    now = current() if now is None else now
    return {
        p: (str(recorded[p]), now.get(p, "not installed"))
        for p in PACKAGES
        if p in recorded and str(recorded[p]) != now.get(p, "not installed")
    }


_warned: set = set()


def check(recorded: dict | None, what: str) -> bool:
    """Warn (once per process for each pair of stacks) if `recorded` is not the installed stack.

    `what` says what was made on `recorded`, e.g. "suite walker-walk-goal-s0". Returns True
    when the stacks agree. A `recorded` of None (made before stacks were recorded) warns too.
    """
    now = current()
    if recorded is None:
        key = ("unrecorded", what.split(" ")[0])
        if key not in _warned:
            _warned.add(key)
            warnings.warn(
                f"{what} does not record the software stack it was made with, so its numbers may not "
                f"reproduce here ({describe(now)})",
                StackMismatchWarning,
                stacklevel=3,
            )
        return False
    diff = differences(recorded, now)
    if not diff:
        return True
    key = tuple(sorted(diff.items()))
    if key not in _warned:
        _warned.add(key)
        warnings.warn(
            f"{what} was made on {describe(recorded)}; this machine has {describe(now)}. "
            f"Rollouts will differ (MuJoCo is chaotic); install the pinned stack with "
            f"`pip install -c constraints.txt ...` to reproduce its numbers",
            StackMismatchWarning,
            stacklevel=3,
        )
    return False
