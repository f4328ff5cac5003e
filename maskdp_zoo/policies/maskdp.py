"""The MaskDP policy: pretraining batches, `inpaint`, and goal/multigoal/prompt acting as inpainting.

- Goal reaching: the current state at step 0, the goal at step g (its time left, less
  `goal_slack`), every other state and all actions masked; inpaint and take action 0. With
  `goal_history=h`, the episode's last h observed (state, action) pairs come first and the
  current state sits at step h.
- Multi-goal: the same with every remaining goal placed at its own step (foresight).
- Prompting: the last C observed state-action pairs plus the current state are visible;
  the future is masked; take the action at the current step.

`mode="closed-loop"` re-plans every step with the remaining budget; `mode="open-loop"`
executes the plan's actions in order and only re-plans once they run out. A multi-goal
query longer than the trained context interpolates the positional table
(`long_queries="interpolate"`, the paper's way) or keeps only the goals inside the context
(`long_queries="window"`; in closed loop the later goals come into view as time passes).
"""

from __future__ import annotations

import numpy as np
import torch

from maskdp_zoo.models.configs import MaskDPConfig
from maskdp_zoo.models.maskdp import MaskDPModel
from maskdp_zoo.policies.base import Policy, to_tensor

MODES = ("closed-loop", "open-loop")


