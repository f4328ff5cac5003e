"""Actor and twin-critic networks for offline RL finetuning (the paper's Sec. 3).

"We adopt a standard actor-critic framework similar to TD3 by adding a critic head and actor
head, where the actor takes a state sequence as input, and the critic takes the state-action
sequence as input. [...] we change the bidirectional attention mask in the transformer to a
causal attention mask."

- `Trunk`: token embeddings, sin-cos positions and a causal `Transformer`; the part that is
  copied from a pretrained MaskDP encoder or GPT.
- `TransformerActor`: the last `context` states (state tokens at their interleaved positions
  0, 2, 4, ..., where MaskDP's encoder saw them) -> the action for the last state.
- With `decoder_blocks` > 0 the trunk goes on through MaskDP's decoder as MaskDP inpaints: the
  encoded tokens are projected, the unknown actions are the mask token, positions are added
  again, and the decoder's blocks run. The actor then reads the last step's action slot, where
  MaskDP's own action head would read the inpainted action.
- With `decoder_window` N as well, the decoder sees N steps, as MaskDP's decoder saw every
  pretraining window: the window's steps, then state and action mask tokens up to step N,
  attended to bidirectionally. It is the query MaskDP answers when it continues a trajectory
  from its first steps.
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
import torch.nn.functional as F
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
        decoder_blocks: int = 0,
        decoder_window: int = 0,
    ):
        super().__init__()
        self.causal = causal
        self.decoder_window = decoder_window
        self.state_embed = nn.Linear(obs_dim, width)
        self.action_embed = nn.Linear(action_dim, width)
        steps = max(context, decoder_window)
        self.register_buffer("pos_table", sincos_table(2 * steps, width) * POS_SCALES[init], persistent=False)
        self.transformer = Transformer(width, depth, heads)
        self.decoder = None
        if decoder_blocks:  # MaskDP's decoder, named as in MaskDPModel
            self.mask_token = nn.Parameter(torch.zeros(1, 1, width))
            self.decoder_state_proj = nn.Linear(width, width)
            self.decoder_action_proj = nn.Linear(width, width)
            self.decoder = Transformer(width, decoder_blocks, heads)

    def _run(self, net: Transformer, x: torch.Tensor, valid_tokens: torch.Tensor) -> torch.Tensor:
        if self.causal:  # every valid token is blind to the padding after it
            return net(x, causal=True)
        return net(x, attn_mask=key_mask(valid_tokens, x.shape[1]))

    def _decode(self, s_tok: torch.Tensor, a_tok: torch.Tensor, lengths: torch.Tensor) -> torch.Tensor:
        """Encoded state and action tokens [B, T, W] -> the decoder's output at each row's last
        action slot, [B, W]."""
        read = 2 * lengths - 1
        if self.decoder_window:  # the window's steps, then mask tokens: no padding, no key mask
            N = self.decoder_window
            mask = self.mask_token.to(s_tok.dtype)
            known = (torch.arange(N, device=s_tok.device)[None] < lengths[:, None])[..., None]  # [B, N, 1]
            pad = (0, 0, 0, N - s_tok.shape[1])
            s_tok = torch.where(known, F.pad(s_tok, pad), mask)
            a_tok = torch.where(known, F.pad(a_tok, pad), mask)
        x = interleave(self.decoder_state_proj(s_tok), self.decoder_action_proj(a_tok))
        x = x + self.pos_table[: x.shape[1]]
        if self.decoder_window:
            return self.decoder(x, rows=read)[:, 0]
        return last_valid(self._run(self.decoder, x, 2 * lengths), read)

    def states_only(self, states: torch.Tensor, lengths: torch.Tensor) -> torch.Tensor:
        """states [B, T, D] (right-padded to lengths [B]) -> the features of each row's last
        step [B, W]: its state token's, or, through the decoder, its (masked) action slot's."""
        x = self.state_embed(states) + self.pos_table[0 : 2 * states.shape[1] : 2]
        h = self._run(self.transformer, x, lengths)
        if self.decoder is None:
            return last_valid(h, lengths - 1)
        return self._decode(h, self.mask_token.to(h.dtype).expand_as(h), lengths)

    def with_past_actions(self, states: torch.Tensor, actions: torch.Tensor, lengths: torch.Tensor) -> torch.Tensor:
        """As `states_only`, with the actions of the window's earlier steps visible too: the
        tokens s0 a0 ... s_t, the last step's action kept out of every attention (whatever
        `actions` holds there) -> the features of its state token, or, through the decoder,
        of its action slot filled with the mask token [B, W]."""
        x = interleave(self.state_embed(states), self.action_embed(actions))
        h = self._run(self.transformer, x + self.pos_table[: x.shape[1]], 2 * lengths - 1)
        if self.decoder is None:
            return last_valid(h, 2 * lengths - 2)
        current = F.one_hot(lengths - 1, states.shape[1]).bool()[..., None]
        a_tok = torch.where(current, self.mask_token.to(h.dtype), h[:, 1::2])
        return self._decode(h[:, 0::2], a_tok, lengths)

    def last_pair(self, states: torch.Tensor, actions: torch.Tensor, lengths: torch.Tensor) -> torch.Tensor:
        """states [B, T, D], actions [B, T, A] (right-padded to lengths [B]), interleaved
        s0 a0 s1 a1 ... -> the features of each row's last action token [B, W]."""
        x = interleave(self.state_embed(states), self.action_embed(actions))
        h = self._run(self.transformer, x + self.pos_table[: x.shape[1]], 2 * lengths)
        if self.decoder is None:
            return last_valid(h, 2 * lengths - 1)
        return self._decode(h[:, 0::2], h[:, 1::2], lengths)


