"""Closed-loop evaluation throughput: the batched vector-env harness against one env at a time,
both measured in the same run on the same suite entries and policy.

    python benchmarks/eval_throughput.py [--model maskdp-walker] [--task walker-walk] [--entries 64] [--num-envs 16]

Without a bundled model it uses an untrained zoo-size MaskDP (speed does not depend on the
weights); without a bundled suite it builds one from two random-policy episodes. The two paths
are timed in alternating rounds; prints the median env steps per second of each, the ratio
batched / single of the medians, and each round's ratio.
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time

import gymnasium as gym
import numpy as np
import torch

import maskdp_envs
import maskdp_zoo
from maskdp_envs.suite import bundled_suites, generate_goal_suite, suite_name
from maskdp_zoo import MaskDP, preset
from maskdp_zoo.data import collect, read_episodes
from maskdp_zoo.evaluation import run_sequential, run_suite


def one_at_a_time(policy, env_id, suite, entries):
    env = gym.make(env_id, suite=suite)
    t0 = time.perf_counter()
    infos = run_sequential(policy, env, range(entries))
    return sum(info["step"] for info in infos), time.perf_counter() - t0


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--model", default="maskdp-walker")
    p.add_argument("--task", default="walker-walk")
    p.add_argument("--entries", type=int, default=64)
    p.add_argument("--num-envs", type=int, default=16)
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--rounds", type=int, default=4, help="timings of each path, alternating; the medians are compared")
    args = p.parse_args()
    torch.set_num_threads(args.threads)
    domain, _, task = args.task.partition("-")
    try:
        policy, source = maskdp_zoo.from_pretrained(args.model), args.model
    except ValueError:  # no bundled model yet
        spec = maskdp_envs.task_spec(domain, task)
        policy = MaskDP(preset("maskdp", "zoo", obs_dim=spec.obs_dim, action_dim=spec.action_dim, domain=domain))
        source = "untrained zoo-size MaskDP"
    tmp = tempfile.TemporaryDirectory()
    name = suite_name(domain, task, "goal", 0)
    if name in bundled_suites():
        suite = name
    else:
        collect(f"maskdp/{args.task}-v0", "random", 2, 0.0, 0, tmp.name, progress=False)
        suite = str(generate_goal_suite(read_episodes(tmp.name), domain, task, seed=0).save(f"{tmp.name}/goal.npz"))
    # Making envs compiles the MuJoCo model once per process and simulator: timed apart, then
    # both paths run on already-compiled simulators (as every suite after a process's first).
    t0 = time.perf_counter()
    envs = [gym.make(f"maskdp/{args.task}-goal-v0", suite=suite) for _ in range(args.num_envs)]
    for env in envs:
        env.close()
    make_s = time.perf_counter() - t0
    single, batched = [], []
    for r in range(args.rounds):  # alternating, the order flipping each round: load falls on both alike
        for path in ("single", "batched") if r % 2 == 0 else ("batched", "single"):
            if path == "single":
                steps, seconds = one_at_a_time(policy, f"maskdp/{args.task}-goal-v0", suite, args.entries)
                single.append(seconds)
            else:
                t0 = time.perf_counter()
                run_suite(
                    policy,
                    domain,
                    task,
                    "goal",
                    suite=suite,
                    num_envs=args.num_envs,
                    limit=args.entries,
                    progress=False,
                )
                batched.append(time.perf_counter() - t0)
    single_s, batched_s = float(np.median(single)), float(np.median(batched))
    print(
        json.dumps(
            {
                "policy": source,
                "task": args.task,
                "entries": args.entries,
                "env_steps": steps,
                "num_envs": args.num_envs,
                "threads": args.threads,
                "rounds": args.rounds,
                "ratio_per_round": [round(a / b, 3) for a, b in zip(single, batched)],
                "first_make_of_all_envs_s": round(make_s, 2),
                "single_env_steps_per_s": round(steps / single_s, 1),
                "batched_env_steps_per_s": round(steps / batched_s, 1),
                "ratio_batched_over_single": round(single_s / batched_s, 3),
            },
            indent=2,
        )
    )


if __name__ == "__main__":
    main()
