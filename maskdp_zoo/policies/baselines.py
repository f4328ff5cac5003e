"""The paper's baselines as policies: Goal-MLP and Goal-GPT for goal reaching, GPT for prompting.

They share MaskDP's interface, so a comparison is one line. All act closed-loop: Goal-MLP
from the current state and goal; Goal-GPT from the growing observation history paired with the
current goal; GPT from the last observed state-action pairs (the prompt, then its own steps).
"""

from __future__ import annotations

import numpy as np
import torch.nn.functional as F

from maskdp_zoo.models.configs import GoalGPTConfig, GoalMLPConfig, GPTConfig
from maskdp_zoo.models.goal_mlp import GoalMLPModel
from maskdp_zoo.models.gpt import GoalGPTModel, GPTModel
from maskdp_zoo.policies.base import Policy, to_tensor


def current_goals(policy, obs, kind) -> np.ndarray:
    """[N, D] the goal each env's policy conditions on: the env's `desired_goal`, or in a
    multi-goal env the goal `pursued_goal` picks (the same as desired_goal at slack 0)."""
    if kind != "multigoal":
        return obs["desired_goal"]
    return np.stack([obs["goals"][i][policy.pursued_goal(tl)] for i, tl in enumerate(obs["time_left"])])


class GoalMLP(Policy):
    """BC on [s_i ; s_j] -> a_i with i < j drawn inside a training window."""

    config_class = GoalMLPConfig
    supported_kinds = ("goal", "multigoal")
    acting_fields = ("multigoal_slack",)  # which goal it pursues (`pursued_goal`)

    def __init__(self, config: GoalMLPConfig):
        super().__init__(config)
        self.model = GoalMLPModel(self.config)

    def sample_batch(self, dataset, batch_size, rng):
        T = self.config.context
        states, actions = dataset.sample(batch_size, T, rng)  # [B, T, D], [B, T, A]
        i = rng.integers(0, T - 1, size=batch_size)
        j = i + 1 + np.floor(rng.random(batch_size) * (T - 1 - i)).astype(np.int64)  # i < j <= T-1
        rows = np.arange(batch_size)
        return {
            "state": to_tensor(states[rows, i]),
            "goal": to_tensor(states[rows, j]),
            "action": to_tensor(actions[rows, i]),
        }

    def forward(self, batch):
        pred = self.model(self.normalize(batch["state"]), self.normalize(batch["goal"]))
        loss = F.mse_loss(pred, batch["action"])
        return loss, {"loss": loss.item()}

    def _act_batch(self, obs, kind):
        return self.model(self.normalized(obs["observation"]), self.normalized(current_goals(self, obs, kind))).numpy()


class GoalGPT(Policy):
    """Causal attention over [s_t ; g] tokens, g the last state of the window."""

    config_class = GoalGPTConfig
    supported_kinds = ("goal", "multigoal")
    acting_fields = ("multigoal_slack",)  # which goal it pursues (`pursued_goal`)

    def __init__(self, config: GoalGPTConfig):
        super().__init__(config)
        self.model = GoalGPTModel(self.config)

    def sample_batch(self, dataset, batch_size, rng):
        T = self.config.context
        states, actions = dataset.sample(batch_size, T + 1, rng)  # goal = state T
        return {
            "states": to_tensor(states[:, :T]),
            "goal": to_tensor(states[:, T]),
            "actions": to_tensor(actions[:, :T]),
        }

    def forward(self, batch):
        pred = self.model(self.normalize(batch["states"]), self.normalize(batch["goal"]))
        loss = F.mse_loss(pred, batch["actions"])
        return loss, {"loss": loss.item()}

    def _act_batch(self, obs, kind):
        T = self.config.context
        goals = current_goals(self, obs, kind)
        histories = []
        for i in range(len(obs["observation"])):
            mem = self._memory_of(i, float(obs["time_left"][i].max()))
            mem.remember(obs["observation"][i], None, keep=T)
            histories.append(mem.states)
        out = np.zeros((len(histories), self.config.action_dim), np.float32)
        for n in {len(h) for h in histories}:  # batch envs with equally long histories
            idx = [i for i, h in enumerate(histories) if len(h) == n]
            states = self.normalized(np.stack([histories[i] for i in idx]))
            goal = self.normalized(goals[idx])
            out[idx] = self.model(states, goal)[:, -1].numpy()
        return out


class GPT(Policy):
    """Interleaved s/a tokens, causal attention, next-token prediction."""

    config_class = GPTConfig
    supported_kinds = ("prompt",)

    def __init__(self, config: GPTConfig):
        super().__init__(config)
        self.model = GPTModel(self.config)

    def sample_batch(self, dataset, batch_size, rng):
        T = self.config.context
        states, actions = dataset.sample(batch_size, T + 1, rng)  # one extra state as the last target
        return {"states": to_tensor(states), "actions": to_tensor(actions[:, :T])}

    def forward(self, batch):
        T = self.config.context
        states = self.normalize(batch["states"])
        pred_a, pred_next = self.model(states[:, :T], batch["actions"])
        action_loss = F.mse_loss(pred_a, batch["actions"])
        state_loss = F.mse_loss(pred_next, states[:, 1:])
        loss = action_loss + state_loss
        return loss, {"loss": loss.item(), "action_loss": action_loss.item(), "state_loss": state_loss.item()}

    def _act_batch(self, obs, kind):
        T, A = self.config.context, self.config.action_dim
        rows = []
        for i in range(len(obs["observation"])):
            mem = self._memory_of(i, float(obs["time_left"][i][0]))
            if not mem.started:  # the episode begins with its prompt
                mem.states, mem.actions = list(obs["prompt_observations"][i]), list(obs["prompt_actions"][i])
                mem.started = True
            states = (mem.states + [obs["observation"][i]])[-T:]
            acts = (mem.actions + [np.zeros(A, np.float32)])[-T:]  # the last action is what we predict
            rows.append((states, acts))
        out = np.zeros((len(rows), A), np.float32)
        for n in {len(s) for s, _ in rows}:
            idx = [i for i, (s, _) in enumerate(rows) if len(s) == n]
            states = self.normalized(np.stack([rows[i][0] for i in idx]))
            acts = to_tensor(np.stack([rows[i][1] for i in idx]))
            out[idx] = self.model(states, acts)[0][:, -1].numpy()
        for i in range(len(rows)):
            self._memory[i].remember(obs["observation"][i], out[i], keep=T)
        return out
