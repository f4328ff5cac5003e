"""The cost of the reset that starts every suite entry: `reset(options={"physics": state})`,
against what it replaced, a full reset (the task's own episode initialisation) followed by
`set_physics_state`, timed interleaved in one process.

    python benchmarks/reset_cost.py [--repeats 50]

Both give the same episode (tests/test_envs_api.py); the ratio is full / restoring.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from maskdp_envs.base import DMControlEnv

TASKS = (("walker", "walk"), ("cheetah", "run"), ("quadruped", "walk"), ("jaco", "reach"))


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--repeats", type=int, default=50)
    args = p.parse_args()
    for domain, task in TASKS:
        env = DMControlEnv(domain, task)
        env.reset(seed=0)
        for a in np.random.default_rng(0).uniform(-1, 1, (5, env.action_space.shape[0])):
            env.step(a.astype(np.float32))
        state = env.get_physics_state()

        def restoring():
            env.reset(options={"physics": state})

        def full():
            env.reset()
            env.set_physics_state(state)

        times = {"restoring": [], "full": []}
        for _ in range(args.repeats):
            for name, fn in (("restoring", restoring), ("full", full)):
                t0 = time.perf_counter()
                fn()
                times[name].append(time.perf_counter() - t0)
        r, f = (float(np.median(times[k])) * 1e3 for k in ("restoring", "full"))
        out = {"task": f"{domain}-{task}", "restoring_reset_ms": round(r, 2), "full_reset_then_restore_ms": round(f, 2)}
        print(json.dumps({**out, "ratio_full_over_restoring": round(f / r, 1)}), flush=True)
        env.close()


if __name__ == "__main__":
    main()
