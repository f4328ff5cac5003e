"""The mask-ratio ablation (the paper's Sec. 4.4) on walker: MaskDP pretrained with one fixed mask
ratio, 0.15, 0.5 or 0.95, against the zoo's mixed ratios, zero-shot.

    python benchmarks/mask_ratio_ablation.py --ratios 0.15 &    # one process per ratio: both cores
    python benchmarks/mask_ratio_ablation.py --ratios 0.5       # train what is missing, then score (resumable)
    python benchmarks/mask_ratio_ablation.py --report-only

- **Arms.** Each fixed ratio trains with the zoo's recipe for the domain (walker: 80k steps,
  batch 64, Adam lr 1e-3, seed 0, the zoo preset, the near-expert data of every task), with
  only `mask_ratios` changed; that is `maskdp-zoo train-zoo --domain walker --model maskdp
  --set '{"mask_ratios": [r]}'`, with its run under runs/ablation/ and its export under
  ~/.cache/maskdp-zoo/ablation/. Snapshots at `--snapshot-at` steps are scored too.
  The mixed arm is the bundled `maskdp-walker`, trained by that recipe with the zoo's ratios.
- **Scores.** On the bundled suites, suite seed 0, the first `--limit` entries of each task:
  single- and multi-goal reaching (mean min-L2 distance over the tasks, lower is better) and
  prompting at 60 steps (mean return over the expert's, higher is better), closed loop.
  Rows go to results/ablation/<domain>/mask_ratio.csv, so an interrupted run resumes; the
  final step's per-entry scores go to mask_ratio_entries.csv beside it, and the report
  compares each fixed arm with mixed entry by entry on the same suite entries (mean
  difference with a bootstrap interval, tasks as strata).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import torch

from maskdp_envs.tasks import TASKS
from maskdp_zoo.fileio import append_csv, read_csv
from maskdp_zoo.models.configs import MASK_RATIOS, TrainConfig

COLUMNS = ["arm", "step", "task", "kind", "value", "entries"]
ENTRY_COLUMNS = ["arm", "step", "task", "kind", "value", "scores"]
KINDS = ("goal", "multigoal", "prompt")
CACHE = Path.home() / ".cache" / "maskdp-zoo" / "ablation"


def arm_name(ratio: float | None) -> str:
    return "mixed (zoo)" if ratio is None else f"fixed {ratio:g}"


def train(domain: str, ratio: float, steps: int, snapshot_at: tuple[int, ...]) -> dict[int, Path]:
    """Pretrain the fixed-ratio arm (or find it trained); returns {step: policy dir}. Each
    (ratio, steps) has its own run and export directory, so no budget overwrites another's."""
    from maskdp_zoo.zoo.train import train_zoo_model, zoo_name

    recipe = TrainConfig.zoo(domain)
    where = f"ratio-{ratio:g}-steps-{steps}"
    run_root = Path("runs/ablation") / where
    out = train_zoo_model(
        "maskdp",
        domain,
        steps,
        recipe.batch_size,
        recipe.lr,
        seed=recipe.seed,
        run_root=str(run_root),
        export_root=str(CACHE / where / zoo_name("maskdp", domain)),
        snapshot_at=tuple(s for s in snapshot_at if s < steps),
        mask_ratios=(ratio,),
    )
    snaps = run_root / zoo_name("maskdp", domain) / "snapshots"
    return {**{int(d.name.split("-")[1]): d for d in sorted(snaps.glob("step-*"))}, steps: out}


def score(arm: str, along: dict[int, object], domain: str, limit: int, path: Path, paired_step: int) -> None:
    """Score each (step, kind, task) not in `path` yet; at `paired_step` also keep every
    entry's score (in the `entries_path` file), for the paired comparison. A point scored
    before without its entries is scored again, and must give the same mean."""
    from maskdp_zoo import evaluate, from_pretrained

    means = {(r["arm"], int(r["step"]), r["task"], r["kind"]): float(r["value"]) for r in read_csv(path)}
    with_entries = {(r["arm"], int(r["step"]), r["task"], r["kind"]) for r in read_csv(entries_path(path))}
    for step, source in sorted(along.items()):
        policy = None
        for kind in KINDS:
            for task in TASKS[domain]:
                key = (arm, step, f"{domain}-{task}", kind)
                if key in means and (step != paired_step or key in with_entries):
                    continue
                policy = policy or from_pretrained(source)
                out = evaluate(policy, key[2], kind, seeds=(0,), limit=limit, progress=False)
                value = round(float(out["summary"]["ratio" if kind == "prompt" else "distance"]["mean"]), 5)
                entries = sum(s["episodes"] for s in out["per_seed"].values())
                row = {"arm": arm, "step": step, "task": key[2], "kind": kind, "value": value}
                if key not in means:
                    append_csv(path, {**row, "entries": entries}, COLUMNS)
                elif abs(means[key] - value) > 1e-5:
                    raise RuntimeError(f"{key} scored {value} now, {means[key]} before: not deterministic")
                if step == paired_step:
                    scores = " ".join(f"{x:.5f}" for x in out["entry_scores"]["0"])
                    append_csv(entries_path(path), {**row, "scores": scores}, ENTRY_COLUMNS)
                print(row, flush=True)


