"""The causal-transformer baselines.

- `GoalGPTModel`: tokens [s_t ; g] with causal attention predict a_t (g = the window's last state).
- `GPTModel`: interleaved s/a tokens with causal attention; a state token predicts its action,
  an action token predicts the next state (next-token prediction).
"""

from __future__ import annotations

import torch
from torch import nn

from maskdp_zoo.models.configs import GoalGPTConfig, GPTConfig
from maskdp_zoo.models.layers import Transformer, head, init_weights, interleave, positions, sincos_table, split


class GoalGPTModel(nn.Module):
    def __init__(self, cfg: GoalGPTConfig):
        super().__init__()
        self.embed = nn.Linear(2 * cfg.obs_dim, cfg.width)
        self.register_buffer("pos_table", sincos_table(cfg.context, cfg.width), persistent=False)
        self.transformer = Transformer(cfg.width, cfg.depth, cfg.heads)
        self.action_head = head(cfg.width, cfg.action_dim, tanh=True)
        init_weights(self)

    def forward(self, states: torch.Tensor, goal: torch.Tensor) -> torch.Tensor:
        """states [B, T, D], goal [B, D] (standardised) -> actions [B, T, A], a_t from s_0..s_t."""
        x = torch.cat([states, goal[:, None].expand_as(states)], dim=-1)
        x = self.embed(x) + positions(self.pos_table, states.shape[1])
        return self.action_head(self.transformer(x, causal=True))


class GPTModel(nn.Module):
    def __init__(self, cfg: GPTConfig):
        super().__init__()
        self.state_embed = nn.Linear(cfg.obs_dim, cfg.width)
        self.action_embed = nn.Linear(cfg.action_dim, cfg.width)
        self.register_buffer("pos_table", sincos_table(2 * cfg.context, cfg.width), persistent=False)
        self.transformer = Transformer(cfg.width, cfg.depth, cfg.heads)
        self.action_head = head(cfg.width, cfg.action_dim, tanh=True)
        self.state_head = head(cfg.width, cfg.obs_dim)
        init_weights(self)

    def forward(self, states: torch.Tensor, actions: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """states [B, T, D], actions [B, T, A] -> (a_t from s_<=t: [B, T, A], s_t+1 from a_<=t: [B, T, D]).

        The causal mask is always applied, whatever the length (the official code dropped it
        beyond 128 tokens)."""
        x = interleave(self.state_embed(states), self.action_embed(actions))
        x = x + positions(self.pos_table, x.shape[1])
        s_out, a_out = split(self.transformer(x, causal=True))
        return self.action_head(s_out), self.state_head(a_out)
