"""Goal-MLP: behaviour cloning on [s_i ; s_j] -> a_i (the paper's goal-conditioned BC baseline)."""

from __future__ import annotations

import torch
from torch import nn

from maskdp_zoo.models.configs import GoalMLPConfig
from maskdp_zoo.models.layers import init_weights


class GoalMLPModel(nn.Module):
    def __init__(self, cfg: GoalMLPConfig):
        super().__init__()
        layers, width_in = [], 2 * cfg.obs_dim
        for _ in range(cfg.depth):
            layers += [nn.Linear(width_in, cfg.width), nn.LayerNorm(cfg.width), nn.ReLU()]
            width_in = cfg.width
        self.net = nn.Sequential(*layers, nn.Linear(width_in, cfg.action_dim), nn.Tanh())
        init_weights(self)

    def forward(self, state: torch.Tensor, goal: torch.Tensor) -> torch.Tensor:
        """state, goal [B, D] (standardised) -> action [B, A]."""
        return self.net(torch.cat([state, goal], dim=-1))
