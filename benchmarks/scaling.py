"""Model size: MaskDP and Goal-GPT, small (3 attention layers) and large (5), pretrained on a
domain's mixed data at one shared budget, finetuned on its near-expert data, scored zero-shot
and along finetuning on the bundled goal and multigoal suites (`maskdp_zoo.zoo.scaling`).

    maskdp-zoo collect --task walker --dataset mixed        # and --dataset near-expert, once
    python benchmarks/scaling.py --domain walker             # train what is missing, score, report
    python benchmarks/scaling.py --arms maskdp:zoo maskdp:large &      # both cores: two processes
    python benchmarks/scaling.py --arms goal-gpt:zoo goal-gpt:large
    python benchmarks/scaling.py --report-only               # the table, the curves and the claims so far

Every stage resumes where it stopped. MaskDP's two pretrained models land in checkpoints/
(`maskdp-mixed-small-<domain>`, `maskdp-mixed-large-<domain>`), Goal-GPT's in the cache. Prints
per kind and arm the mean min-L2 distance over the domain's tasks at each finetuning step
(lower is better), then the paper's claims as met / not met, and draws the curves to --out.
"""

from __future__ import annotations

import argparse
import warnings
from pathlib import Path

import torch

from maskdp_envs.tasks import TASKS
from maskdp_zoo.zoo.scaling import ARMS, ScalingRecipe, run, summarise

LABELS = {"zoo": "small", "large": "large"}


def arm(value: str) -> tuple[str, str]:
    model, _, scale = value.partition(":")
    if (model, scale) not in ARMS:
        raise argparse.ArgumentTypeError(f"expected one of {[f'{m}:{s}' for m, s in ARMS]}; got {value!r}")
    return model, scale


def curves_png(summary: dict, path: Path, domain: str) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    kinds = list(summary["table"])
    fig, axes = plt.subplots(1, len(kinds), figsize=(4.2 * len(kinds), 3.4), dpi=110, squeeze=False)
    for ax, kind in zip(axes[0], kinds):
        for j, ((model, scale), curve) in enumerate(sorted(summary["table"][kind].items())):
            steps = sorted(curve)
            ax.plot(steps, [curve[s] for s in steps], "o-" if scale == "large" else "s--", color=f"C{j}")
            ax.lines[-1].set_label(f"{model} {LABELS[scale]}")
        ax.set_title(f"{domain} {kind} reaching", fontsize=9)
        ax.set_xlabel("finetuning steps on near-expert data")
        ax.set_ylabel("min L2 distance (mean over tasks)")
        ax.grid(alpha=0.3)
    axes[0][0].legend(fontsize=7)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path)
    plt.close(fig)
    return path


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    d = ScalingRecipe()
    p.add_argument("--domain", default=d.domain, choices=list(TASKS))
    p.add_argument("--arms", nargs="+", type=arm, default=list(ARMS), help="model:scale, e.g. maskdp:large")
    p.add_argument("--pretrain-steps", type=int, default=d.pretrain_steps)
    p.add_argument("--finetune-steps", type=int, default=d.finetune_steps)
    p.add_argument("--snapshot-at", type=int, nargs="*", default=list(d.snapshot_at))
    p.add_argument("--finetune-lr", type=float, default=d.finetune_lr)
    p.add_argument("--limit", type=int, default=d.limit, help="suite entries per task and seed")
    p.add_argument("--suite-seeds", type=int, nargs="+", default=list(d.suite_seeds))
    p.add_argument("--results-root", default=d.results_root)
    p.add_argument("--report-only", action="store_true")
    p.add_argument("--out", default=None, help="curves PNG (default: <results-root>/<domain>/curves.png)")
    p.add_argument("--threads", type=int, default=1)
    args = p.parse_args()
    torch.set_num_threads(args.threads)
    warnings.filterwarnings("ignore", message=".*settotalmass.*")
    recipe = ScalingRecipe(
        domain=args.domain,
        pretrain_steps=args.pretrain_steps,
        finetune_steps=args.finetune_steps,
        snapshot_at=tuple(args.snapshot_at),
        finetune_lr=args.finetune_lr,
        limit=args.limit,
        suite_seeds=tuple(args.suite_seeds),
        results_root=args.results_root,
    )
    summary = summarise(recipe) if args.report_only else run(recipe, arms=args.arms)
    print(
        f"{args.domain}: pretrained {recipe.pretrain_steps:,} steps on mixed data, finetuned on near-expert; "
        f"mean min-L2 distance over {len(TASKS[args.domain])} tasks, suite seeds {list(recipe.suite_seeds)}, "
        f"first {recipe.limit} entries (lower is better)\n"
    )
    for kind, arms in summary["table"].items():
        steps = sorted({s for curve in arms.values() for s in curve})
        print(f"| {kind} | " + " | ".join(f"step {s:,}" for s in steps) + " |")
        print("|---" * (len(steps) + 1) + "|")
        for (model, scale), curve in sorted(arms.items()):
            cells = [f"{curve[s]:.2f}" if s in curve else "" for s in steps]
            print(f"| {model} {LABELS[scale]} | " + " | ".join(cells) + " |")
        print()
    for name, ok in summary["claims"].items():
        print(f"- {name}: {'not measured' if ok is None else 'met' if ok else 'NOT met'}")
    if any(summary["table"].values()):
        out = Path(args.out) if args.out else recipe.results() / "curves.png"
        print(f"\ncurves: {curves_png(summary, out, args.domain)}")


if __name__ == "__main__":
    main()
