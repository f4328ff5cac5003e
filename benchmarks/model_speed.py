"""MaskDP speed at the zoo's and the paper's sizes, each figure against a reference measured
in the same run.

    python benchmarks/model_speed.py [--presets zoo paper] [--threads 1] [--repeats 20]

Per preset:
- pretraining sequences/s (batch 64 windows of the config's context, one step per mask
  ratio of the config) of the default path, `fit`'s step (`training_loss`, which with the
  zoo's masked loss decodes only the hidden tokens, backward, and `make_optimizer`'s fused
  Adam), against the reference kept in this file: every token decoded and scored, with
  torch's per-tensor Adam loop, the implementation before both; ratio = default /
  reference. Also the default path against full decoding with the fused optimiser (what
  decoding only the hidden tokens gains) and against attention written out as
  softmax(QK^T / sqrt(d)) V (ratio = fused / naive). The four are timed interleaved, so load
  affects them alike; and the optimiser step alone, fused against the loop;
- the training step's achieved FLOP/s (forward + backward FLOPs counted by torch's
  FlopCounterMode, attention's products included, which torch counts on GPUs only) as a
  fraction of plain matmuls of the model's width doing the same FLOPs, timed in the same
  rounds as the steps; the share of the step's time spent in matrix products (torch's
  profiler), where 1 / that share bounds what any removal of the other work can gain; and
  the rate of those products themselves (their FLOPs over their time) against the same
  plain matmuls;
- closed-loop decision latency of `act()` at batch 1 against the bare model forward it runs
  on the same query, in the same inference mode, which decodes only the next action's token
  in the decoder's last block (ratio act / forward; the full inpainting is timed beside it,
  and so is the same call under no_grad, as acting ran it before inference mode, at batch 1
  and at batch 32), and the latency of one batch-32 call against 32 single-env calls (ratio
  32 single / batched), with the batch-32 call that decodes every token (open loop's first
  plan) beside it, and the batch-32 call with the tokens moved as the reference moves them
  (`gathers`). Those batch-32 calls are each an episode's first decision; the same
  comparison over whole 20-step goal episodes, the history growing as in an env, follows
  (`whole_episodes`), with the batched episode's model calls timed alone (act over them)
  and their FLOP/s as a fraction of same-width matmuls.
Absolute times on shared machines are noise; read the ratios.
"""

from __future__ import annotations

import argparse
import contextlib
import copy
import json
import math
import time

import numpy as np
import torch

import maskdp_zoo.models.layers as layers
import maskdp_zoo.models.maskdp as maskdp_model
from maskdp_zoo import MaskDP, preset
from maskdp_zoo.models.configs import TrainConfig
from maskdp_zoo.policies.queries import pack_queries
from maskdp_zoo.training.fit import make_optimizer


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


def gather_rows(x, index):
    """`layers.take_rows` as it was written before: torch.gather with an expanded index."""
    return torch.gather(x, 1, index[..., None].expand(-1, -1, x.shape[-1]))


def gather_placed(self, latent, visible):
    """`MaskDPModel._placed` as it was written before: the encoded tokens gathered to every
    position, then the mask token put in place of the hidden ones (torch.where)."""
    B, L = visible.shape
    placed = gather_rows(latent, (visible.cumsum(1) - 1).clamp(min=0))
    return torch.where(visible[..., None], placed, self.mask_token.to(latent.dtype).expand(B, L, -1))


@contextlib.contextmanager
def gathers():
    """Within it the model moves its tokens as the reference implementation did."""
    saved = layers.take_rows, maskdp_model.take_rows, maskdp_model.MaskDPModel._placed
    layers.take_rows = maskdp_model.take_rows = gather_rows
    maskdp_model.MaskDPModel._placed = gather_placed
    try:
        yield
    finally:
        layers.take_rows, maskdp_model.take_rows, maskdp_model.MaskDPModel._placed = saved


def interleaved(paths: dict, repeats: int) -> dict:
    """Median seconds per call of each path, timed in turns (the order rotating every round),
    so that load on a shared machine falls on all of them alike."""
    names = list(paths)
    seconds = {k: [] for k in names}
    for fn in paths.values():
        fn()  # warm-up
    for r in range(repeats):
        for k in names[r % len(names) :] + names[: r % len(names)]:
            t0 = time.perf_counter()
            paths[k]()
            seconds[k].append(time.perf_counter() - t0)
    return {k: float(np.median(v)) for k, v in seconds.items()}


