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
from maskdp_zoo.policies.base import MAX_STD, Policy, to_tensor
from maskdp_zoo.policies.memory import EnvMemory
from maskdp_zoo.policies.queries import Batch, Query, goal_batch, goal_query, history_room, pack_queries, prompt_query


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
        if length is not None:  # the steps past a row's length do not exist: nothing there is known
            length = self._check_length(length, B, T, single)
            exists = np.arange(T)[None] < length[:, None]
            state_mask, action_mask = state_mask & exists, action_mask & exists
        if not (state_mask.any(1) | action_mask.any(1)).all():
            raise ValueError("every row needs at least one known state or action (within its length) to inpaint from")
        for name, x, m in (("states", states, state_mask), ("actions", actions, action_mask)):
            if not np.all(np.isfinite(x[m])):
                raise ValueError(f"known {name} contain NaN or inf")
        mean, _, limit = self._state_stats()
        if not (np.abs(states - mean) <= limit)[state_mask].all():
            raise ValueError(f"known states lie more than {MAX_STD:.0e} standard deviations from the training data")
        if (np.abs(actions[action_mask]) > 1 + 1e-6).any():
            raise ValueError("known actions lie outside the action space [-1, 1]")
        out_s, out_a = self._completed(states, actions, state_mask, action_mask, length)
        return (out_s[0], out_a[0]) if single else (out_s, out_a)

    def _completed(self, states, actions, state_mask, action_mask, length):
        """The model's inpainting with the known entries kept as given, on checked inputs."""
        pred_s, pred_a = self._model_inpaint(states, actions, state_mask, action_mask, length)
        out_s = np.where(state_mask[..., None], states, self.unnormalize(pred_s).numpy())
        return out_s, np.where(action_mask[..., None], actions, pred_a.numpy())

    @staticmethod
    def _check_length(length, B: int, T: int, single: bool) -> np.ndarray:
        """`inpaint`'s length: steps that exist in each row, ints in [1, T], one per row (or one
        int for a single trajectory)."""
        raw = np.asarray(length)
        want = "an int" if single else f"one int per row, shape ({B},)"
        if raw.dtype.kind not in "iu" or raw.shape not in (((), (1,)) if single else ((B,),)):
            raise ValueError(f"length must be {want} in [1, {T}]; got {length!r}")
        raw = raw.reshape(B)
        if (raw < 1).any() or (raw > T).any():
            raise ValueError(f"length counts the steps that exist, in [1, {T}]; got {raw.tolist()}")
        return raw

    def _model_inpaint(self, states, actions, state_mask, action_mask, length, read_actions=None):
        """The model's inpainting on checked numpy inputs (states in the simulator's units), in
        the inference mode of its callers."""
        s = self.normalized(states)  # unknown entries: replaced by zeros in the model
        lengths = None if length is None else torch.as_tensor(np.asarray(length), dtype=torch.long)
        read = None if read_actions is None else torch.as_tensor(np.asarray(read_actions), dtype=torch.long)
        return self.model.inpaint(
            s, torch.from_numpy(actions), torch.from_numpy(state_mask), torch.from_numpy(action_mask), lengths, read
        )

    def _inpaint_batch(self, batch: Batch, first_only: bool = False):
        """Inpaint a batch of queries in one model call; returns each query's action plan
        [length, A]. Padding is kept out of attention, and a query longer than the trained
        context gets the positional table interpolated to its own length, so each result is
        what the query gives alone. With `first_only`, each query's action at its step `first`
        alone, [N, A] (what closed loop executes): the decoder's last block then computes that
        token only, the same action up to float rounding (`tests/test_policies.py`)."""
        rows, first = np.arange(len(batch.first)), batch.first
        if first_only:
            _, acts = self._model_inpaint(*batch.inputs(), read_actions=first)
            known = batch.action_mask[rows, first]
            return np.where(known[:, None], batch.actions[rows, first], acts.numpy())
        _, acts = self._completed(*batch.inputs())  # the queries are built from checked observations
        lengths = batch.lengths if batch.lengths is not None else np.full(len(rows), acts.shape[1])
        return [acts[r, :n] for r, n in zip(rows, lengths)]

    # ------------------------------------------------------------------ acting
    def _query(self, kind: str, obs: dict, i: int, mem: EnvMemory) -> Query:
        """Env i's query now: what it shows (its observation) and what it remembers."""
        if kind == "prompt":
            if not mem.started:  # the episode begins with its prompt
                mem.states, mem.actions = list(obs["prompt_observations"][i]), list(obs["prompt_actions"][i])
                mem.started = True
            tl = obs["time_left"][i][0]
            return prompt_query(
                obs["observation"][i],
                mem.states,
                mem.actions,
                tl,
                context=self.config.context,
                action_dim=self.config.action_dim,
            )
        goals, tl, (hs, ha) = self._goal_inputs(kind, obs, i, mem)
        return self.goal_query(obs["observation"][i], goals, tl, self._slack(kind), tuple(zip(hs, ha)))

    def _goal_inputs(self, kind: str, obs: dict, i: int, mem: EnvMemory) -> tuple:
        """Env i's goal query inputs now: the goals ahead (for multi-goal, the pursued one and
        every later one), their deadlines, and the last (states, actions) pairs it remembers."""
        tl = obs["time_left"][i].tolist()  # Python floats: cheaper to place than numpy scalars
        if kind == "multigoal":
            k = self.pursued_goal(obs["time_left"][i])
            goals, tl = obs["goals"][i][k:], tl[k:]
        else:
            goals = obs["desired_goal"][i][None]
        n = min(self.config.acting.goal_history, history_room(self.config.context, tl))
        return goals, tl, (mem.states[-n:], mem.actions[-n:]) if n > 0 else ((), ())

    def _slack(self, kind: str) -> int:
        return self.config.acting.multigoal_slack if kind == "multigoal" else self.config.acting.goal_slack

    def _goal_batch(self, kind: str, obs: dict, envs: list[int], memories: list[EnvMemory]) -> Batch:
        """The goal (or multi-goal) queries of the given envs now, as one batch."""
        if len(envs) == 1:  # one query: built alone, packed without a copy
            query = self._query(kind, obs, envs[0], memories[0])
            return pack_queries([query], self.config.obs_dim, self.config.action_dim)
        goals, deadlines, shown = zip(*(self._goal_inputs(kind, obs, i, mem) for i, mem in zip(envs, memories)))
        acting = self.config.acting
        return goal_batch(
            obs["observation"][envs],
            goals,
            deadlines,
            shown,
            action_dim=self.config.action_dim,
            slack=self._slack(kind),
            context=self.config.context,
            long_queries=acting.long_queries,
            query_window=acting.query_window,
        )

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
        N, closed, history = len(obs["observation"]), self.mode == "closed-loop", self.config.acting.goal_history
        memories = [self._memory_of(i, float(obs["time_left"][i].max())) for i in range(N)]
        due = [i for i in range(N) if closed or not memories[i].plan]  # need a new plan
        if not due:
            batch = None
        elif kind == "prompt":
            batch = pack_queries(
                [self._query(kind, obs, i, memories[i]) for i in due], self.config.obs_dim, self.config.action_dim
            )
        else:  # the goal queries are written straight into one batch
            batch = self._goal_batch(kind, obs, due, [memories[i] for i in due])
        if closed:  # every env re-plans, and only each query's next action is executed
            actions = self._inpaint_batch(batch, first_only=True)
        else:
            if due:
                for i, first, end, plan in zip(due, batch.first, batch.end, self._inpaint_batch(batch)):
                    memories[i].plan = list(plan[first : max(end, first + 1)])
            actions = np.stack([mem.plan.pop(0) for mem in memories])
        for i, mem in enumerate(memories):
            if kind == "prompt":  # slide the prompt window over what was just done
                mem.remember(obs["observation"][i], actions[i], keep=len(mem.states))
            elif history > 0:  # what was just done, for later queries
                mem.remember(obs["observation"][i], actions[i], keep=history)
        return actions
