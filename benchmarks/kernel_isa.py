"""Does a training run's loss depend on the CPU's kernels? The first gradient steps of a
recorded offline-RL run, redone in fresh processes under oneDNN's AVX2 path (the pinned one,
`maskdp_envs.kernels`) and under whatever oneDNN picks on this CPU, each set against the
loss that run recorded in `results/offline/`.

    maskdp-zoo collect --task walker --dataset exploratory     # the data, once
    python benchmarks/kernel_isa.py                            # scratch, walker-walk, seed 0
    python benchmarks/kernel_isa.py --method maskdp-mixed-decoder --steps 200

On an AVX2 CPU both paths are the same; on an AVX-512 one the unpinned loss differs in its
last bits, which 20k steps of offline TD3 turn into another return.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
from pathlib import Path

from maskdp_zoo.fileio import read_csv

RUN = """
import sys, torch
torch.set_num_threads(1)
from maskdp_envs import kernels
from maskdp_zoo.zoo.finetune import FinetuneRecipe, finetune
method, task, steps, root = sys.argv[1], sys.argv[2], int(sys.argv[3]), sys.argv[4]
finetune(method, "walker", task, 0, FinetuneRecipe(steps, 64, steps, 1, 1), root + "/runs",
         progress=False, results_root=root + "/results")
print(kernels.describe())
"""


def logged(path: Path, step: int, what: str) -> dict:
    """The loss and critic loss `path` (a run's log.csv) logged at `step`."""
    rows = read_csv(path)
    if not rows:
        raise SystemExit(f"{what}: no log at {path}")
    for row in rows:
        if int(row["step"]) == step:
            return {"loss": row["loss"], "critic_loss": row["critic_loss"]}
    raise SystemExit(f"{what}: {path} has no row for step {step} (fit logs every 100 steps)")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--method", default="scratch")
    p.add_argument("--task", default="walk")
    p.add_argument("--steps", type=int, default=100, help="gradient steps (a multiple of fit's log interval, 100)")
    p.add_argument("--results-root", default="results/offline")
    args = p.parse_args()
    recorded_log = Path(args.results_root) / f"walker-{args.task}" / args.method / "seed-0" / "log.csv"
    recorded = logged(recorded_log, args.steps, "the recorded run (see --results-root)")
    print(f"walker-{args.task}, {args.method}, seed 0, loss at step {args.steps}")
    print()
    print("| oneDNN path | loss | critic loss | the recorded run's, bit for bit |")
    print("|---|---|---|---|")
    print(f"| recorded ({recorded_log}) | {recorded['loss']} | {recorded['critic_loss']} | |")
    for isa in ("AVX2", "ALL"):
        env = {**os.environ, "ONEDNN_MAX_CPU_ISA": isa, "OMP_NUM_THREADS": "1"}
        with tempfile.TemporaryDirectory() as root:
            out = subprocess.run(
                [sys.executable, "-c", RUN, args.method, args.task, str(args.steps), root],
                env=env,
                capture_output=True,
                text=True,
            )
            if out.returncode:  # e.g. no exploratory data: say what the run said
                raise SystemExit(f"the {isa} run failed: {out.stderr.strip().splitlines()[-1]}")
            log = Path(root) / "results" / f"walker-{args.task}" / args.method / "seed-0" / "log.csv"
            got = logged(log, args.steps, f"the {isa} run")
        same = "yes" if got == recorded else "no"
        print(f"| {out.stdout.strip().splitlines()[-1]} | {got['loss']} | {got['critic_loss']} | {same} |")


if __name__ == "__main__":
    main()
