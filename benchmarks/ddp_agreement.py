"""How far 2-process DDP training drifts from 1 process on the same global batch: the measured
spread that tests/test_fit.py::test_ddp_two_processes_match_one takes its tolerance from.

    python benchmarks/ddp_agreement.py --seeds 0 1 2 3 4 [--steps 20]

For each seed: 2 random walker-walk episodes (collected with that seed) train the tiny MaskDP
for `--steps` steps at batch 16, once with `fit` in this process and once under
`torchrun --nproc_per_node=2` (8 rows per process, checkpoint and resume half-way). It prints,
per seed, the largest |DDP - single| over all weights except the attention key biases (their
true gradient is zero: softmax ignores them, so they get pure rounding noise, which Adam
scales up to steps of about lr), the same over the key biases, and the largest loss gap.
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
import torch

from maskdp_zoo.data import TrajectoryDataset, collect
from maskdp_zoo.models.configs import preset
from maskdp_zoo.models.layers import SelfAttention
from maskdp_zoo.policies import MaskDP
from maskdp_zoo.training import fit

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "train_ddp.py"


def torchrun(*args) -> None:
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    cmd = [
        sys.executable,
        "-m",
        "torch.distributed.run",
        "--standalone",
        "--nproc_per_node=2",
        str(EXAMPLE),
        "--threads",
        "1",
        "--no-progress",
        *map(str, args),
    ]
    proc = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=600)
    if proc.returncode != 0:
        raise SystemExit(proc.stdout[-3000:] + proc.stderr[-3000:])


def measure(seed: int, steps: int, root: Path) -> dict:
    data = root / f"data-{seed}"
    collect("maskdp/walker-walk-v0", "random", 2, 0.0, seed, data, progress=False)
    dataset = TrajectoryDataset.from_directories(data)
    common = [
        "--data",
        data,
        "--run-dir",
        root / f"ddp-{seed}",
        "--batch-size",
        16,
        "--lr",
        1e-3,
        "--seed",
        seed,
        "--log-every",
        5,
        "--checkpoint-every",
        5,
    ]
    torchrun(*common, "--steps", steps // 2)
    torchrun(*common, "--steps", steps)
    torch.manual_seed(seed)
    single = MaskDP(preset("maskdp", "tiny", obs_dim=24, action_dim=6, domain="walker"))
    history = fit(single, dataset, steps=steps, seed=seed, log_every=5, batch_size=16, lr=1e-3, progress=False)[
        "history"
    ]
    ddp = MaskDP.from_pretrained(root / f"ddp-{seed}" / "final")
    rest, keys = 0.0, 0.0
    for name, v in single.state_dict().items():
        gap = (ddp.state_dict()[name] - v).abs()
        mask = SelfAttention.key_bias_mask(name, v)
        rest = max(rest, float(gap[~mask].max()) if (~mask).any() else 0.0)
        keys = max(keys, float(gap[mask].max()) if mask.any() else 0.0)
    with open(root / f"ddp-{seed}" / "log.csv", newline="") as f:
        ddp_loss = [float(row["loss"]) for row in csv.DictReader(f)]
    loss_gap = float(np.max(np.abs(np.array(ddp_loss) - [r["loss"] for r in history])))
    return {"seed": seed, "max_weight_gap": rest, "max_key_bias_gap": keys, "max_loss_gap": loss_gap}


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2, 3, 4])
    p.add_argument("--steps", type=int, default=20)
    args = p.parse_args()
    torch.set_num_threads(1)
    with tempfile.TemporaryDirectory() as tmp:
        rows = [measure(s, args.steps, Path(tmp)) for s in args.seeds]
    for r in rows:
        print(json.dumps(r))
    print(
        json.dumps(
            {
                "seeds": args.seeds,
                "steps": args.steps,
                "max_weight_gap": max(r["max_weight_gap"] for r in rows),
                "max_loss_gap": max(r["max_loss_gap"] for r in rows),
            }
        )
    )


if __name__ == "__main__":
    main()
