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

from maskdp_zoo.models.configs import ACTING_FIELDS, MaskDPConfig
from maskdp_zoo.models.maskdp import MaskDPModel
from maskdp_zoo.policies.base import Policy, to_tensor
from maskdp_zoo.policies.memory import EnvMemory
from maskdp_zoo.policies.queries import Query, goal_query, history_room, pack_queries, prompt_query


class MaskDP(Policy):
    """Masked decision prediction (Liu et al., NeurIPS 2022)."""

    config_class = MaskDPConfig
    supported_kinds = ("goal", "multigoal", "prompt")
    acting_fields = ACTING_FIELDS

    def __init__(self, config: MaskDPConfig):
        super().__init__(config)
        self.model = MaskDPModel(self.config)

    @property
    def mode(self) -> str:
        return self.config.acting.mode

    @mode.setter
    def mode(self, value: str) -> None:
        self.config = self.config.replace_acting(mode=value)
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
        return self.model.training_loss(states, batch["actions"], batch["visible"])

    # ------------------------------------------------------------------ inpainting
    @torch.inference_mode()
    def inpaint(self, states, actions, state_mask, action_mask, length=None):
        """Complete a trajectory. states [T, D] or [B, T, D] in the simulator's units, actions
        [.., T, A]; state_mask / action_mask [.., T] bool, True = known (unknown values are
        ignored). `length` [B] optionally marks how many steps of each row exist.
        Returns (states, actions) as numpy, known entries as given, the rest predicted."""
        self._check_float32_cpu()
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
        pred_s, pred_a = self._model_inpaint(states, actions, state_mask, action_mask, length)
        out_s = np.where(state_mask[..., None], states, self.unnormalize(pred_s).numpy())
        out_a = np.where(action_mask[..., None], actions, pred_a.numpy())
        return (out_s[0], out_a[0]) if single else (out_s, out_a)

    @torch.inference_mode()
    def _model_inpaint(self, states, actions, state_mask, action_mask, length, read_actions=None):
        """The model's inpainting on checked numpy inputs (states in the simulator's units)."""
        s = self.normalize(to_tensor(states))  # unknown entries: replaced by zeros in the model
        lengths = None if length is None else torch.as_tensor(np.asarray(length), dtype=torch.long)
        read = None if read_actions is None else torch.as_tensor(np.asarray(read_actions), dtype=torch.long)
        return self.model.inpaint(
            s, to_tensor(actions), torch.from_numpy(state_mask), torch.from_numpy(action_mask), lengths, read
        )

    def _inpaint_queries(self, queries: list[Query], first_only: bool = False) -> list[np.ndarray]:
        """Run many queries of different lengths in one padded batch; returns each query's
        action plan [L, A]. Padding is kept out of attention, and a query longer than the
        trained context gets the positional table interpolated to its own length, so each
        result is what the query gives alone. With `first_only`, each query's action at its
        step `first` alone, [A] (what closed loop executes): the decoder's last block then
        computes that token only, the same action up to float rounding (`tests/test_policies.py`)."""
        if not queries:
            return []
        S, Ac, sm, am, lengths = pack_queries(queries, self.config.obs_dim, self.config.action_dim)
        rows = np.arange(len(queries))
        if first_only:
            first = np.array([q.first for q in queries], np.int64)
            _, acts = self._model_inpaint(S, Ac, sm, am, lengths, read_actions=first)
            acts = np.where(am[rows, first][:, None], Ac[rows, first], acts.numpy())
            return list(acts)
        _, acts = self.inpaint(S, Ac, sm, am, length=lengths)
        return [acts[r, : len(q)] for r, q in zip(rows, queries)]

    # ------------------------------------------------------------------ acting
    def _query(self, kind: str, obs: dict, i: int, mem: EnvMemory) -> Query:
        """Env i's query now: what it shows (its observation) and what it remembers."""
        acting, tl = self.config.acting, obs["time_left"][i]
        if kind == "prompt":
            if not mem.started:  # the episode begins with its prompt
                mem.states, mem.actions = list(obs["prompt_observations"][i]), list(obs["prompt_actions"][i])
                mem.started = True
            return prompt_query(obs["observation"][i], mem.states, mem.actions, tl[0], context=self.config.context)
        if kind == "multigoal":  # the pursued goal and every later one
            k = self.pursued_goal(tl)
            goals, tl, slack = obs["goals"][i][k:], tl[k:], acting.multigoal_slack
        else:
            goals, slack = [obs["desired_goal"][i]], acting.goal_slack
        n = min(acting.goal_history, history_room(self.config.context, tl))
        history = tuple(zip(mem.states[-n:], mem.actions[-n:])) if n > 0 else ()
        return self.goal_query(obs["observation"][i], goals, tl, slack, history)

    def goal_query(self, state, goals, time_left, slack: int, history: tuple = ()) -> Query:
        """`queries.goal_query` with this policy's context and acting fields."""
        acting = self.config.acting
        return goal_query(
            state,
            goals,
            time_left,
            action_dim=self.config.action_dim,
            slack=slack,
            context=self.config.context,
            long_queries=acting.long_queries,
            query_window=acting.query_window,
            history=history,
        )

    def _act_batch(self, obs, kind):
        N = len(obs["observation"])
        memories = [self._memory_of(i, float(obs["time_left"][i].max())) for i in range(N)]
        due = [i for i in range(N) if self.mode == "closed-loop" or not memories[i].plan]  # need a new plan
        queries = [self._query(kind, obs, i, memories[i]) for i in due]
        if self.mode == "closed-loop":  # only each query's next action is executed
            for i, action in zip(due, self._inpaint_queries(queries, first_only=True)):
                memories[i].plan = [action]
        else:
            for i, q, plan in zip(due, queries, self._inpaint_queries(queries)):
                memories[i].plan = list(plan[q.first : max(q.end, q.first + 1)])
        actions = np.zeros((N, self.config.action_dim), np.float32)
        for i, mem in enumerate(memories):
            actions[i] = mem.plan.pop(0)
            if self.mode == "closed-loop":
                mem.plan = []
            if kind == "prompt":  # slide the prompt window over what was just done
                mem.remember(obs["observation"][i], actions[i], keep=len(mem.states))
            elif self.config.acting.goal_history > 0:  # what was just done, for later queries
                mem.remember(obs["observation"][i], actions[i], keep=self.config.acting.goal_history)
        return actions
