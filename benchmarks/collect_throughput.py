"""Data-collection throughput against the raw dm-control step rate, measured in the same run.

    python benchmarks/collect_throughput.py [--task walker-walk] [--steps 5000] [--expert DIR]

Prints steps/s of (a) bare dm-control `env.step` with uniform actions, (b) our
`maskdp/<task>-v0` env with the same actions, (c) `collect` with a policy (the committed
expert if present, else random) writing ExoRL files, and the ratios (b)/(a) and (c)/(a).
Absolute numbers on shared machines are noise; the ratios are the result.
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time

import numpy as np
import torch


def raw_rate(domain, task, steps):
    from maskdp_envs.tasks import load_dm_env

    env = load_dm_env(domain, task, seed=0)
    spec = env.action_spec()
    rng = np.random.default_rng(0)
    acts = rng.uniform(spec.minimum, spec.maximum, (steps, spec.shape[0]))
    env.reset()
    t0 = time.perf_counter()
    for a in acts:
        if env.step(a).last():
            env.reset()
    return steps / (time.perf_counter() - t0)


def env_rate(domain, task, steps):
    from maskdp_envs.base import DMControlEnv

    env = DMControlEnv(domain, task)
    rng = np.random.default_rng(0)
    acts = rng.uniform(-1, 1, (steps, env.action_space.shape[0])).astype(np.float32)
    env.reset(seed=0)
    t0 = time.perf_counter()
    for a in acts:
        if env.step(a)[3]:
            env.reset()
    return steps / (time.perf_counter() - t0)


def collect_rate(domain, task, episodes, expert):
    from maskdp_zoo.data import collect

    policy = "random"
    if expert:
        from maskdp_zoo.experts.actor import ExpertActor

        policy = ExpertActor.from_dir(expert)
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        collect(f"maskdp/{domain}-{task}-v0", policy, episodes, 0.2, 0, tmp, progress=False)
        return episodes * 1000 / (time.perf_counter() - t0)


def main():
    import maskdp_zoo  # noqa: F401
    from maskdp_zoo.hub import bundled_dir

    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--task", default="walker-walk")
    p.add_argument("--steps", type=int, default=5000)
    p.add_argument("--expert", default=None, help="expert dir (default: checkpoints/td3-<task> if present)")
    args = p.parse_args()
    torch.set_num_threads(1)
    domain, _, task = args.task.partition("-")
    expert = args.expert or (
        str(bundled_dir() / f"td3-{args.task}")
        if (bundled_dir() / f"td3-{args.task}" / "config.json").exists()
        else None
    )
    raw = raw_rate(domain, task, args.steps)
    ours = env_rate(domain, task, args.steps)
    col = collect_rate(domain, task, max(1, args.steps // 1000), expert)
    out = {
        "task": args.task,
        "raw_dm_control_steps_per_s": round(raw),
        "env_steps_per_s": round(ours),
        "collect_steps_per_s": round(col),
        "collect_policy": expert or "random",
        "env_over_raw": round(ours / raw, 3),
        "collect_over_raw": round(col / raw, 3),
    }
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
