"""Where the time goes: shares of a MaskDP training step, of batch-32 acting, of a TD3 update
and of the 16-env evaluation harness.

    python benchmarks/profile_shares.py [--steps 10] [--episodes 3] [--updates 100] [--entries 64]

- MaskDP pretraining (walker dimensions, batch 64, `fit`'s step with its fused Adam), at the
  zoo's and the paper's size: torch's profiler over `--steps` steps; prints the share of self
  CPU time in matrix products, GELU (forward and backward), attention (forward and backward),
  copies, LayerNorm and the optimiser step.

- Acting (zoo-size MaskDP, `--episodes` 20-step goal episodes on 32 envs, one `act()` per
  step): the same shares of self CPU time, for the batch-32 calls.

- TD3 (walker-walk, batch 256, 2x256 MLPs, one thread): torch's profiler over `--updates`
  updates; prints the share of self CPU time in matrix products (addmm, mm) and in the
  optimiser step. Matrix products are what a faster loop cannot remove.
- Harness (bundled MaskDP, walker-walk goal suite, 16 envs): cProfile over `--entries`
  entries; prints the share of the model's forward (torch ops), MuJoCo stepping and
  dm-control's reward code, and of gymnasium's vector-env info merging.
Shares, not absolute times, are what this measures; they hold on a loaded machine too.
"""

from __future__ import annotations

import argparse
import cProfile
import json
import pstats

import numpy as np
import torch


def td3_shares(updates: int) -> dict:
    from torch.profiler import profile

    from maskdp_envs.base import DMControlEnv
    from maskdp_zoo.experts.td3 import NStepReplay, TD3Agent, TD3Config

    env = DMControlEnv("walker", "walk")
    D, A = env.observation_space.shape[0], env.action_space.shape[0]
    agent = TD3Agent(D, A, TD3Config(n_step=1).check(), seed=0)
    replay = NStepReplay(D, A, 10_000, 1, 0.99)
    rng = np.random.default_rng(0)
    obs, _ = env.reset(seed=0)
    for _ in range(2000):
        action = rng.uniform(-1, 1, A).astype(np.float32)
        nxt, r, term, trunc, _ = env.step(action)
        replay.add(obs, action, r, nxt, term, trunc)
        obs = env.reset()[0] if term or trunc else nxt
    for _ in range(10):
        agent.update(replay.sample(256, agent.generator))
    with profile() as prof:
        for _ in range(updates):
            agent.update(replay.sample(256, agent.generator))
    events = prof.key_averages()
    total = sum(e.self_cpu_time_total for e in events)
    share = lambda names: sum(e.self_cpu_time_total for e in events if e.key in names) / total  # noqa: E731
    optim = sum(e.cpu_time_total for e in events if e.key.startswith("Optimizer.step")) / total
    return {"matmul_share": round(share({"aten::addmm", "aten::mm"}), 3), "optimizer_step_share": round(optim, 3)}


def maskdp_training_shares(preset_name: str, steps: int) -> dict:
    from torch.profiler import profile

    from maskdp_zoo import MaskDP, preset
    from maskdp_zoo.models.configs import TrainConfig
    from maskdp_zoo.training.fit import make_optimizer

    torch.manual_seed(0)
    policy = MaskDP(preset("maskdp", preset_name, obs_dim=24, action_dim=6, domain="walker"))
    T = policy.config.context
    batch = {
        "states": torch.randn(64, T, 24),
        "actions": torch.rand(64, T, 6) * 2 - 1,
        "visible": policy.model.random_masking(64, T, np.random.default_rng(0)),
    }
    optimizer = make_optimizer(policy, TrainConfig(lr=1e-4), torch.device("cpu"))

    def step():
        loss, _ = policy(batch)
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()

    step()
    with profile() as prof:
        for _ in range(steps):
            step()
    events = prof.key_averages()
    optimizer = sum(e.cpu_time_total for e in events if e.key.startswith("Optimizer.step"))
    return {**op_shares(prof), "optimizer_step_share": round(optimizer / sum(e.self_cpu_time_total for e in events), 3)}


