"""What Jaco's goal distance is made of: each observation key's share of the squared L2
distance from a suite entry's start to its goal, summed over the bundled single-goal suites.

    python benchmarks/jaco_distance_shares.py [--seeds 0 1 2] [--limit 100]

The paper's metric runs over the full 45-number observation (`maskdp_envs.jaco.OBS_KEYS`); this
shows which keys it weighs, e.g. how little the pinch site's position counts.
"""

from __future__ import annotations

import argparse

import numpy as np

from maskdp_envs.jaco import OBS_KEYS
from maskdp_envs.suite import resolve_suite, suite_name


def key_slices() -> dict[str, slice]:
    """Each key's slice of the flat observation, from the task's own observation spec."""
    from maskdp_envs.jaco import load_jaco

    spec = load_jaco(seed=0).observation_spec()
    out, start = {}, 0
    for key in OBS_KEYS:
        n = int(np.prod(spec[key].shape))
        out[key], start = slice(start, start + n), start + n
    return out


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    p.add_argument("--limit", type=int, default=100, help="entries per suite")
    args = p.parse_args()
    slices, total = key_slices(), {}
    for seed in args.seeds:
        suite = resolve_suite(suite_name("jaco", "reach", "goal", seed), "jaco", "reach", "goal")
        start = np.stack([suite.entry(i)["start_obs"] for i in range(min(args.limit, len(suite)))]).astype(np.float64)
        goal = np.stack([suite.entry(i)["goal_obs"] for i in range(min(args.limit, len(suite)))]).astype(np.float64)
        for key, sl in slices.items():
            total[key] = total.get(key, 0.0) + float(((start[:, sl] - goal[:, sl]) ** 2).sum())
    whole = sum(total.values())
    print(f"share of the squared start-to-goal distance, jaco-reach goal suites {args.seeds}, first {args.limit}:")
    for key, v in sorted(total.items(), key=lambda kv: -kv[1]):
        print(f"  {key:38s} {v / whole:.3f}")


if __name__ == "__main__":
    main()
