"""How many torch CPU threads the library's own loops run on.

`fit`, `evaluate` and `episode_returns` take ``threads`` (default: `default_threads()`, 1
unless changed). They set torch's thread count for their duration and put the caller's back
afterwards. One thread is the default for two reasons:

- These models are too small to gain from more threads, and on a busy machine more threads run
  slower.
- A batched matmul can split its sums differently on another number of threads. The float
  results, and with them the episodes, would then depend on how many cores the machine has.

The command line's ``--threads`` sets the default for the whole process.
"""

from __future__ import annotations

import functools
from contextlib import contextmanager

_DEFAULT = [1]


def check_threads(threads) -> int:
    if isinstance(threads, bool) or not isinstance(threads, int) or threads < 1:
        raise ValueError(f"threads must be a whole number >= 1; got {threads!r}")
    return threads


def default_threads() -> int:
    return _DEFAULT[0]


def set_default_threads(threads: int) -> None:
    """The thread count that `fit`, `evaluate` and `episode_returns` use when not told."""
    _DEFAULT[0] = check_threads(threads)


@contextmanager
def torch_threads(threads: int | None = None):
    """Run the block on `threads` torch CPU threads (None: `default_threads()`), then restore."""
    import torch

    wanted = default_threads() if threads is None else check_threads(threads)
    before = torch.get_num_threads()
    if wanted != before:
        torch.set_num_threads(wanted)
    try:
        yield
    finally:
        if torch.get_num_threads() != before:
            torch.set_num_threads(before)


def runs_on_threads(fn):
    """Give `fn` a keyword argument ``threads`` (see `torch_threads`)."""

    @functools.wraps(fn)
    def wrapper(*args, threads: int | None = None, **kwargs):
        with torch_threads(threads):
            return fn(*args, **kwargs)

    return wrapper
