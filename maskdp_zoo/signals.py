"""Stopping a long loop cleanly: SIGINT (Ctrl-C) and SIGTERM set a flag instead of raising
wherever the process happens to be, so the loop finishes its step, writes a checkpoint and
stops. The TD3 expert trainer and `fit` use it; rerunning the same command resumes."""

from __future__ import annotations

import signal
import threading


class SignalFlag:
    """With `active` (and in the main thread, the only one that may take signals), SIGTERM and
    SIGINT set `caught` instead of stopping the process; `restore` puts the old handlers back."""

    def __init__(self, active: bool):
        self.caught, self._old = None, {}
        if active and threading.current_thread() is threading.main_thread():
            for s in (signal.SIGTERM, signal.SIGINT):
                self._old[s] = signal.signal(s, self._catch)

    def _catch(self, signum, frame) -> None:
        self.caught = signum

    def restore(self) -> None:
        for s, handler in self._old.items():
            signal.signal(s, handler)
        self._old = {}
