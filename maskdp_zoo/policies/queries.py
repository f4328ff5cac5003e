"""MaskDP's acting queries: pure functions from what an env shows to a trajectory to inpaint.

A query is a window of T' steps in which some states and actions are known (the rest is
masked); the model fills in the actions, and the policy takes the one at the current step.

- `goal_query`: the current state, then each goal at the step it is due, everything else
  masked (the paper's goal reaching; several goals make the multi-goal query). Optionally the
  episode's last few (state, action) pairs come first.
- `prompt_query`: the last C observed (state, action) pairs, then the current state, the
  future masked (the paper's skill prompting).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass
class Query:
    """A trajectory to inpaint: states [L, D], actions [L, A], and which of them are known.
    The policy acts with the predicted actions at steps `first` .. `end - 1` (at least one)."""

    states: np.ndarray
    actions: np.ndarray
    state_mask: np.ndarray
    action_mask: np.ndarray
    first: int
    end: int

    @classmethod
    def empty(cls, length: int, obs_dim: int, action_dim: int) -> "Query":
        return cls(
            np.zeros((length, obs_dim), np.float32),
            np.zeros((length, action_dim), np.float32),
            np.zeros(length, bool),
            np.zeros(length, bool),
            0,
            0,
        )

    def __len__(self) -> int:
        return len(self.state_mask)


def goal_query(
    state: np.ndarray,
    goals,
    time_left,
    *,
    action_dim: int,
    slack: int,
    context: int,
    long_queries: str = "interpolate",
    query_window: str = "plan",
    history: tuple = (),
) -> Query:
    """Reach `goals` (in order) from `state`; `time_left[k]` is goal k's deadline in steps.

    The shown `history` pairs sit at steps 0 .. h-1 and the current state at step h. Goal k is
    placed `slack` steps before its deadline, and at least one step after the previous goal.
    With `long_queries="window"` only the goals inside the context are kept (at least one);
    with `query_window="context"` the query is padded to the context with masked steps, the
    window every pretraining sample has. The plan is executable up to the last kept goal."""
    h = len(history)
    steps, last = [], h
    for t in time_left:
        last = max(h + int(t) - slack, h + 1, last + 1)
        steps.append(last)
    goals = list(goals)
    if long_queries == "window" and steps:
        inside = [p for p in steps if p < context] or steps[:1]
        goals, steps, last = goals[: len(inside)], inside, inside[-1]
    length = max(last + 1, context) if query_window == "context" else last + 1
    q = Query.empty(length, len(state), action_dim)
    if h:  # the pairs as two slices, not one assignment per step
        q.states[:h], q.actions[:h] = (np.asarray(x, np.float32) for x in zip(*history))
        q.state_mask[:h] = q.action_mask[:h] = True
    q.states[h], q.state_mask[h] = state, True
    for g, p in zip(goals, steps):
        q.states[p], q.state_mask[p] = g, True
    q.first, q.end = h, last
    return q


def history_room(context: int, time_left) -> int:
    """How many history pairs fit in a goal query: the current state and the next goal (at
    least one step on) must still lie inside the context."""
    if not len(time_left):
        return 0
    return max(context - 2 - max(int(min(time_left)), 1), 0)


def prompt_query(state: np.ndarray, prompt_states, prompt_actions, time_left: float, *, context: int) -> Query:
    """Continue the behaviour of the C (state, action) pairs shown: they fill steps 0 .. C-1, the
    current state step C, and the future (up to the context, or to the episode's end) is masked.
    The whole predicted future is the plan."""
    C = len(prompt_states)
    length = max(C + 2, min(context, C + 1 + int(time_left)))
    A = np.asarray(prompt_actions).shape[-1]
    q = Query.empty(length, len(state), A)
    q.states[:C], q.actions[:C] = prompt_states, prompt_actions
    q.state_mask[: C + 1], q.action_mask[:C] = True, True
    q.states[C] = state
    q.first, q.end = C, length
    return q


def pack_queries(queries: list[Query], obs_dim: int, action_dim: int):
    """Stack queries into one batch: states [N, L, D], actions [N, L, A], state and action
    masks [N, L] and lengths [N], with L the longest query and shorter ones padded at the end
    (padding unknown). Lengths are None when every query has the full length L: nothing is
    padded, so the model needs no padding mask."""
    if len(queries) == 1:  # the batch-1 closed-loop call: no copies
        q = queries[0]
        return q.states[None], q.actions[None], q.state_mask[None], q.action_mask[None], None
    lengths = np.array([len(q) for q in queries], np.int64)
    N, L = len(queries), int(lengths.max())
    if (lengths == L).all():
        stack = [np.stack([getattr(q, f) for q in queries]) for f in ("states", "actions", "state_mask", "action_mask")]
        return (*stack, None)
    S, Ac = np.zeros((N, L, obs_dim), np.float32), np.zeros((N, L, action_dim), np.float32)
    sm, am = np.zeros((N, L), bool), np.zeros((N, L), bool)
    for r, q in enumerate(queries):
        n = lengths[r]
        S[r, :n], Ac[r, :n], sm[r, :n], am[r, :n] = q.states, q.actions, q.state_mask, q.action_mask
    return S, Ac, sm, am, lengths
