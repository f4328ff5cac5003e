"""MaskDP speed: pretraining throughput and closed-loop decision latency, each against a naive
reference measured in the same run.

    python benchmarks/model_speed.py [--preset zoo] [--threads 2] [--repeats 20]

- pretraining sequences/s (batch 64 windows of the config's context) with
  `F.scaled_dot_product_attention`, against the same model with attention written out as
  softmax(QK^T / sqrt(d)) V (the naive reference); ratio = fused / naive;
- closed-loop decision latency for one goal-reaching step at batch 1 and batch 32, against
  the naive way of serving 32 envs (32 single-env calls); ratio = naive / batched.
Absolute times on shared machines are noise; read the ratios.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import time

import numpy as np
import torch

import maskdp_zoo.models.layers as layers
from maskdp_zoo import MaskDP, preset


def naive_attention(q, k, v, attn_mask=None, is_causal=False):
    scores = q @ k.transpose(-2, -1) / math.sqrt(q.shape[-1])
    if is_causal:
        L = q.shape[-2]
        scores = scores.masked_fill(~torch.ones(L, L, dtype=torch.bool).tril(), float("-inf"))
    if attn_mask is not None:
        scores = scores.masked_fill(~attn_mask, float("-inf"))
    return torch.softmax(scores, dim=-1) @ v


@contextlib.contextmanager
def attention(fn):
    saved = layers.F.scaled_dot_product_attention
    layers.F.scaled_dot_product_attention = fn
    try:
        yield
    finally:
        layers.F.scaled_dot_product_attention = saved


def timed(fn, repeats):
    fn()  # warm-up
    t0 = time.perf_counter()
    for _ in range(repeats):
        fn()
    return (time.perf_counter() - t0) / repeats


def pretrain_rate(policy, batch, repeats):
    T, D, A = policy.config.context, policy.config.obs_dim, policy.config.action_dim
    rng = np.random.default_rng(0)
    b = {
        "states": torch.randn(batch, T, D),
        "actions": torch.rand(batch, T, A) * 2 - 1,
        "visible": policy.model.random_masking(batch, T, rng),
    }
    opt = torch.optim.Adam(policy.parameters(), lr=1e-4)

    def step():
        loss, _ = policy(b)
        opt.zero_grad()
        loss.backward()
        opt.step()

    return batch / timed(step, repeats)


def goal_obs(n, D, budget=20, seed=0):
    rng = np.random.default_rng(seed)
    return {
        "observation": rng.normal(size=(n, D)).astype(np.float32),
        "achieved_goal": rng.normal(size=(n, D)).astype(np.float32),
        "desired_goal": rng.normal(size=(n, D)).astype(np.float32),
        "time_left": np.full((n, 1), budget, np.float32),
    }


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--preset", default="zoo", choices=["tiny", "zoo", "paper"])
    p.add_argument("--threads", type=int, default=2)
    p.add_argument("--repeats", type=int, default=20)
    p.add_argument("--batch", type=int, default=64)
    args = p.parse_args()
    torch.set_num_threads(args.threads)
    torch.manual_seed(0)
    policy = MaskDP(preset("maskdp", args.preset, obs_dim=24, action_dim=6, domain="walker"))
    D = policy.config.obs_dim
    fused = pretrain_rate(policy, args.batch, args.repeats)
    with attention(naive_attention):
        naive = pretrain_rate(policy, args.batch, args.repeats)
    policy.eval()
    one = goal_obs(1, D)
    single = {k: v[0] for k, v in one.items()}
    many = goal_obs(32, D)

    def act1():
        policy.reset()
        policy.act(single)

    def act32():
        policy.reset()
        policy.act(many)

    def loop32():
        for i in range(32):
            policy.reset()
            policy.act({k: v[i] for k, v in many.items()})

    lat1, lat32 = timed(act1, args.repeats), timed(act32, args.repeats)
    loop = timed(loop32, max(2, args.repeats // 4))
    with attention(naive_attention):
        lat1_naive = timed(act1, args.repeats)
    out = {
        "preset": args.preset,
        "threads": args.threads,
        "width": policy.config.width,
        "context": policy.config.context,
        "pretrain_batch": args.batch,
        "pretrain_sequences_per_s": round(fused, 1),
        "pretrain_sequences_per_s_naive_attention": round(naive, 1),
        "pretrain_ratio_fused_over_naive": round(fused / naive, 3),
        "decision_ms_batch1": round(lat1 * 1e3, 2),
        "decision_ms_batch1_naive_attention": round(lat1_naive * 1e3, 2),
        "decision_ratio_batch1_naive_over_fused": round(lat1_naive / lat1, 3),
        "decision_ms_batch32": round(lat32 * 1e3, 2),
        "decision_ms_32_single_calls": round(loop * 1e3, 2),
        "decision_ratio_32_single_over_batched": round(loop / lat32, 3),
    }
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
