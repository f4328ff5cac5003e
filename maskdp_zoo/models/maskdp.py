"""MaskDP: a masked autoencoder over interleaved state/action tokens (Liu et al., 2022).

Pretraining (`forward`): embed states and actions separately, add fixed sin-cos positions,
keep a random subset of tokens (`random_masking`), encode only the visible tokens
(`forward_encoder`), put them back among shared mask tokens and decode the whole trajectory
(`forward_decoder`), and score every token, masked and visible (`forward_loss`; `loss="masked"`
scores the masked ones only, and `training_loss` then decodes only those).

Downstream use is `inpaint`: any mix of known states and actions in, the completed
trajectory out. Goal reaching and prompting are special cases of it (see policies/maskdp.py).
States here are already standardised; the policy owns the statistics.
"""

from __future__ import annotations

import numpy as np
import torch
from torch import nn

from maskdp_zoo.models.configs import MaskDPConfig
from maskdp_zoo.models.layers import (
    GATHER_ROWS,
    Transformer,
    head,
    init_weights,
    interleave,
    positions,
    sincos_table,
    split,
    take_rows,
)

POS_SCALE = 0.5  # the official code halves the sin-cos table


class MaskDPModel(nn.Module):
    def __init__(self, cfg: MaskDPConfig):
        super().__init__()
        self.cfg = cfg
        W = cfg.width
        self.state_embed = nn.Linear(cfg.obs_dim, W)
        self.action_embed = nn.Linear(cfg.action_dim, W)
        self.register_buffer("pos_table", sincos_table(2 * cfg.context, W) * POS_SCALE, persistent=False)
        self.encoder = Transformer(W, cfg.encoder_depth, cfg.heads)
        self.mask_token = nn.Parameter(torch.zeros(1, 1, W))
        self.decoder_state_proj = nn.Linear(W, W)
        self.decoder_action_proj = nn.Linear(W, W)
        self.decoder = Transformer(W, cfg.decoder_depth, cfg.heads)
        self.state_head = head(W, cfg.obs_dim)
        self.action_head = head(W, cfg.action_dim, tanh=True)
        init_weights(self)
        nn.init.normal_(self.mask_token, std=0.02)

    # ------------------------------------------------------------------ masking
    def random_masking(
        self, batch_size: int, T: int, rng: np.random.Generator, ratio: float | None = None
    ) -> torch.Tensor:
        """Which tokens stay visible: [B, 2T] bool, True = visible.

        One mask ratio is drawn from `mask_ratios` for the batch (as the official code does),
        unless `ratio` gives it; states and actions are masked independently (as the paper's
        text says), each keeping a random round(T * (1 - ratio)) >= 1 of its T tokens in every row.
        """
        if ratio is None:
            ratio = rng.choice(np.asarray(self.cfg.mask_ratios, dtype=float), size=1)[0]
        elif not 0.0 <= float(ratio) < 1.0:
            raise ValueError(f"a mask ratio is a fraction in [0, 1); got {ratio}")
        n_keep = max(1, int(np.round(T * (1.0 - ratio))))
        keep_s = np.argsort(rng.random((batch_size, T)), axis=1) < n_keep  # a random n_keep-subset per row
        keep_a = np.argsort(rng.random((batch_size, T)), axis=1) < n_keep
        return interleave(torch.from_numpy(keep_s)[..., None], torch.from_numpy(keep_a)[..., None])[..., 0]

    # ------------------------------------------------------------------ network
    def embed(self, states: torch.Tensor, actions: torch.Tensor, lengths: torch.Tensor | None = None) -> torch.Tensor:
        """states [B, T, D], actions [B, T, A] -> tokens [B, 2T, W] with positions."""
        tokens = interleave(self.state_embed(states), self.action_embed(actions))
        return tokens + self.positions(tokens.shape[1], lengths)

    def positions(self, L: int, lengths: torch.Tensor | None = None) -> torch.Tensor:
        """Positional rows, one per interleaved token: [L, W], interpolated past 2T. With
        `lengths` [B] (tokens that exist in each row of a padded batch), each row gets the
        rows of its own length, [B, L, W], so a row longer than 2T is interpolated to its own
        length, as if it ran alone."""
        if lengths is None or L <= self.pos_table.shape[0] or bool((lengths == L).all()):
            return positions(self.pos_table, L)  # every row's own rows: the table's first ones, or all stretched alike
        out = torch.zeros(len(lengths), L, self.pos_table.shape[1], dtype=self.pos_table.dtype)
        for n in torch.unique(lengths).tolist():
            out[lengths == n, :n] = positions(self.pos_table, n)
        return out

    def forward_encoder(self, tokens: torch.Tensor, visible: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Encode the visible tokens only. tokens [B, L, W], visible [B, L] -> latent [B, K, W], pad [B, K].

        Rows may keep different numbers of tokens (at inference); shorter rows are padded and
        the padding is masked out of attention.
        """
        counts = visible.sum(1)
        K = int(counts.max())
        order = torch.argsort((~visible).to(torch.int8), dim=1, stable=True)[:, :K]  # visible first, in order
        x = take_rows(tokens, order)  # [B, K, W]
        pad = torch.arange(K, device=tokens.device)[None] >= counts[:, None]  # [B, K]
        attn = None if not pad.any() else (~pad)[:, None, None, :]
        return self.encoder(x, attn_mask=attn), pad

    def forward_decoder(
        self,
        latent: torch.Tensor,
        visible: torch.Tensor,
        valid: torch.Tensor | None = None,
        read_actions: torch.Tensor | None = None,
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """Put encoded tokens back in place among mask tokens and decode the full sequence.

        latent [B, K, W], visible [B, L] -> predicted states [B, T, D], actions [B, T, A].
        `valid` [B, L] (optional) marks positions that exist; others are kept out of attention.
        `read_actions` [B] (optional): only the action at step read_actions[b] of each row is
        wanted; returns (None, actions [B, A]), and the decoder's last block computes only
        that token's output (what closed-loop acting reads).
        """
        x, attn = self._decoder_input(latent, visible, valid)
        if read_actions is not None:  # the action token of step t sits at 2t + 1
            return None, self.action_head(self.decoder(x, attn_mask=attn, rows=2 * read_actions + 1)[:, 0])
        s_out, a_out = split(self.decoder(x, attn_mask=attn))
        return self.state_head(s_out), self.action_head(a_out)

    def _decoder_input(self, latent, visible, valid=None) -> tuple[torch.Tensor, torch.Tensor | None]:
        """The decoder's input tokens [B, L, W]: the encoded tokens in place among mask tokens,
        projected, with positions; and its attention mask (None: every token exists)."""
        L = visible.shape[1]
        full = self._placed(latent, visible)
        s_tok, a_tok = split(full)
        x = interleave(self.decoder_state_proj(s_tok), self.decoder_action_proj(a_tok))
        x = x + self.positions(L, None if valid is None else valid.sum(1))
        attn = None if valid is None or bool(valid.all()) else valid[:, None, None, :]
        return x, attn

    def _placed(self, latent: torch.Tensor, visible: torch.Tensor) -> torch.Tensor:
        """latent [B, K, W], visible [B, L] -> [B, L, W]: each visible token's encoding at its
        place, the mask token elsewhere. From `GATHER_ROWS` tokens on, one `take_rows` from a
        table of every encoded token and, last, the mask token (its backward is an index_add,
        not torch.where's); below that, gathering and then placing the mask token costs less
        (`python benchmarks/token_moves.py`)."""
        (B, L), (K, W) = visible.shape, latent.shape[1:]
        mask = self.mask_token.to(latent.dtype)
        if B * L < GATHER_ROWS:
            return torch.where(visible[..., None], take_rows(latent, (visible.cumsum(1) - 1).clamp(min=0)), mask)
        table = torch.cat([latent.reshape(B * K, W), mask.view(1, W)])
        rank = (visible.cumsum(1) - 1) + K * torch.arange(B, device=visible.device)[:, None]
        return take_rows(table[None], torch.where(visible, rank, B * K).view(1, B * L)).view(B, L, W)

    def forward(self, states, actions, visible, valid=None, read_actions=None):
        lengths = None if valid is None else valid.sum(1)
        latent, _ = self.forward_encoder(self.embed(states, actions, lengths), visible)
        return self.forward_decoder(latent, visible, valid, read_actions)

    def forward_loss(self, states, actions, pred_states, pred_actions, visible) -> tuple[torch.Tensor, dict]:
        """MSE over all tokens, masked and visible (the paper's "total" loss), or over the
        masked tokens only (`loss="masked"`, the official code's other option: each token's
        error is its mean over dimensions, averaged over the masked tokens). The logged
        state_loss and action_loss are the two parts over the tokens the loss scores."""
        if self.cfg.loss == "total":
            state_loss, action_loss = (pred_states - states).pow(2).mean(), (pred_actions - actions).pow(2).mean()
            loss = state_loss + action_loss
        else:
            err_s = (pred_states - states).pow(2).mean(-1)  # [B, T], each token's error
            err_a = (pred_actions - actions).pow(2).mean(-1)
            hidden_s, hidden_a = (~visible[:, 0::2]).float(), (~visible[:, 1::2]).float()
            sum_s, sum_a = (err_s * hidden_s).sum(), (err_a * hidden_a).sum()
            loss = (sum_s + sum_a) / (hidden_s.sum() + hidden_a.sum()).clamp(min=1.0)
            state_loss, action_loss = sum_s / hidden_s.sum().clamp(min=1.0), sum_a / hidden_a.sum().clamp(min=1.0)
        return loss, {"loss": loss.item(), "state_loss": state_loss.item(), "action_loss": action_loss.item()}

    def training_loss(self, states, actions, visible) -> tuple[torch.Tensor, dict]:
        """One pretraining batch's loss (states standardised, `visible` [B, 2T] as
        `random_masking` draws it). With `loss="masked"`, when every row hides as many states,
        and as many actions, as the others (as `random_masking` guarantees), the decoder's last
        block and the heads run on the hidden tokens only, the only ones that loss reads: the
        same loss and gradients as decoding every token, up to float rounding, for less work."""
        hidden_s, hidden_a = (~visible[:, 0::2]).sum(1), (~visible[:, 1::2]).sum(1)
        equal = bool((hidden_s == hidden_s[0]).all() and (hidden_a == hidden_a[0]).all())
        if self.cfg.loss == "total" or not equal or int(hidden_s[0] + hidden_a[0]) == 0:
            return self.forward_loss(states, actions, *self(states, actions, visible), visible)
        latent, _ = self.forward_encoder(self.embed(states, actions), visible)
        x, _ = self._decoder_input(latent, visible)
        n_s, n_a = int(hidden_s[0]), int(hidden_a[0])
        # the hidden steps of each row, in order (False sorts first)
        steps_s = torch.argsort(visible[:, 0::2].to(torch.int8), dim=1, stable=True)[:, :n_s]
        steps_a = torch.argsort(visible[:, 1::2].to(torch.int8), dim=1, stable=True)[:, :n_a]
        out = self.decoder(x, rows=torch.cat([2 * steps_s, 2 * steps_a + 1], dim=1))  # [B, n_s + n_a, W]
        target_s, target_a = take_rows(states, steps_s), take_rows(actions, steps_a)
        err_s = (self.state_head(out[:, :n_s]) - target_s).pow(2).mean(-1)  # [B, n_s]
        err_a = (self.action_head(out[:, n_s:]) - target_a).pow(2).mean(-1)
        loss = (err_s.sum() + err_a.sum()) / (err_s.numel() + err_a.numel())
        state_loss = err_s.mean() if n_s else err_s.sum()
        action_loss = err_a.mean() if n_a else err_a.sum()
        return loss, {"loss": loss.item(), "state_loss": state_loss.item(), "action_loss": action_loss.item()}

    @torch.no_grad()
    def inpaint(self, states, actions, state_mask, action_mask, length=None, read_actions=None):
        """Fill in the unknown tokens. states [B, T, D] (standardised), actions [B, T, A],
        state_mask / action_mask [B, T] bool, True = known (the tokens left visible to the
        encoder); `length` [B] (optional) = steps that exist in each row.
        Returns the predicted states and actions, [B, T, D] and [B, T, A]; with
        `read_actions` [B], only the action at that step of each row: (None, [B, A])."""
        valid = None
        if length is not None:  # steps past a row's length do not exist: nothing there is visible
            step_ok = torch.arange(states.shape[1], device=states.device)[None] < length[:, None]
            valid = interleave(step_ok[..., None], step_ok[..., None])[..., 0]
            state_mask, action_mask = state_mask & step_ok, action_mask & step_ok
        states = torch.where(state_mask[..., None], states, torch.zeros_like(states))
        actions = torch.where(action_mask[..., None], actions, torch.zeros_like(actions))
        visible = interleave(state_mask[..., None], action_mask[..., None])[..., 0]
        return self.forward(states, actions, visible, valid, read_actions)
