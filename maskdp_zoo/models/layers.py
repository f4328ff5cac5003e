"""Transformer pieces shared by MaskDP and the GPT baselines (nanoGPT-style, pre-LN)."""

from __future__ import annotations

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn


def sincos_table(length: int, dim: int) -> torch.Tensor:
    """Fixed 1-D sin-cos positional table [length, dim] (Vaswani et al.)."""
    pos = np.arange(length, dtype=np.float64)[:, None]
    freq = 1.0 / 10000 ** (np.arange(dim // 2, dtype=np.float64) / (dim / 2.0))
    angles = pos * freq[None]  # [L, dim/2]
    return torch.from_numpy(np.concatenate([np.sin(angles), np.cos(angles)], axis=1)).float()


def positions(table: torch.Tensor, length: int) -> torch.Tensor:
    """The first `length` rows of the table; longer queries linearly interpolate the table.

    Interpolation stretches the trained positions over the longer query, as MaskDP does when
    a goal lies beyond the trained context.
    """
    if length <= table.shape[0]:
        return table[:length]
    stretched = F.interpolate(table.T[None], size=length, mode="linear", align_corners=True)  # [1, dim, length]
    return stretched[0].T


class SelfAttention(nn.Module):
    @staticmethod
    def key_bias_mask(name: str, tensor: torch.Tensor) -> torch.Tensor:
        """True on the entries of a state dict tensor that are attention key biases (the middle
        third of `qkv.bias`). Softmax is shift-invariant, so their true gradient is zero and what
        they receive is rounding noise."""
        mask = torch.zeros_like(tensor, dtype=torch.bool)
        if name.endswith("attn.qkv.bias"):
            width = tensor.numel() // 3
            mask[width : 2 * width] = True
        return mask

    def __init__(self, width: int, heads: int):
        super().__init__()
        if width % heads:
            raise ValueError(f"width {width} must be divisible by heads {heads}")
        self.heads = heads
        self.qkv = nn.Linear(width, 3 * width)
        self.proj = nn.Linear(width, width)

    def forward(
        self,
        x: torch.Tensor,
        causal: bool = False,
        attn_mask: torch.Tensor | None = None,
        queries: torch.Tensor | None = None,
    ) -> torch.Tensor:
        """x [B, L, W] -> [B, L, W]. With `queries` [B, Q, W], only those query tokens attend
        (to all of x), giving [B, Q, W]: the same as the full output's rows for them, up to
        float rounding, at a fraction of the cost (for bidirectional attention only)."""
        B, L, W = x.shape
        if queries is None:
            q, k, v = self.qkv(x).view(B, L, 3, self.heads, W // self.heads).permute(2, 0, 3, 1, 4)  # [B, h, L, W/h]
        else:
            if causal:
                raise ValueError("attention for chosen queries is bidirectional; causal=True is not supported")
            weight, bias = self.qkv.weight, self.qkv.bias
            q = F.linear(queries, weight[:W], bias[:W]).view(B, -1, self.heads, W // self.heads).transpose(1, 2)
            k, v = F.linear(x, weight[W:], bias[W:]).view(B, L, 2, self.heads, W // self.heads).permute(2, 0, 3, 1, 4)
        y = F.scaled_dot_product_attention(q, k, v, attn_mask=attn_mask, is_causal=causal and attn_mask is None)
        return self.proj(y.transpose(1, 2).reshape(B, -1, W))


class Block(nn.Module):
    def __init__(self, width: int, heads: int, mlp_ratio: int = 4):
        super().__init__()
        self.ln1, self.ln2 = nn.LayerNorm(width), nn.LayerNorm(width)
        self.attn = SelfAttention(width, heads)
        self.mlp = nn.Sequential(nn.Linear(width, mlp_ratio * width), nn.GELU(), nn.Linear(mlp_ratio * width, width))

    def forward(self, x, causal: bool = False, attn_mask=None, rows: torch.Tensor | None = None):
        """x [B, L, W] -> [B, L, W]; with `rows` [B] (or [B, M]), only token rows[b] (the M
        tokens rows[b, :]) of each row b come out, [B, 1, W] ([B, M, W]); every token is
        still attended to."""
        h = self.ln1(x)
        if rows is None:
            x = x + self.attn(h, causal=causal, attn_mask=attn_mask)
        else:
            index = rows[:, None] if rows.ndim == 1 else rows
            x = take_rows(x, index) + self.attn(h, causal=causal, attn_mask=attn_mask, queries=take_rows(h, index))
        return x + self.mlp(self.ln2(x))


class Transformer(nn.Module):
    """A stack of blocks with a final LayerNorm."""

    def __init__(self, width: int, depth: int, heads: int):
        super().__init__()
        self.blocks = nn.ModuleList(Block(width, heads) for _ in range(depth))
        self.ln = nn.LayerNorm(width)

    def forward(self, x, causal: bool = False, attn_mask=None, rows: torch.Tensor | None = None):
        """x [B, L, W] -> [B, L, W]; with `rows` [B] or [B, M], only the outputs at those
        tokens of each row, [B, 1, W] or [B, M, W]: the last block then computes nothing else
        (acting reads one token; the masked loss reads the masked ones)."""
        last = len(self.blocks) - 1
        for i, block in enumerate(self.blocks):
            x = block(x, causal=causal, attn_mask=attn_mask, rows=rows if i == last else None)
        return self.ln(x)


def head(width: int, out: int, tanh: bool = False) -> nn.Sequential:
    """MaskDP's prediction head: LN -> ReLU -> Linear (-> tanh for actions)."""
    layers = [nn.LayerNorm(width), nn.ReLU(), nn.Linear(width, out)]
    return nn.Sequential(*layers, nn.Tanh()) if tanh else nn.Sequential(*layers)


def init_weights(module: nn.Module) -> None:
    """Xavier-uniform linears and zero biases, as in MAE."""
    for m in module.modules():
        if isinstance(m, nn.Linear):
            nn.init.xavier_uniform_(m.weight)
            if m.bias is not None:
                nn.init.zeros_(m.bias)
        elif isinstance(m, nn.LayerNorm):
            nn.init.ones_(m.weight)
            nn.init.zeros_(m.bias)


GATHER_ROWS = 128
"""Below this many moved rows, torch.gather costs less than one index_select over the
flattened tokens (its fewer calls); from it on, index_select is several times faster on the
CPU, forward and backward (`python benchmarks/token_moves.py`)."""


def take_rows(x: torch.Tensor, index: torch.Tensor) -> torch.Tensor:
    """x [B, L, W], index [B, M] (token numbers of each row) -> [B, M, W]: row b's tokens
    index[b], with the values and gradients of `torch.gather(x, 1, index[..., None].expand(-1, -1, W))`.
    From `GATHER_ROWS` moved rows on, one index_select over the flattened tokens does it."""
    B, L, W = x.shape
    if index.numel() < GATHER_ROWS:
        return torch.gather(x, 1, index[..., None].expand(-1, -1, W))
    flat = (index + L * torch.arange(B, device=index.device)[:, None]).reshape(-1)
    return x.reshape(B * L, W).index_select(0, flat).view(B, index.shape[1], W)


def interleave(states: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
    """[B, T, W] x 2 -> [B, 2T, W] ordered s0, a0, s1, a1, ..."""
    B, T, W = states.shape
    return torch.stack([states, actions], dim=2).reshape(B, 2 * T, W)


def split(tokens: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """[B, 2T, W] -> state tokens [B, T, W], action tokens [B, T, W]."""
    return tokens[:, 0::2], tokens[:, 1::2]
