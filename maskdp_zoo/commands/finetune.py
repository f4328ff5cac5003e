"""Offline RL: finetune a pretrained MaskDP (or GPT, scratch, an MLP agent) on exploratory data.

Trains one method on one task's `exploratory` dataset with offline TD3 (causal attention,
actor and twin-critic heads; see maskdp_zoo.zoo.finetune), evaluates every --eval-every steps
on --episodes episodes of the task env, and prints the learning curve. Resumable: rerun the
same command. Examples:

  maskdp-zoo collect --task walker --dataset exploratory          # the data, once
  maskdp-zoo finetune --task walker-walk --method maskdp --seed 0
  maskdp-zoo finetune --task walker-run --method mlp-td3 --steps 20000 --export runs/offline/export/mlp-run
"""

from __future__ import annotations

import json

from maskdp_zoo.commands.common import check_writable_dirs, nonnegative_int, parse_tasks, positive_int


def add_arguments(p):
    from maskdp_zoo.zoo.finetune import METHODS, FinetuneRecipe

    d = FinetuneRecipe()
    p.add_argument("--task", type=parse_tasks, required=True, help="one <domain>-<task>, e.g. walker-walk")
    p.add_argument("--method", required=True, choices=list(METHODS))
    p.add_argument("--seed", type=nonnegative_int, default=0)
    p.add_argument("--steps", type=positive_int, default=d.steps, help=f"gradient steps (default {d.steps})")
    p.add_argument("--batch-size", type=positive_int, default=d.batch_size, help=f"(default {d.batch_size})")
    p.add_argument("--eval-every", type=positive_int, default=d.eval_every, help=f"(default {d.eval_every})")
    p.add_argument("--episodes", type=positive_int, default=d.episodes, help=f"per evaluation (default {d.episodes})")
    p.add_argument(
        "--context", type=positive_int, default=d.context, help=f"transformer window in steps (default {d.context})"
    )
    p.add_argument("--run-root", default="runs/offline", help="training state (removable once the run is finished)")
    p.add_argument("--results-root", default="results/offline", help="the run's returns.csv and log.csv")
    p.add_argument("--data-root", default=None, help="dataset root (default: $MASKDP_ZOO_DATA or ~/.cache/...)")
    p.add_argument("--export", default=None, help="also save the final policy (fp16) to this directory")
    p.add_argument("--no-progress", action="store_true")


def run(args) -> int:
    from maskdp_zoo.zoo.finetune import FinetuneRecipe, finetune

    if len(args.task) != 1:
        raise SystemExit("--task takes one <domain>-<task>, e.g. walker-walk")
    ((domain, task),) = args.task
    recipe = FinetuneRecipe(args.steps, args.batch_size, args.eval_every, args.episodes, args.context)
    if args.eval_every > args.steps:
        raise SystemExit(f"--eval-every {args.eval_every} exceeds --steps {args.steps}")
    check_writable_dirs(("--run-root", args.run_root), ("--results-root", args.results_root), ("--export", args.export))
    out = finetune(
        args.method,
        domain,
        task,
        args.seed,
        recipe,
        run_root=args.run_root,
        results_root=args.results_root,
        data_root=args.data_root,
        progress=not args.no_progress,
    )
    for step, mean, std in out["curve"]:
        print(
            json.dumps(
                {
                    "task": f"{domain}-{task}",
                    "method": args.method,
                    "seed": args.seed,
                    "step": step,
                    "return_mean": mean,
                    "return_std": std,
                }
            )
        )
    if args.export:
        from maskdp_zoo.zoo.finetune import export_actor

        export_actor(out, args.export, " ".join(["maskdp-zoo", *args._argv]))
    return 0
