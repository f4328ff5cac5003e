"""What a policy remembers about one env's episode between calls."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass
class EnvMemory:
    """One env's episode so far, as a policy needs it.

    time_left: the time budget seen at the previous call (a call continues the episode only
        if its budget is exactly one less; see `Policy._memory_of`).
    plan: actions still to execute (open loop), oldest first.
    states, actions: the recent trajectory the policy conditions on, oldest first: observed
        states and the actions taken at them (a prompt's pairs first, for the prompting
        policies). Each policy keeps as many as it reads.
    """

    time_left: float | None = None
    plan: list[np.ndarray] = field(default_factory=list)
    states: list[np.ndarray] = field(default_factory=list)
    actions: list[np.ndarray] = field(default_factory=list)
    started: bool = False  # whether `states` / `actions` were initialised for this episode

    def remember(self, state: np.ndarray, action: np.ndarray | None, keep: int) -> None:
        """Append a (state, action) pair (action None: a state only), keeping the newest `keep`."""
        self.states = (self.states + [np.array(state, copy=True)])[-keep:] if keep > 0 else []
        if action is not None:
            self.actions = (self.actions + [np.array(action, copy=True)])[-keep:] if keep > 0 else []