def pretrain_batch(policy, batch, ratio=None):
    T, D, A = policy.config.context, policy.config.obs_dim, policy.config.action_dim
    return {
        "states": torch.randn(batch, T, D),
        "actions": torch.rand(batch, T, A) * 2 - 1,
        "visible": policy.model.random_masking(batch, T, np.random.default_rng(0), ratio=ratio),
    }


def full_decoding_loss(policy, b):
    """The loss as it was computed before `training_loss`: every token decoded, then scored."""
    m, states = policy.model, policy.normalize(b["states"])
    return m.forward_loss(states, b["actions"], *m(states, b["actions"], b["visible"]), b["visible"])


def pretrain_rates(policy, batch, repeats, step_flops) -> tuple[dict, float]:
    """Sequences/s of four training-step paths, each call one step on a fixed batch per mask
    ratio of the config (a step's cost depends on how many tokens it hides), timed
    interleaved (medians). "default" is `fit`'s; "full" decodes every token with the fused
    optimiser; "reference" decodes every token with torch's per-tensor Adam loop, the
    implementation before both; "naive" is the default with attention written out.
    Timed in the same rounds, so that load falls on it alike: plain matmuls of the model's
    width (`same_width_matmuls`) doing the FLOPs of the default call; their FLOP/s is returned too."""
    batches = ratio_batches(policy, batch)
    width, rows = policy.config.width, batch * 2 * policy.config.context
    matmuls = same_width_matmuls(width, rows, len(batches) * step_flops)
    default = make_optimizer(policy, TrainConfig(lr=1e-4), torch.device("cpu"))
    reference = torch.optim.Adam(policy.parameters(), lr=1e-4)  # the per-tensor loop

    def steps(optimizer, loss_of=lambda b: policy(b)[0]):
        for b in batches:
            loss = loss_of(b)
            optimizer.zero_grad()
            loss.backward()
            optimizer.step()

    def naive_steps():
        with attention(naive_attention):
            steps(default)

    def reference_steps():
        with gathers():
            steps(reference, lambda b: full_decoding_loss(policy, b)[0])

    def gather_steps():
        with gathers():
            steps(default)

    paths = {
        "default": lambda: steps(default),
        "full": lambda: steps(default, lambda b: full_decoding_loss(policy, b)[0]),
        "reference": reference_steps,
        "gathers": gather_steps,
        "naive": naive_steps,
        "matmul": matmuls,
    }
    seconds = interleaved(paths, repeats)
    matmul_seconds = seconds.pop("matmul")
    return {k: len(batches) * batch / v for k, v in seconds.items()}, matmuls.flops / matmul_seconds


def optimizer_steps(policy, batch, repeats) -> dict:
    """Milliseconds of one optimiser step alone (gradients in place, lr 0 so nothing drifts):
    fit's fused Adam against the per-tensor loop."""
    loss, _ = policy(pretrain_batch(policy, batch))
    loss.backward()
    fused = make_optimizer(policy, TrainConfig(lr=0.0), torch.device("cpu"))
    loop = torch.optim.Adam(policy.parameters(), lr=0.0)
    t = interleaved({"fused": fused.step, "loop": loop.step}, 10 * repeats)
    policy.zero_grad(set_to_none=True)
    return {k: v * 1e3 for k, v in t.items()}


def ratio_batches(policy, batch):
    return [pretrain_batch(policy, batch, r) for r in policy.config.mask_ratios]


def matmul_share(policy, batch) -> tuple[float, float]:
    """Share of a default training step's self CPU time in matrix products (one step per
    mask ratio), and their seconds per step under the profiler."""
    from torch.profiler import profile

    optimizer = make_optimizer(policy, TrainConfig(lr=1e-4), torch.device("cpu"))
    with profile() as prof:
        for b in ratio_batches(policy, batch):
            loss, _ = policy(b)
            optimizer.zero_grad()
            loss.backward()
            optimizer.step()
    events = prof.key_averages()
    total = sum(e.self_cpu_time_total for e in events)
    products = sum(e.self_cpu_time_total for e in events if e.key in {"aten::mm", "aten::addmm", "aten::bmm"})
    return products / total, products * 1e-6 / len(policy.config.mask_ratios)


