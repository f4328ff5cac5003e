"""Roll a policy out and write ExoRL-format episodes (episode_{idx}_{len}.npz with physics).

Examples:
  maskdp-zoo collect --task walker-walk --policy random --episodes 10 --out data/walker-walk-random
  maskdp-zoo collect --task walker-walk --policy checkpoints/td3-walker-walk --noise 0.2 --episodes 100 --out data/ww
"""
from __future__ import annotations

import json
import time

from maskdp_zoo.commands.common import TASK_HELP, parse_task


def add_arguments(p):
    p.add_argument("--task", type=parse_task, required=True, help=TASK_HELP)
    p.add_argument("--policy", default="random", help="'random' or an exported expert directory (default: random)")
    p.add_argument("--episodes", type=int, default=10, help="number of 1000-step episodes (default: 10)")
    p.add_argument("--noise", type=float, default=0.0, help="std of Gaussian action noise per dimension (default: 0)")
    p.add_argument("--seed", type=int, default=0, help="episode e is reset with seed+e (default: 0)")
    p.add_argument("--start-index", type=int, default=0, help="index of the first episode file (default: 0)")
    p.add_argument("--out", required=True, help="output directory")


def run(args) -> int:
    import gymnasium as gym

    import maskdp_zoo  # noqa: F401  (registers envs)
    from maskdp_zoo.data import collect, write_metadata

    domain, task = args.task
    policy = args.policy
    if policy != "random":
        from maskdp_zoo.experts.actor import ExpertActor

        policy = ExpertActor.from_dir(policy)
    env = gym.make(f"maskdp/{domain}-{task}-v0")
    t0 = time.time()
    paths = collect(env, policy, args.episodes, args.noise, args.seed, args.out, start_index=args.start_index)
    write_metadata(args.out, {"format_version": 1, "domain": domain, "task": task, "policy": args.policy,
                              "action_noise": args.noise, "seed": args.seed, "episodes": len(paths),
                              "start_index": args.start_index})
    print(json.dumps({"episodes": len(paths), "out": args.out, "seconds": round(time.time() - t0, 1)}))
    return 0