class MaskDP(Policy):
    """Masked decision prediction (Liu et al., NeurIPS 2022)."""

    config_class = MaskDPConfig
    supported_kinds = ("goal", "multigoal", "prompt")

    def __init__(self, config: MaskDPConfig):
        super().__init__(config)
        if self.config.mode not in MODES:
            raise ValueError(f"mode must be one of {MODES}; got {self.config.mode!r}")
        if self.config.query_window not in ("plan", "context"):
            raise ValueError(f"query_window must be 'plan' or 'context'; got {self.config.query_window!r}")
        if self.config.long_queries not in ("interpolate", "window"):
            raise ValueError(f"long_queries must be 'interpolate' or 'window'; got {self.config.long_queries!r}")
        if int(self.config.goal_history) < 0:
            raise ValueError(f"goal_history counts past steps to show and must be >= 0; got {self.config.goal_history}")
        self.model = MaskDPModel(self.config)

    @property
    def mode(self) -> str:
        return self.config.mode

    @mode.setter
    def mode(self, value: str) -> None:
        if value not in MODES:
            raise ValueError(f"mode must be one of {MODES}; got {value!r}")
        self.config.mode = value
        self.reset()

    # ------------------------------------------------------------------ pretraining
    def sample_batch(self, dataset, batch_size, rng):
        T = self.config.context
        states, actions = dataset.sample(batch_size, T, rng)
        return {
            "states": to_tensor(states),
            "actions": to_tensor(actions),
            "visible": self.model.random_masking(batch_size, T, rng),
        }

    def forward(self, batch):
        states = self.normalize(batch["states"])  # [B, T, D]
        pred_states, pred_actions = self.model(states, batch["actions"], batch["visible"])
        return self.model.forward_loss(states, batch["actions"], pred_states, pred_actions, batch["visible"])

    # ------------------------------------------------------------------ inpainting
    @torch.no_grad()
    def inpaint(self, states, actions, state_mask, action_mask, length=None):
        """Complete a trajectory. states [T, D] or [B, T, D] in the simulator's units, actions
        [.., T, A]; state_mask / action_mask [.., T] bool, True = known (unknown values are
        ignored). `length` [B] optionally marks how many steps of each row exist.
        Returns (states, actions) as numpy, known entries as given, the rest predicted."""
        states, actions = np.asarray(states, np.float32), np.asarray(actions, np.float32)
        state_mask, action_mask = np.asarray(state_mask, bool), np.asarray(action_mask, bool)
        single = states.ndim == 2
        if single:
            states, actions, state_mask, action_mask = states[None], actions[None], state_mask[None], action_mask[None]
        B, T = states.shape[:2]
        if states.shape[2] != self.config.obs_dim or actions.shape != (B, T, self.config.action_dim):
            raise ValueError(
                f"inpaint needs states [B, T, {self.config.obs_dim}] and actions [B, T, "
                f"{self.config.action_dim}]; got {states.shape} and {actions.shape}"
            )
        if state_mask.shape != (B, T) or action_mask.shape != (B, T):
            raise ValueError(f"masks must be [B, T] = {(B, T)}; got {state_mask.shape} and {action_mask.shape}")
        if not (state_mask.any(1) | action_mask.any(1)).all():
            raise ValueError("every row needs at least one known state or action to inpaint from")
        for name, x, m in (("states", states, state_mask), ("actions", actions, action_mask)):
            if not np.all(np.isfinite(x[m])):
                raise ValueError(f"known {name} contain NaN or inf")
        s = self.normalize(to_tensor(np.where(state_mask[..., None], states, 0.0)))
        lengths = None if length is None else torch.as_tensor(np.asarray(length), dtype=torch.long)
        pred_s, pred_a = self.model.inpaint(
            s, to_tensor(actions), torch.from_numpy(state_mask), torch.from_numpy(action_mask), lengths
        )
        out_s = np.where(state_mask[..., None], states, self.unnormalize(pred_s).numpy())
        out_a = np.where(action_mask[..., None], actions, pred_a.numpy())
        return (out_s[0], out_a[0]) if single else (out_s, out_a)

    def _inpaint_queries(self, queries: list[dict]) -> list[np.ndarray]:
        """Run many queries of different lengths; returns each query's action plan [L, A].

        Queries within the trained context share one padded batch (padding is kept out of
        attention, so results equal one-by-one runs). Longer queries interpolate the
        positional table to their own length, so they are grouped by length."""
        D, A = self.config.obs_dim, self.config.action_dim
        groups: dict[int, list[int]] = {}
        for i, q in enumerate(queries):
            L = len(q["state_mask"])
            groups.setdefault(0 if L <= self.config.context else L, []).append(i)
        plans: list[np.ndarray] = [None] * len(queries)  # type: ignore[list-item]
        for key, idx in groups.items():
            L = max(len(queries[i]["state_mask"]) for i in idx)
            S, Ac = np.zeros((len(idx), L, D), np.float32), np.zeros((len(idx), L, A), np.float32)
            sm, am = np.zeros((len(idx), L), bool), np.zeros((len(idx), L), bool)
            lengths = np.zeros(len(idx), np.int64)
            for r, i in enumerate(idx):
                q = queries[i]
                n = len(q["state_mask"])
                S[r, :n], Ac[r, :n], sm[r, :n], am[r, :n], lengths[r] = (
                    q["states"],
                    q["actions"],
                    q["state_mask"],
                    q["action_mask"],
                    n,
                )
            _, acts = self.inpaint(S, Ac, sm, am, length=lengths)
            for r, i in enumerate(idx):
                plans[i] = acts[r, : lengths[r]]
        return plans

    # ------------------------------------------------------------------ acting
    def _empty(self, L):
        D, A = self.config.obs_dim, self.config.action_dim
        return {
            "states": np.zeros((L, D), np.float32),
            "actions": np.zeros((L, A), np.float32),
            "state_mask": np.zeros(L, bool),
            "action_mask": np.zeros(L, bool),
        }

    def _goal_query(self, state, goals, time_left, slack, history=()):
        """The episode's last observed (state, action) pairs `history` (if any) at steps 0..h-1,
        the current state at step h, each goal at h + its step (`slack` steps before its
        deadline, at least one step after the previous); returns (query, h, step of the last goal)."""
        h = len(history)
        steps, last = [], h
        for t in time_left:
            p = max(h + int(t) - slack, h + 1, last + 1)
            steps.append(p)
            last = p
        if self.config.long_queries == "window" and steps:  # only the goals inside the context (at least one)
            inside = [p for p in steps if p < self.config.context] or steps[:1]
            goals, steps, last = goals[: len(inside)], inside, inside[-1]
        L = max(last + 1, self.config.context) if self.config.query_window == "context" else last + 1
        q = self._empty(L)
        for j, (s, a) in enumerate(history):
            q["states"][j], q["actions"][j], q["state_mask"][j], q["action_mask"][j] = s, a, True, True
        q["states"][h], q["state_mask"][h] = state, True
        for g, p in zip(goals, steps):
            q["states"][p], q["state_mask"][p] = g, True
        return q, h, last

    def _goal_history(self, mem, time_left) -> list:
        """As many of the episode's last (state, action) pairs as `goal_history` asks for and the
        context leaves room for (the current state and the next goal must still fit)."""
        room = max(self.config.context - 2 - max(int(min(time_left)), 1), 0) if len(time_left) else 0
        n = min(self.config.goal_history, room)
        return mem.get("goal_hist", [])[-n:] if n > 0 else []

    def _prompt_query(self, state, hist_obs, hist_act, time_left):
        C = len(hist_obs)
        L = max(C + 2, min(self.config.context, C + 1 + int(time_left)))
        q = self._empty(L)
        q["states"][:C], q["actions"][:C] = hist_obs, hist_act
        q["state_mask"][: C + 1], q["action_mask"][:C] = True, True
        q["states"][C] = state
        return q, C

    def _act_batch(self, obs, kind):
        N = len(obs["observation"])
        actions = np.zeros((N, self.config.action_dim), np.float32)
        queries, owners = [], []
        for i in range(N):
            tl = obs["time_left"][i]
            mem = self._memory_of(i, float(tl.max()) if tl.size else None)
            if self.mode == "open-loop" and mem.get("queue"):
                continue
            if kind == "prompt":
                if "hist_obs" not in mem:
                    mem["hist_obs"] = list(obs["prompt_observations"][i])
                    mem["hist_act"] = list(obs["prompt_actions"][i])
                q, first = self._prompt_query(obs["observation"][i], mem["hist_obs"], mem["hist_act"], tl[0])
            elif kind == "multigoal":  # the pursued goal and every later one
                k = self.pursued_goal(tl)
                q, first, end = self._goal_query(
                    obs["observation"][i],
                    obs["goals"][i][k:],
                    tl[k:],
                    self.config.multigoal_slack,
                    self._goal_history(mem, tl[k:]),
                )
            else:
                q, first, end = self._goal_query(
                    obs["observation"][i],
                    [obs["desired_goal"][i]],
                    tl,
                    self.config.goal_slack,
                    self._goal_history(mem, tl),
                )
            if kind == "prompt":
                end = len(q["state_mask"])
            queries.append(q)
            owners.append((i, first, end))
        for (i, first, end), plan in zip(owners, self._inpaint_queries(queries)):
            self._memory[i]["queue"] = list(plan[first : max(end, first + 1)])
        for i in range(N):
            mem = self._memory[i]
            actions[i] = mem["queue"].pop(0)
            if self.mode == "closed-loop":
                mem["queue"] = []
            if kind != "prompt" and self.config.goal_history > 0:  # what was just done, for later queries
                mem["goal_hist"] = (mem.get("goal_hist", []) + [(obs["observation"][i].copy(), actions[i].copy())])[
                    -self.config.goal_history :
                ]
            if kind == "prompt":  # slide the prompt window over what was just done
                mem["hist_obs"] = (mem["hist_obs"] + [obs["observation"][i].copy()])[1:]
                mem["hist_act"] = (mem["hist_act"] + [actions[i].copy()])[1:]
        return actions
