"""Actor and twin-critic networks for offline RL finetuning (the paper's Sec. 3).

"We adopt a standard actor-critic framework similar to TD3 by adding a critic head and actor
head, where the actor takes a state sequence as input, and the critic takes the state-action
sequence as input. [...] we change the bidirectional attention mask in the transformer to a
causal attention mask."

- `Trunk`: token embeddings, sin-cos positions and a causal `Transformer`; the part that is
  copied from a pretrained MaskDP encoder or GPT.
- `TransformerActor`: the last `context` states (state tokens at their interleaved positions
  0, 2, 4, ..., where MaskDP's encoder saw them) -> the action for the last state.
- `TransformerCritic`: the last `context` (state, action) pairs, interleaved -> Q1, Q2 of the
  last pair, read from the last action token; one trunk, two heads.
- `MLPActor`, `MLPCritic`: TD3's 2x256 MLPs on the last state (and action).

Windows are right-padded: row b holds `lengths[b]` valid steps, then padding. Causal
attention keeps every valid token blind to the padding after it; bidirectional attention
(`attention="bidirectional"`, as a MaskDP encoder was pretrained) masks the padding out. The
output is read at the row's last valid token. States are standardised by the policy.
"""

from __future__ import annotations

import torch
from torch import nn

from maskdp_zoo.models.layers import Transformer, head, init_weights, interleave, sincos_table

POS_SCALES = {"maskdp": 0.5, "gpt": 1.0, "scratch": 1.0}  # MaskDP's table is halved (see models/maskdp.py)


def last_valid(x: torch.Tensor, index: torch.Tensor) -> torch.Tensor:
    """x [B, L, W], index [B] -> x[b, index[b]]: [B, W]."""
    return x[torch.arange(len(x), device=x.device), index]


def key_mask(valid_tokens: torch.Tensor, L: int) -> torch.Tensor:
    """[B] counts of leading valid tokens -> attention mask [B, 1, 1, L], True = attend."""
    return (torch.arange(L, device=valid_tokens.device)[None] < valid_tokens[:, None])[:, None, None, :]


class Trunk(nn.Module):
    def __init__(
        self,
        obs_dim: int,
        action_dim: int,
        context: int,
        width: int,
        depth: int,
        heads: int,
        init: str,
        causal: bool = True,
    ):
        super().__init__()
        self.causal = causal
        self.state_embed = nn.Linear(obs_dim, width)
        self.action_embed = nn.Linear(action_dim, width)
        self.register_buffer("pos_table", sincos_table(2 * context, width) * POS_SCALES[init], persistent=False)
        self.transformer = Transformer(width, depth, heads)

    def _encode(self, x: torch.Tensor, valid_tokens: torch.Tensor) -> torch.Tensor:
        if self.causal:  # every valid token is blind to the padding after it
            return self.transformer(x, causal=True)
        return self.transformer(x, attn_mask=key_mask(valid_tokens, x.shape[1]))

    def states_only(self, states: torch.Tensor, lengths: torch.Tensor) -> torch.Tensor:
        """states [B, T, D] (right-padded to lengths [B]) -> features [B, T, W]."""
        x = self.state_embed(states) + self.pos_table[0 : 2 * states.shape[1] : 2]
        return self._encode(x, lengths)

    def interleaved(self, states: torch.Tensor, actions: torch.Tensor, lengths: torch.Tensor) -> torch.Tensor:
        """states [B, T, D], actions [B, T, A] (right-padded to lengths [B]) -> features
        [B, 2T, W], s0 a0 s1 a1 ..."""
        x = interleave(self.state_embed(states), self.action_embed(actions))
        return self._encode(x + self.pos_table[: x.shape[1]], 2 * lengths)


class TransformerActor(nn.Module):
    def __init__(self, trunk: Trunk, width: int, action_dim: int):
        super().__init__()
        self.trunk = trunk
        self.head = head(width, action_dim, tanh=True)
        init_weights(self.head)

    def forward(self, states: torch.Tensor, lengths: torch.Tensor) -> torch.Tensor:
        """states [B, T, D] (right-padded), lengths [B] -> actions [B, A] in [-1, 1]."""
        return self.head(last_valid(self.trunk.states_only(states, lengths), lengths - 1))


class TransformerCritic(nn.Module):
    def __init__(self, trunk: Trunk, width: int):
        super().__init__()
        self.trunk = trunk
        self.q1, self.q2 = head(width, 1), head(width, 1)
        init_weights(self.q1)
        init_weights(self.q2)

    def forward(self, states, actions, lengths) -> tuple[torch.Tensor, torch.Tensor]:
        """states [B, T, D], actions [B, T, A] (pair k = (s_k, a_k)), lengths [B] -> Q1, Q2 [B, 1]
        of each row's last pair."""
        h = last_valid(self.trunk.interleaved(states, actions, lengths), 2 * lengths - 1)
        return self.q1(h), self.q2(h)


def _mlp(in_dim: int, width: int, out: int) -> nn.Sequential:
    return nn.Sequential(nn.Linear(in_dim, width), nn.ReLU(), nn.Linear(width, width), nn.ReLU(), nn.Linear(width, out))


class MLPActor(nn.Module):
    def __init__(self, obs_dim: int, action_dim: int, width: int):
        super().__init__()
        self.net = _mlp(obs_dim, width, action_dim)

    def forward(self, states, lengths) -> torch.Tensor:
        return torch.tanh(self.net(last_valid(states, lengths - 1)))


class MLPCritic(nn.Module):
    def __init__(self, obs_dim: int, action_dim: int, width: int):
        super().__init__()
        self.q1, self.q2 = _mlp(obs_dim + action_dim, width, 1), _mlp(obs_dim + action_dim, width, 1)

    def forward(self, states, actions, lengths) -> tuple[torch.Tensor, torch.Tensor]:
        x = torch.cat([last_valid(states, lengths - 1), last_valid(actions, lengths - 1)], dim=-1)
        return self.q1(x), self.q2(x)


def build(cfg) -> tuple[nn.Module, nn.Module | None]:
    """The actor and critic (None for behaviour cloning) an `OfflineTD3Config` describes."""
    D, A, W = cfg.obs_dim, cfg.action_dim, cfg.width
    with_critic = cfg.objective != "bc"
    if cfg.network == "mlp":
        return MLPActor(D, A, W), MLPCritic(D, A, W) if with_critic else None

    def trunk() -> Trunk:
        t = Trunk(D, A, cfg.context, W, cfg.depth, cfg.heads, cfg.init, causal=cfg.attention == "causal")
        init_weights(t)
        return t

    return TransformerActor(trunk(), W, A), TransformerCritic(trunk(), W) if with_critic else None