def op_shares(prof) -> dict:
    """Shares of self CPU time in the model's kinds of work, from a torch profile."""
    events = prof.key_averages()
    total = sum(e.self_cpu_time_total for e in events)

    def share(pred) -> float:
        return round(sum(e.self_cpu_time_total for e in events if pred(e.key)) / total, 3)

    return {
        "matmul_share": share(lambda k: k in {"aten::mm", "aten::addmm", "aten::bmm"}),
        "gelu_share": share(lambda k: k.startswith("aten::gelu")),
        "attention_share": share(lambda k: "scaled_dot_product" in k),
        "copy_share": share(lambda k: k in {"aten::copy_", "aten::_to_copy"}),
        "layer_norm_share": share(lambda k: "layer_norm" in k),
    }


def acting_shares(episodes: int) -> dict:
    """Batch-32 closed-loop acting over whole 20-step goal episodes (zoo-size MaskDP, walker
    dimensions, the history growing as in an env): where the torch ops' time goes."""
    from torch.profiler import profile

    from maskdp_zoo import MaskDP, preset

    torch.manual_seed(0)
    policy = MaskDP(preset("maskdp", "zoo", obs_dim=24, action_dim=6, domain="walker")).eval()
    rng = np.random.default_rng(0)
    obs = {k: rng.normal(size=(32, 24)).astype(np.float32) for k in ("observation", "desired_goal")}

    def episode():
        policy.reset()
        for k in range(20):
            policy.act({**obs, "time_left": np.full((32, 1), 20 - k, np.float32)}, kind="goal")

    episode()
    with profile() as prof:
        for _ in range(episodes):
            episode()
    return op_shares(prof)


def harness_shares(entries: int) -> dict:
    import maskdp_zoo
    from maskdp_zoo.evaluation import run_suite

    policy = maskdp_zoo.from_pretrained("maskdp-walker")
    run_suite(policy, "walker", "walk", "goal", num_envs=16, limit=16, progress=False)  # warm up
    prof = cProfile.Profile()
    prof.enable()
    run_suite(policy, "walker", "walk", "goal", num_envs=16, limit=entries, progress=False)
    prof.disable()
    stats = pstats.Stats(prof).stats
    total = sum(v[2] for v in stats.values())  # tottime

    def share(pred) -> float:
        return round(sum(v[2] for k, v in stats.items() if pred(k)) / total, 3)

    return {
        "torch_ops_share": share(lambda k: k[0] == "~" and "torch" in k[2]),
        "mujoco_step_share": share(lambda k: k[0] == "~" and "mj_step" in k[2]),
        "dm_control_reward_share": share(lambda k: "dm_control/utils/rewards" in k[0]),
        "vector_env_info_share": share(lambda k: "gymnasium/vector" in k[0]),
        "seconds": round(total, 2),
    }


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--steps", type=int, default=10, help="MaskDP training steps profiled (3 at paper size)")
    p.add_argument("--episodes", type=int, default=3, help="batch-32 goal episodes of acting profiled")
    p.add_argument("--updates", type=int, default=100)
    p.add_argument("--entries", type=int, default=64)
    p.add_argument("--threads", type=int, default=1)
    args = p.parse_args()
    torch.set_num_threads(args.threads)
    for name, steps in (("zoo", args.steps), ("paper", max(1, min(3, args.steps)))):
        print(json.dumps({f"maskdp_training_{name}": maskdp_training_shares(name, steps)}), flush=True)
    print(json.dumps({"acting_batch32_episodes": acting_shares(args.episodes)}), flush=True)
    print(json.dumps({"td3_update": td3_shares(args.updates)}), flush=True)
    print(json.dumps({"harness_16_envs": harness_shares(args.entries)}), flush=True)


if __name__ == "__main__":
    main()
