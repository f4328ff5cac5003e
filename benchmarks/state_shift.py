"""How far offline RL's exploratory states lie from the statistics a pretrained trunk normalises
with.

    python benchmarks/state_shift.py [--task walker-walk] [--episodes 100]

`OfflineTD3.from_source` keeps the source checkpoint's state statistics (those of its
near-expert pretraining data); scratch and the MLP agents take the exploratory data's own.
This prints, for each bundled source, the |z| percentiles of the exploratory states under
that source's statistics, the largest per-dimension 99th percentile, and the ratio of the
exploratory std to the source's, per dimension (median and range).
"""

from __future__ import annotations

import argparse
import json

import numpy as np

from maskdp_zoo import from_pretrained
from maskdp_zoo.data.episodes import read_episodes
from maskdp_zoo.data.recipes import dataset_dir


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--task", default="walker-walk")
    p.add_argument("--episodes", type=int, default=100, help="exploratory episodes read")
    p.add_argument("--sources", nargs="+", default=["maskdp-walker", "gpt-walker"])
    args = p.parse_args()
    domain, _, task = args.task.partition("-")
    episodes = read_episodes(dataset_dir(domain, task, "exploratory"), limit=args.episodes)
    states = np.concatenate([e["observation"] for e in episodes]).astype(np.float64)
    for source in args.sources:
        policy = from_pretrained(source)
        mean, std = policy.state_mean.numpy().astype(np.float64), policy.state_std.numpy().astype(np.float64)
        z = np.abs((states - mean) / std)
        ratio = states.std(0) / std
        print(
            json.dumps(
                {
                    "source": source,
                    "exploratory_states": len(states),
                    "abs_z_median": round(float(np.median(z)), 2),
                    "abs_z_p90": round(float(np.percentile(z, 90)), 2),
                    "abs_z_p99": round(float(np.percentile(z, 99)), 2),
                    "abs_z_max": round(float(z.max()), 1),
                    "worst_dimension_p99": round(float(np.percentile(z, 99, axis=0).max()), 1),
                    "std_ratio_median": round(float(np.median(ratio)), 2),
                    "std_ratio_range": [round(float(ratio.min()), 2), round(float(ratio.max()), 2)],
                }
            )
        )


if __name__ == "__main__":
    main()