def flop_counter():
    """Torch's FlopCounterMode, with attention's products counted too: the model's FLOPs,
    QK^T and PV forward and the four products of their gradients backward. Torch's formulas
    cover the GPU attention kernels only (and count the scores recomputed backward, which is
    the kernel's choice, not the model's work)."""
    from torch.utils import flop_counter as fc

    def forward(q, k, v, *_, **__):  # each argument arrives as its shape
        return fc.sdpa_flop_count(q, k, v)

    def backward(grad_out, q, k, v, *_, **__):
        return 2 * fc.sdpa_flop_count(q, k, v)

    aten = torch.ops.aten
    cpu_attention = {
        aten._scaled_dot_product_flash_attention_for_cpu: forward,
        aten._scaled_dot_product_flash_attention_for_cpu_backward: backward,
    }
    return fc.FlopCounterMode(display=False, custom_mapping=cpu_attention)


def step_flops(policy, batch) -> tuple[float, float]:
    """FLOPs of one training step (forward and backward), attention's included, and those of
    its linear layers' products alone (mm, addmm); the means over the config's mask ratios."""
    batches = ratio_batches(policy, batch)
    with flop_counter() as counter:
        for b in batches:
            loss, _ = policy(b)
            loss.backward()
    policy.zero_grad(set_to_none=True)
    per_op = {str(op): n for op, n in counter.get_flop_counts()["Global"].items()}
    products = per_op.get("aten.mm", 0) + per_op.get("aten.addmm", 0)
    return float(counter.get_total_flops()) / len(batches), float(products) / len(batches)


def same_width_matmuls(width: int, rows: int, flops: float):
    """A call doing about `flops` FLOPs as [rows, width] x [width, 4 width] products, the
    shape of the model's MLP layers over the whole batch; `.flops` is what it does."""
    x, w = torch.randn(rows, width), torch.randn(width, 4 * width)
    one = 2.0 * rows * width * 4 * width
    n = max(1, round(flops / one))

    def call():
        for _ in range(n):
            torch.mm(x, w)

    call.flops = n * one
    return call


@contextlib.contextmanager
def policy_mode(policy, mode):
    saved = policy.mode
    policy.mode = mode
    try:
        yield
    finally:
        policy.mode = saved


def goal_obs(n, D, budget=20, seed=0):
    rng = np.random.default_rng(seed)
    return {
        "observation": rng.normal(size=(n, D)).astype(np.float32),
        "achieved_goal": rng.normal(size=(n, D)).astype(np.float32),
        "desired_goal": rng.normal(size=(n, D)).astype(np.float32),
        "time_left": np.full((n, 1), budget, np.float32),
    }


def episode_model_calls(policy, play) -> list:
    """The inputs of every model call `play()` makes, in order (as `act` hands them over)."""
    calls, inpaint = [], policy.model.inpaint

    def record(*args, **kwargs):
        calls.append((args, kwargs))
        return inpaint(*args, **kwargs)

    policy.model.inpaint = record
    try:
        play()
    finally:
        del policy.model.inpaint  # the class's method again
    return calls


