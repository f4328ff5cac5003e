"""MaskDP's acting queries: pure functions from what an env shows to a trajectory to inpaint.

A query is a window of T' steps in which some states and actions are known (the rest is
masked); the model fills in the actions, and the policy takes the one at the current step.

- `goal_query`: the current state, then each goal at the step it is due, everything else
  masked (the paper's goal reaching; several goals make the multi-goal query). Optionally the
  episode's last few (state, action) pairs come first.
- `prompt_query`: the last C observed (state, action) pairs, then the current state, the
  future masked (the paper's skill prompting).

Many queries go to the model as one `Batch`: `pack_queries` stacks built ones, and
`goal_batch` writes N goal queries straight into one (the same arrays, built at once).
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
    steps, last, length = goal_steps(h, time_left, slack, context, long_queries, query_window)
    q = Query.empty(length, len(state), action_dim)
    if h:  # the pairs as two slices, not one assignment per step
        q.states[:h], q.actions[:h] = (np.asarray(x, np.float32) for x in zip(*history))
        q.state_mask[:h] = q.action_mask[:h] = True
    q.states[h], q.state_mask[h] = state, True
    for g, p in zip(goals, steps):
        q.states[p], q.state_mask[p] = g, True
    q.first, q.end = h, last
    return q


def goal_steps(h: int, time_left, slack: int, context: int, long_queries: str, query_window: str):
    """Where a goal query puts its goals, after h history pairs and the current state: the steps
    of the goals kept (a prefix of them), the last executable step, and the query's length."""
    steps, last = [], h
    for t in time_left:
        last = max(h + int(t) - slack, h + 1, last + 1)
        steps.append(last)
    if long_queries == "window" and steps:
        steps = [p for p in steps if p < context] or steps[:1]
        last = steps[-1]
    return steps, last, max(last + 1, context) if query_window == "context" else last + 1


def goal_batch(
    states: np.ndarray,
    goals,
    time_left,
    histories,
    *,
    action_dim: int,
    slack: int,
    context: int,
    long_queries: str = "interpolate",
    query_window: str = "plan",
) -> "Batch":
    """`goal_query` for N envs at once, written straight into one batch, the same arrays as
    `pack_queries` makes of the N queries: states [N, D] the current states, goals[r] env r's
    goals in order, time_left[r] their deadlines, histories[r] = (states, actions), the pairs
    shown. Each kind of row is placed for all queries in one assignment, which from a few
    queries on costs less than building them one by one (`goal_query`, for a single one)."""
    layouts = [
        goal_steps(len(hs), tl, slack, context, long_queries, query_window) for (hs, _), tl in zip(histories, time_left)
    ]
    lengths = np.array([length for *_, length in layouts], np.int64)
    N, L = len(layouts), int(lengths.max())
    b = Batch.empty(N, L, states.shape[-1], action_dim, lengths)
    first = np.array([len(hs) for hs, _ in histories], np.int64)
    if first.any():  # every shown pair at once: query r's pairs at its steps 0 .. first[r] - 1
        at = np.repeat(np.arange(N), first), np.arange(first.sum()) - np.repeat(np.cumsum(first) - first, first)
        b.states[at] = np.array([x for hs, _ in histories for x in hs], np.float32)
        b.actions[at] = np.array([x for _, ha in histories for x in ha], np.float32)
        b.state_mask[at] = b.action_mask[at] = True
    kept = [steps for steps, _, _ in layouts]
    if any(kept):  # every goal at once, at its step
        at = np.repeat(np.arange(N), [len(k) for k in kept]), np.array([p for k in kept for p in k], np.int64)
        b.states[at] = np.concatenate([np.asarray(g, np.float32)[: len(k)] for g, k in zip(goals, kept)])
        b.state_mask[at] = True
    rows = np.arange(N)
    b.states[rows, first], b.state_mask[rows, first] = states, True
    b.first, b.end = first, np.array([last for _, last, _ in layouts], np.int64)
    return b


def history_room(context: int, time_left) -> int:
    """How many history pairs fit in a goal query: the current state and the next goal (at
    least one step on) must still lie inside the context."""
    if not len(time_left):
        return 0
    return max(context - 2 - max(int(min(time_left)), 1), 0)


def prompt_query(
    state: np.ndarray, prompt_states, prompt_actions, time_left: float, *, context: int, action_dim: int
) -> Query:
    """Continue the behaviour of the C (state, action) pairs shown: they fill steps 0 .. C-1, the
    current state step C, and the future (up to the context, or to the episode's end) is masked.
    The whole predicted future is the plan. With C = 0 the current state alone is shown."""
    C = len(prompt_states)
    length = max(C + 2, min(context, C + 1 + int(time_left)))
    q = Query.empty(length, len(state), action_dim)
    if C:
        q.states[:C], q.actions[:C] = prompt_states, prompt_actions
    q.state_mask[: C + 1], q.action_mask[:C] = True, True
    q.states[C] = state
    q.first, q.end = C, length
    return q


@dataclass
class Batch:
    """Queries stacked for one model call: states [N, L, D], actions [N, L, A], state and action
    masks [N, L], with L the longest query and shorter ones padded at the end (padding
    unknown); lengths [N], None when every query has the full length L (nothing is padded, so
    the model needs no padding mask); and each query's `first` and `end` [N]."""

    states: np.ndarray
    actions: np.ndarray
    state_mask: np.ndarray
    action_mask: np.ndarray
    lengths: np.ndarray | None
    first: np.ndarray
    end: np.ndarray

    @classmethod
    def empty(cls, n: int, length: int, obs_dim: int, action_dim: int, lengths: np.ndarray) -> "Batch":
        return cls(
            np.zeros((n, length, obs_dim), np.float32),
            np.zeros((n, length, action_dim), np.float32),
            np.zeros((n, length), bool),
            np.zeros((n, length), bool),
            None if (lengths == length).all() else lengths,
            np.zeros(n, np.int64),
            np.zeros(n, np.int64),
        )

    def inputs(self) -> tuple:
        """(states, actions, state_mask, action_mask, lengths): what inpainting takes."""
        return self.states, self.actions, self.state_mask, self.action_mask, self.lengths


def pack_queries(queries: list[Query], obs_dim: int, action_dim: int) -> Batch:
    """Stack queries into one `Batch`."""
    lengths = np.array([len(q) for q in queries], np.int64)
    first = np.array([q.first for q in queries], np.int64)
    end = np.array([q.end for q in queries], np.int64)
    if len(queries) == 1:  # no copies
        q = queries[0]
        return Batch(q.states[None], q.actions[None], q.state_mask[None], q.action_mask[None], None, first, end)
    N, L = len(queries), int(lengths.max())
    if (lengths == L).all():
        stack = [np.stack([getattr(q, f) for q in queries]) for f in ("states", "actions", "state_mask", "action_mask")]
        return Batch(*stack, None, first, end)
    b = Batch.empty(N, L, obs_dim, action_dim, lengths)
    b.first, b.end = first, end
    for r, q in enumerate(queries):  # each query at the start of its row, the padding after it
        for into, rows in zip(b.inputs()[:4], (q.states, q.actions, q.state_mask, q.action_mask)):
            into[r, : len(q)] = rows
    return b