def entries_path(path: Path) -> Path:
    return path.with_name(path.stem + "_entries.csv")


def paired(domain: str, path: Path, step: int) -> None:
    """Each fixed arm against mixed at `step`, entry by entry on the same suite entries: the
    mean difference (fixed - mixed) with a 95% bootstrap interval, entries resampled within
    each task, and the share of entries where the fixed arm does better."""
    from maskdp_zoo.evaluation.stats import bootstrap_ci

    rows = [r for r in read_csv(entries_path(path)) if int(r["step"]) == step]
    scores = {(r["arm"], r["task"], r["kind"]): np.array(r["scores"].split(), dtype=float) for r in rows}
    base = arm_name(None)
    arms = sorted({a for a, _, _ in scores if a != base})
    if not arms:
        return
    print(f"\n## fixed - mixed at step {step:,}, entry by entry (suite seed 0; tasks as strata)\n")
    print("| arm | kind | mean difference [95% interval] | entries where fixed is better |")
    print("|---|---|---|---|")
    tasks = [f"{domain}-{t}" for t in TASKS[domain]]
    for arm in arms:
        for kind in KINDS:
            if not all((a, t, kind) in scores for a in (arm, base) for t in tasks):
                continue
            diffs = [scores[arm, t, kind] - scores[base, t, kind] for t in tasks]
            lo, hi = bootstrap_ci(diffs, np.mean)
            sign = 1.0 if kind == "prompt" else -1.0  # distances: lower is better
            better = float(np.mean(np.concatenate([sign * d > 0 for d in diffs])))
            print(f"| {arm} | {kind} | {np.mean(np.concatenate(diffs)):+.3f} [{lo:+.3f}, {hi:+.3f}] | {better:.2f} |")


def report(domain: str, path: Path) -> None:
    rows = read_csv(path)
    n = len(TASKS[domain])
    print(f"## {domain}: zero-shot, mean over the tasks (suite seed 0); mixed = the zoo's {list(MASK_RATIOS)}\n")
    print("| arm | step | single goal (distance) | multi-goal (distance) | prompt, 60 steps (return ratio) |")
    print("|---|---|---|---|---|")
    arms = sorted({(r["arm"], int(r["step"])) for r in rows}, key=lambda a: (a[0] != "mixed (zoo)", a[0], a[1]))
    for arm, step in arms:
        cells = []
        for kind in KINDS:
            v = [float(r["value"]) for r in rows if (r["arm"], int(r["step"]), r["kind"]) == (arm, step, kind)]
            cells.append(f"{np.mean(v):.3f}" if len(v) == n else "not measured")
        print(f"| {arm} | {step:,} | " + " | ".join(cells) + " |")
    tasks = [f"{domain}-{t}" for t in TASKS[domain]]
    print("\n## the same per task\n")
    print("| arm | step | kind | " + " | ".join(tasks) + " |")
    print("|---|---|---|" + "---|" * len(tasks))
    for arm, step in arms:
        for kind in KINDS:
            value = {
                r["task"]: float(r["value"]) for r in rows if (r["arm"], int(r["step"]), r["kind"]) == (arm, step, kind)
            }
            digits = 3 if kind == "prompt" else 2
            cells = [f"{value[t]:.{digits}f}" if t in value else "" for t in tasks]
            print(f"| {arm} | {step:,} | {kind} | " + " | ".join(cells) + " |")


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--domain", default="walker", choices=list(TASKS))
    p.add_argument("--ratios", type=float, nargs="*", default=[0.15, 0.5, 0.95], help="fixed ratios to train")
    p.add_argument("--steps", type=int, default=None, help="pretraining steps (default: the zoo's budget)")
    p.add_argument("--snapshot-at", type=int, nargs="*", default=[20_000, 40_000])
    p.add_argument("--limit", type=int, default=100, help="suite entries per task")
    p.add_argument("--results-root", default="results/ablation")
    p.add_argument("--report-only", action="store_true")
    p.add_argument("--threads", type=int, default=1)
    args = p.parse_args()
    torch.set_num_threads(args.threads)
    path = Path(args.results_root) / args.domain / "mask_ratio.csv"
    zoo_steps = TrainConfig.zoo(args.domain).steps
    final = args.steps or zoo_steps
    if not args.report_only:
        path.parent.mkdir(parents=True, exist_ok=True)
        score(arm_name(None), {zoo_steps: f"maskdp-{args.domain}"}, args.domain, args.limit, path, zoo_steps)
        for ratio in args.ratios:
            along = train(args.domain, ratio, final, tuple(args.snapshot_at))
            score(arm_name(ratio), along, args.domain, args.limit, path, final)
    report(args.domain, path)
    paired(args.domain, path, final)


if __name__ == "__main__":
    main()