class TransformerActor(nn.Module):
    def __init__(self, trunk: Trunk, width: int, action_dim: int, reads_actions: bool = False):
        super().__init__()
        self.trunk = trunk
        self.reads_actions = reads_actions
        self.head = head(width, action_dim, tanh=True)
        init_weights(self.head)

    def forward(self, states: torch.Tensor, lengths: torch.Tensor, actions: torch.Tensor | None = None) -> torch.Tensor:
        """states [B, T, D] (right-padded), lengths [B] -> actions [B, A] in [-1, 1]. An actor
        that reads actions needs `actions` [B, T, A], those taken at the earlier steps."""
        if self.reads_actions:
            if actions is None or actions.shape[:2] != states.shape[:2]:
                got = None if actions is None else tuple(actions.shape)
                raise ValueError(
                    f"this actor reads the window's actions: need [B, T, A] beside states "
                    f"{tuple(states.shape)}; got {got}"
                )
            return self.head(self.trunk.with_past_actions(states, actions, lengths))
        return self.head(self.trunk.states_only(states, lengths))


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
        h = self.trunk.last_pair(states, actions, lengths)
        return self.q1(h), self.q2(h)


def _mlp(in_dim: int, width: int, out: int) -> nn.Sequential:
    return nn.Sequential(nn.Linear(in_dim, width), nn.ReLU(), nn.Linear(width, width), nn.ReLU(), nn.Linear(width, out))


class MLPActor(nn.Module):
    def __init__(self, obs_dim: int, action_dim: int, width: int):
        super().__init__()
        self.net = _mlp(obs_dim, width, action_dim)

    def forward(self, states, lengths, actions=None) -> torch.Tensor:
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
        causal = cfg.attention == "causal"
        t = Trunk(D, A, cfg.context, W, cfg.depth, cfg.heads, cfg.init, causal, cfg.decoder_blocks, cfg.decoder_window)
        init_weights(t)
        return t

    actor = TransformerActor(trunk(), W, A, reads_actions=cfg.actor_reads == "states+actions")
    return actor, TransformerCritic(trunk(), W) if with_critic else None
