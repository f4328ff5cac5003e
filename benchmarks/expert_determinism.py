"""Whether an expert's actions depend on the CPU's float kernels: run it under several MKL code
paths and compare the bits.

    python benchmarks/expert_determinism.py [--expert td3-walker-walk] [--n 4096]

Each MKL_CBWR setting makes MKL take another code path on this machine, as another CPU would.
It prints, per setting, a hash of the actor's raw float32 actions and of the actions
`ExpertActor.act` returns (float64, rounded to a 2^-20 grid) on the same random observations:
the first may change between settings, the second must not.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys

CHILD = """
import hashlib, sys, numpy as np, torch
torch.set_num_threads(1)
import maskdp_zoo
expert = maskdp_zoo.from_pretrained(sys.argv[1])
x = (np.random.default_rng(0).normal(size=(int(sys.argv[2]), expert.obs_dim)) * 3).astype(np.float32)
raw = np.concatenate([expert.actor(torch.from_numpy(row[None])).numpy() for row in x])
grid = np.stack([expert.act(row) for row in x])
print(hashlib.sha256(raw.tobytes()).hexdigest()[:16], hashlib.sha256(grid.tobytes()).hexdigest()[:16])
"""


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--expert", default="td3-walker-walk")
    p.add_argument("--n", type=int, default=4096)
    args = p.parse_args()
    rows = {}
    for setting in ("default", "COMPATIBLE", "SSE4_2", "AVX", "AVX2"):
        env = {k: v for k, v in os.environ.items() if k != "MKL_CBWR"}
        if setting != "default":
            env["MKL_CBWR"] = setting
        out = subprocess.run(
            [sys.executable, "-c", CHILD, args.expert, str(args.n)], env=env, capture_output=True, text=True, check=True
        ).stdout.split()
        rows[setting] = out
        print(f"MKL_CBWR={setting:<10} float32 actions {out[0]}  act() actions {out[1]}")
    raw = {r[0] for r in rows.values()}
    grid = {r[1] for r in rows.values()}
    print(
        f"float32 actions: {len(raw)} distinct; act() actions: {len(grid)} distinct "
        f"({'CPU-independent' if len(grid) == 1 else 'NOT CPU-independent'})"
    )


if __name__ == "__main__":
    main()
