"""Tour the environments: collect a few episodes, build suites, and score a random policy.

Runs on real dm-control physics in a temporary directory; prints, per env kind, the score of
uniform random actions (the floor any trained policy must beat).
"""

from __future__ import annotations

import json
import tempfile

import numpy as np

from maskdp_zoo.commands.common import TASK_HELP, nonnegative_int, parse_task, positive_int


def add_arguments(p):
    p.add_argument("--task", type=parse_task, default=("walker", "walk"), help=TASK_HELP + " (default: walker-walk)")
    p.add_argument("--episodes", type=positive_int, default=2, help="episodes to collect for the suites (default: 2)")
    p.add_argument(
        "--trials", type=positive_int, default=10, help="suite entries to roll out per env kind (default: 10)"
    )
    p.add_argument(
        "--seed", type=nonnegative_int, default=0, help="seed for collection, suites and actions (default: 0)"
    )


DEMO_SUITE_ENTRIES = 100  # the multi-goal and prompt generators' default size (the goal suite holds more)


def run(args) -> int:
    import gymnasium as gym

    import maskdp_zoo  # noqa: F401
    from maskdp_envs.suite import GENERATORS
    from maskdp_zoo.data import collect, read_episodes

    domain, task = args.task
    if args.trials > DEMO_SUITE_ENTRIES:
        raise ValueError(
            f"--trials must be at most {DEMO_SUITE_ENTRIES}, the entries of the smallest suite the demo builds"
        )
    out = {}
    with tempfile.TemporaryDirectory() as tmp:
        collect(f"maskdp/{domain}-{task}-v0", "random", args.episodes, 0.0, args.seed, f"{tmp}/eps")
        episodes = read_episodes(f"{tmp}/eps")
        for kind, generate in GENERATORS.items():
            path = generate(episodes, domain, task, seed=args.seed).save(f"{tmp}/{kind}.npz")
            env = gym.make(f"maskdp/{domain}-{task}-{kind}-v0", suite=path)
            env.action_space.seed(args.seed)
            scores = []
            for i in range(args.trials):
                obs, info = env.reset(options={"index": i})
                done = False
                while not done:
                    obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
                    done = terminated or truncated
                scores.append(
                    info[{"goal": "min_distance", "multigoal": "mean_min_distance", "prompt": "return"}[kind]]
                )
            metric = {
                "goal": "min L2 distance",
                "multigoal": "mean per-goal min L2 distance",
                "prompt": "return over 60 steps",
            }[kind]
            out[kind] = {
                "metric": metric,
                "random_policy_mean": round(float(np.mean(scores)), 3),
                "trials": args.trials,
            }
            print(
                f"maskdp/{domain}-{task}-{kind}-v0: random policy {metric} = {np.mean(scores):.3f} "
                f"over {args.trials} suite entries (seed {args.seed})"
            )
    print(json.dumps(out))
    return 0