def whole_episodes(policy, many: dict, repeats: int) -> dict:
    """Batch-32 acting over whole goal episodes, from the first decision to the last, the goal
    history growing step by step as in an env (the budget of `many`, 20 steps): one `act()`
    on 32 envs per step against 32 single-env calls (one policy copy per env, so each keeps
    its own episode). Per step. Beside them, the batched episode's model calls alone, on the
    inputs act gave them, and plain matmuls of the model's width doing the FLOPs of those
    calls: what act adds to the model, and how near the model's own kernels run to the
    machine's matmul rate."""
    budget = int(many["time_left"][0, 0])
    batched = copy.deepcopy(policy)
    singles = [copy.deepcopy(policy) for _ in range(32)]

    def at(k):
        return {**many, "time_left": np.full((32, 1), budget - k, np.float32)}

    def batch32():
        batched.reset()
        for k in range(budget):
            batched.act(at(k), kind="goal")

    calls = episode_model_calls(batched, batch32)

    def model_calls():
        with torch.inference_mode():
            for args, kwargs in calls:
                batched.model.inpaint(*args, **kwargs)

    with flop_counter() as counter:
        model_calls()
    flops = float(counter.get_total_flops())
    matmuls = same_width_matmuls(policy.config.width, 32 * 2 * policy.config.context, flops)

    def loop32():
        for single in singles:
            single.reset()
        for k in range(budget):
            obs = at(k)
            for i, single in enumerate(singles):
                single.act({key: v[i] for key, v in obs.items()}, kind="goal")

    paths = {"batch32": batch32, "loop32": loop32, "model_calls": model_calls, "matmuls": matmuls}
    t = interleaved(paths, max(3, repeats // 4))
    return {
        "decision_ms_batch32_episode_step": round(t["batch32"] / budget * 1e3, 2),
        "decision_ms_32_single_calls_episode_step": round(t["loop32"] / budget * 1e3, 2),
        "decision_ratio_32_single_over_batched_episode": round(t["loop32"] / t["batch32"], 3),
        "decision_ratio_batch32_episode_act_over_model_calls": round(t["batch32"] / t["model_calls"], 3),
        "decision_ratio_32_single_over_batched_episode_model_calls_alone": round(t["loop32"] / t["model_calls"], 3),
        "batch32_episode_model_gflop_per_step": round(flops / budget / 1e9, 4),
        "batch32_episode_model_fraction_of_matmul_rate": round(
            flops / t["model_calls"] / (matmuls.flops / t["matmuls"]), 3
        ),
    }


def one_decision(policy):
    """An episode's first goal decision at batch 1, `act()` on one observation as a gym loop
    makes it, and the query its model call gets (one unpadded query, so no length mask):
    (act1, inputs, first), the last two for `bare_call`."""
    one = goal_obs(1, policy.config.obs_dim)
    single = {k: v[0] for k, v in one.items()}

    def act1():
        policy.reset()
        return policy.act(single, kind="goal")

    q = policy._query("goal", dict(one), 0, policy._memory_of(0, None))
    policy.reset()
    inputs = [torch.from_numpy(x)[None] for x in (q.states, q.actions, q.state_mask, q.action_mask)] + [None]
    return act1, inputs, torch.tensor([q.first])


def bare_call(policy, inputs, read, mode=torch.inference_mode):
    """The model call act makes (`read`: the next action's token only; None: the whole
    inpainting), in the inference mode act runs in, or under `mode`."""
    with mode():
        policy.model.inpaint(*inputs, read_actions=read)


def measure(preset_name: str, batch: int, repeats: int) -> dict:
    torch.manual_seed(0)
    policy = MaskDP(preset("maskdp", preset_name, obs_dim=24, action_dim=6, domain="walker"))
    cfg, D = policy.config, policy.config.obs_dim
    flops, product_flops = step_flops(policy, batch)
    rates, peak = pretrain_rates(policy, batch, repeats, flops)
    fused = rates["default"]
    mm_share, product_seconds = matmul_share(policy, batch)
    opt_ms = optimizer_steps(policy, batch, repeats)
    achieved = flops * fused / batch
    policy.eval()
    act1, one_query, first = one_decision(policy)
    many = goal_obs(32, D)

    def act32():
        policy.reset()
        policy.act(many, kind="goal")

    def loop32():
        for i in range(32):
            policy.reset()
            policy.act({k: v[i] for k, v in many.items()}, kind="goal")

    queries = [policy._query("goal", many, i, policy._memory_of(i, None)) for i in range(32)]
    policy.reset()
    *arrays, lengths = pack_queries(queries, D, cfg.action_dim).inputs()
    batch_32 = [torch.from_numpy(x) for x in arrays] + [None if lengths is None else torch.from_numpy(lengths)]
    firsts = torch.tensor([q.first for q in queries])

    def full32():  # a batch-32 call decoding every token (open loop's first plan)
        policy.reset()
        with policy_mode(policy, "open-loop"):
            policy.act(many, kind="goal")

    paths = {
        "act1": act1,
        "forward1": lambda: bare_call(policy, one_query, first),
        "full1": lambda: bare_call(policy, one_query, None),
        # as act ran before inference mode
        "forward1_no_grad": lambda: bare_call(policy, one_query, first, torch.no_grad),
    }
    t = interleaved(paths, 10 * repeats)
    lat1, fwd1, whole1, t1_no_grad = t["act1"], t["forward1"], t["full1"], t["forward1_no_grad"]
    in_modes = {
        "inference": lambda: bare_call(policy, batch_32, firsts),
        "no_grad": lambda: bare_call(policy, batch_32, firsts, torch.no_grad),
    }
    modes = interleaved(in_modes, 10 * repeats)

    def gathers32():  # the same batch-32 call with the tokens moved as the reference moved them
        with gathers():
            act32()

    t = interleaved({"act32": act32, "full32": full32, "loop32": loop32, "gathers32": gathers32}, max(3, repeats // 2))
    lat32, whole32, loop = t["act32"], t["full32"], t["loop32"]
    return {
        "preset": preset_name,
        "width": cfg.width,
        "context": cfg.context,
        "pretrain_batch": batch,
        "pretrain_sequences_per_s": round(fused, 1),
        "pretrain_sequences_per_s_reference": round(rates["reference"], 1),
        "pretrain_ratio_over_reference": round(fused / rates["reference"], 3),
        "pretrain_sequences_per_s_full_decoding": round(rates["full"], 1),
        "pretrain_ratio_over_full_decoding": round(fused / rates["full"], 3),
        "pretrain_sequences_per_s_gathers": round(rates["gathers"], 1),
        "pretrain_ratio_over_gathers": round(fused / rates["gathers"], 3),
        "pretrain_sequences_per_s_naive_attention": round(rates["naive"], 1),
        "pretrain_ratio_fused_over_naive": round(fused / rates["naive"], 3),
        "train_matmul_share_of_step": round(mm_share, 3),
        "optimizer_step_ms_fused": round(opt_ms["fused"], 3),
        "optimizer_step_ms_per_tensor_loop": round(opt_ms["loop"], 3),
        "train_step_gflop": round(flops / 1e9, 3),
        "train_gflop_per_s": round(achieved / 1e9, 2),
        "matmul_gflop_per_s_same_width": round(peak / 1e9, 2),
        "train_fraction_of_matmul_rate": round(achieved / peak, 3),
        "train_attention_share_of_flops": round(1 - product_flops / flops, 3),
        "train_products_fraction_of_matmul_rate": round(product_flops / product_seconds / peak, 3),
        "decision_ms_batch1": round(lat1 * 1e3, 2),
        "bare_forward_ms_batch1": round(fwd1 * 1e3, 2),
        "decision_ratio_act_over_forward": round(lat1 / fwd1, 3),
        "full_inpainting_ms_batch1": round(whole1 * 1e3, 2),
        "next_action_forward_speedup_over_full_batch1": round(whole1 / fwd1, 3),
        "bare_forward_ms_batch1_no_grad": round(t1_no_grad * 1e3, 2),
        "inference_mode_speedup_batch1": round(t1_no_grad / fwd1, 3),
        "inference_mode_speedup_batch32_model_call": round(modes["no_grad"] / modes["inference"], 3),
        "decision_ms_batch32_full_decoding": round(whole32 * 1e3, 2),
        "decision_ms_batch32": round(lat32 * 1e3, 2),
        "decision_ms_32_single_calls": round(loop * 1e3, 2),
        "decision_ratio_32_single_over_batched": round(loop / lat32, 3),
        "decision_ms_batch32_gathers": round(t["gathers32"] * 1e3, 2),
        "decision_batch32_speedup_over_gathers": round(t["gathers32"] / lat32, 3),
        **whole_episodes(policy, many, repeats),
    }


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--presets", nargs="+", default=["zoo", "paper"], choices=["tiny", "zoo", "paper"])
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--repeats", type=int, default=20)
    p.add_argument("--paper-repeats", type=int, default=3, help="repeats at the paper's size (seconds per step)")
    p.add_argument("--batch", type=int, default=64)
    args = p.parse_args()
    torch.set_num_threads(args.threads)
    for name in args.presets:
        repeats = args.paper_repeats if name == "paper" else args.repeats
        print(json.dumps({"threads": args.threads, **measure(name, args.batch, repeats)}, indent=2), flush=True)


if __name__ == "__main__":
    main()
