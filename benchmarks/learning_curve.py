"""Goal-reaching distance along training: is a model still improving where the zoo stops?

    python benchmarks/learning_curve.py --domain cheetah --models maskdp goal-gpt goal-mlp
        [--run-root runs/zoo] [--kind goal] [--seeds 0] [--limit 20]

Reads the policies that `fit` kept along each run (`maskdp-zoo train-zoo ... --snapshot-at
5000,10000,15000`, or `SNAPSHOT_AT=5000,10000,15000 bash scripts/train_zoo.sh`) from
<run-root>/<model>-<domain>/snapshots/ (the last step's included), and evaluates each on the
domain's bundled suites by the benchmark's protocol. MaskDP snapshots act with the zoo preset's
acting fields (e.g. goal_slack), so every step is scored the way the bundled model is.

Prints, per model and step, the mean min-L2 distance over the domain's tasks (lower is better)
and, per step where all models have a policy, the ratio MaskDP / best baseline.
"""

from __future__ import annotations

import argparse
import dataclasses
import re
import warnings
from pathlib import Path

import numpy as np
import torch

from maskdp_envs.tasks import TASKS
from maskdp_zoo import evaluate, from_pretrained
from maskdp_zoo.models.configs import preset


def checkpoints_along(run_dir: Path) -> dict[int, Path]:
    """{step: policy dir} of a run's snapshots (`fit` also keeps one at the run's last step)."""
    return {
        int(m.group(1)): d
        for d in sorted((run_dir / "snapshots").glob("step-*"))
        if (m := re.fullmatch(r"step-(\d+)", d.name))
    }


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--domain", required=True, choices=list(TASKS))
    p.add_argument("--models", nargs="+", default=["maskdp", "goal-gpt", "goal-mlp"])
    p.add_argument("--run-root", default="runs/zoo")
    p.add_argument("--kind", default="goal", choices=["goal", "multigoal"])
    p.add_argument("--seeds", nargs="+", type=int, default=[0])
    p.add_argument("--limit", type=int, default=20)
    args = p.parse_args()
    torch.set_num_threads(1)
    warnings.filterwarnings("ignore")
    acting = dataclasses.asdict(preset("maskdp", "zoo").acting)
    tasks = [f"{args.domain}-{t}" for t in TASKS[args.domain]]
    table: dict[str, dict[int, float]] = {}
    for model in args.models:
        runs = checkpoints_along(Path(args.run_root) / f"{model}-{args.domain}")
        if not runs:
            print(f"{model}-{args.domain}: no snapshots or final policy under {args.run_root}; skipped")
            continue
        for step, path in runs.items():
            policy = from_pretrained(path, **(acting if model == "maskdp" else {}))
            per_task = [
                evaluate(policy, t, args.kind, seeds=args.seeds, limit=args.limit, progress=False)["summary"][
                    "distance"
                ]["mean"]
                for t in tasks
            ]
            table.setdefault(model, {})[step] = float(np.mean(per_task))
            print(
                f"{model}-{args.domain} step {step}: "
                + ", ".join(f"{t} {d:.2f}" for t, d in zip(tasks, per_task))
                + f"; mean {np.mean(per_task):.2f}",
                flush=True,
            )
    steps = sorted({s for v in table.values() for s in v})
    print(
        f"\n{args.kind} reaching, mean min-L2 distance over {', '.join(tasks)} (suite seeds {args.seeds}, "
        f"first {args.limit} entries; lower is better)\n"
    )
    print("| step | " + " | ".join(table) + " | MaskDP / best baseline |")
    print("|---" * (len(table) + 2) + "|")
    for s in steps:
        cells = [f"{table[m][s]:.2f}" if s in table[m] else "" for m in table]
        base = [table[m][s] for m in table if m != "maskdp" and s in table[m]]
        ratio = f"{table['maskdp'][s] / min(base):.2f}" if "maskdp" in table and s in table["maskdp"] and base else ""
        print(f"| {s} | " + " | ".join(cells) + f" | {ratio} |")


if __name__ == "__main__":
    main()
