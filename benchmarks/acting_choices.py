"""How much each acting field moves goal reaching, on the bundled zoo, with no retraining.

    python benchmarks/acting_choices.py [--domain walker cheetah quadruped] [--seeds 0 1 2] [--limit 20] [--start 0]

Acting fields (`goal_slack`, `query_window`, `long_queries`, `multigoal_slack`, `goal_history`) change how a
trained policy lays out its query or which goal it chases; `from_pretrained(name, **fields)`
sets them at load time. This script evaluates the bundled models of each domain on its suites
(the benchmark's protocol and budget) under the settings "Acting choices" in docs/experiments.md
compares, and prints one markdown table per suite kind: the mean min-L2 distance per task
(mean over the suite seeds; lower is better) and, per row, the ratio to the same model with the
zoo's own acting fields (the bundled config) measured in this run. `--start 20` evaluates
entries 20 .. 39 instead: a slice the zoo's acting fields were not chosen on (held out).

Each cell is also printed by `maskdp-zoo eval --model <model>-<domain> --task <task> --kind
<kind> --seeds ... --limit ... --start ... --set '<fields>'`.
"""

from __future__ import annotations

import argparse
import json
import logging
import warnings

import torch

from maskdp_envs.tasks import TASKS
from maskdp_zoo import evaluate, from_pretrained

ZOO = {}  # the bundled config's own acting fields
SETTINGS = {
    "goal": [
        ("maskdp", {"goal_slack": 0, "query_window": "plan", "goal_history": 0}),  # the official query
        ("maskdp", {"query_window": "plan"}),
        ("maskdp", {"goal_history": 0}),
        ("maskdp", {"goal_history": 8}),
        ("maskdp", {"goal_slack": 0}),
        ("maskdp", ZOO),
    ],
    "multigoal": [
        ("maskdp", {"long_queries": "interpolate"}),
        ("maskdp", {"multigoal_slack": 0}),
        ("maskdp", {"goal_history": 0}),
        ("maskdp", ZOO),
        ("goal-mlp", {"multigoal_slack": 0}),
        ("goal-mlp", ZOO),
        ("goal-gpt", {"multigoal_slack": 0}),
        ("goal-gpt", ZOO),
    ],
}


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--domain", nargs="+", default=list(TASKS), choices=list(TASKS))
    p.add_argument("--kind", nargs="+", default=["goal", "multigoal"], choices=list(SETTINGS))
    p.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2])
    p.add_argument("--limit", type=int, default=20)
    p.add_argument("--start", type=int, default=0, help="first suite entry (20: the held-out slice)")
    args = p.parse_args()
    torch.set_num_threads(1)
    warnings.filterwarnings("ignore")
    logging.getLogger("absl").setLevel(logging.ERROR)  # dm-control's deprecation notes, once per env
    for kind in args.kind:
        tasks = [f"{d}-{t}" for d in args.domain for t in TASKS[d]]
        print(
            f"\n{kind} reaching, suite seeds {args.seeds}, entries {args.start} to {args.start + args.limit - 1}: "
            "mean min-L2 distance "
            "(ratio to the same model with the zoo's acting fields)\n"
        )
        print("| model | `--set` | " + " | ".join(tasks) + " |")
        print("|---|---|" + "---|" * len(tasks))
        zoo = {}
        rows = []
        for model, fields in SETTINGS[kind]:
            cells = {}
            for domain in args.domain:
                policy = from_pretrained(f"{model}-{domain}", **fields)
                for t in TASKS[domain]:
                    r = evaluate(
                        policy,
                        f"{domain}-{t}",
                        kind,
                        seeds=args.seeds,
                        limit=args.limit,
                        progress=False,
                        start=args.start,
                    )
                    cells[f"{domain}-{t}"] = float(r["summary"]["distance"]["mean"])
            if fields is ZOO:
                zoo[model] = cells
            rows.append((model, fields, cells))
        for model, fields, cells in rows:
            label = "(the zoo's)" if fields is ZOO else f"`{json.dumps(fields)}`"
            print(
                f"| {model} | {label} | "
                + " | ".join(f"{cells[t]:.2f} ({cells[t] / zoo[model][t]:.2f})" for t in tasks)
                + " |"
            )


if __name__ == "__main__":
    main()
