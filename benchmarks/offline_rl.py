"""Offline RL on walker's exploratory data: MaskDP-pretrained, GPT-pretrained and scratch
transformers against the MLP agents (offline TD3, TD3+BC, BC), at equal gradient steps and
batch, over seeds, with the committed expert's return and the data's own beside them.

    maskdp-zoo collect --task walker --dataset exploratory              # the data, once
    python benchmarks/offline_rl.py                                     # train what is missing, then report
    python benchmarks/offline_rl.py --shard 0/2 & python benchmarks/offline_rl.py --shard 1/2   # both cores
    python benchmarks/offline_rl.py --report-only                       # the table and curves so far

Every run is `maskdp_zoo.zoo.finetune.finetune` (resumable; see `maskdp-zoo finetune`): it trains
in runs/offline/<domain>-<task>/<method>/seed-<s>/ and writes its returns (and, finished, its
log and recipe.json) to the same path under results/offline/, which is all the report reads.
One results root holds one recipe: the default window is one step (--context 1, the official
code's); the four-step grid lives in results/offline-context4/:

    python benchmarks/offline_rl.py --report-only --context 4 --results-root results/offline-context4 \
        --methods maskdp maskdp-bidir maskdp-actor gpt scratch --out docs/offline_rl/context4

The report lists, per task and method, the return at the last step every finished seed
reached (mean ± std over seeds, and the seeds counted), and draws one learning-curve panel
per task to --out.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from maskdp_zoo.data import read_metadata
from maskdp_zoo.data.exploratory import expert_returns
from maskdp_zoo.data.recipes import dataset_dir
from maskdp_zoo.evaluation.stats import improvement_ci, interval_summary, probability_of_improvement
from maskdp_zoo.fileio import read_csv
from maskdp_zoo.zoo.data_record import read_data_record
from maskdp_zoo.zoo.finetune import METHODS, FinetuneRecipe, check_recipe, finetune, load_data, run_dir_of


def grid(tasks, methods, seeds):
    """Seed-major order, so a partial grid covers every task and method first."""
    return [(seed, task, method) for seed in seeds for task in tasks for method in methods]


def curves(results_root, domain, task, method, seeds, recipe):
    out = {}
    for seed in seeds:
        where = run_dir_of(results_root, domain, task, method, seed)
        check_recipe(where, method, recipe)  # a root measured with another window is refused, not mislabelled
        rows = read_csv(where / "returns.csv")
        if rows:
            out[seed] = {int(r["step"]): (float(r["mean_return"]), float(r["std_return"])) for r in rows}
    return out


def peaks(summary: dict) -> str:
    """Each method's best periodic evaluation: the mean over its seeds at each step every seed
    reached, and the step of the best one."""
    lines = ["| task | method | best periodic evaluation (mean over seeds) | at step |", "|---|---|---|---|"]
    for name, s in summary.items():
        for method, r in s["methods"].items():
            curves = list(r["curves"].values())
            steps = sorted(set.intersection(*(set(c) for c in curves)))
            means = {t: float(np.mean([c[t] for c in curves])) for t in steps}
            best = max(means, key=means.get)
            lines.append(f"| {name} | {method} | {means[best]:.1f} | {best:,} |")
    return "\n".join(lines)


def report(args, tasks) -> dict:
    recipe = FinetuneRecipe(args.steps, args.batch_size, args.eval_every, args.episodes, args.context)
    summary = {}
    for domain, task in tasks:
        # the data the results were measured on, as recorded beside them; else the local dataset's
        meta = read_data_record(args.results_root, domain, task) or read_metadata(
            dataset_dir(domain, task, "exploratory", args.data_root)
        )
        rows = {}
        for method in args.methods:
            c = curves(args.results_root, domain, task, method, args.seeds, recipe)
            if not c:
                continue
            step = min(max(v) for v in c.values())  # the last step every seed reached
            finals = [v[step][0] for v in c.values() if step in v]
            # the spread over seeds; with one seed, over its evaluation episodes (the table says which)
            std = float(np.std(finals)) if len(finals) > 1 else next(iter(c.values()))[step][1]
            rows[method] = {
                "step": step,
                "mean": round(float(np.mean(finals)), 1),
                "std": round(std, 1),
                "seeds": len(finals),
                "curves": {seed: {t: m for t, (m, _) in v.items()} for seed, v in c.items()},
            }
        summary[f"{domain}-{task}"] = {
            "methods": rows,
            "expert_return": meta.get("expert_return", {}).get(task) or expert_returns(domain, [task])[task],
            "data_mean_return": meta.get("mean_return", {}).get(task, {}).get("all"),
        }
    print("| task | method | gradient steps | return | ± std over | seeds |")
    print("|---|---|---|---|---|---|")
    for name, s in summary.items():
        for method, r in s["methods"].items():
            over = "seeds" if r["seeds"] > 1 else f"{args.episodes} episodes"
            print(f"| {name} | {method} | {r['step']:,} | {r['mean']:.1f} ± {r['std']:.1f} | {over} | {r['seeds']} |")
        print(f"| {name} | the data's episodes (mean) | - | {s['data_mean_return']} | - | - |")
        print(f"| {name} | TD3 expert (online) | - | {s['expert_return']} | - | - |")
    print()
    print(peaks(summary))
    print()
    print(wide(summary, args.methods))
    print()
    print(aggregate(summary, args.methods))
    print()
    print(critic_losses(args, tasks))
    return summary


def aggregate(summary: dict, methods, against=("scratch", "scratch-decoder", "gpt", "gpt-mixed")) -> str:
    """Every task at once, as rliable scores agents: each finished run's final return over the
    expert's, pooled over tasks and seeds; the IQM and mean with 95% stratified-bootstrap
    intervals (strata: the tasks), and the probability that a run of the method beats a run of
    scratch or a GPT on the same task (0.5: neither ahead). Methods missing a task are left out."""
    tasks = [s for s in summary.values() if s["methods"] and s["expert_return"]]
    finals = {}
    for m in methods:
        if tasks and all(m in s["methods"] for s in tasks):
            finals[m] = [
                np.array([c[s["methods"][m]["step"]] for c in s["methods"][m]["curves"].values()]) / s["expert_return"]
                for s in tasks
            ]
    ref = [a for a in against if a in finals]
    lines = [
        "all tasks: each run's final return over the expert's (IQM and mean over tasks x seeds, 95% "
        "stratified-bootstrap intervals; P(> m): chance a run beats one of m on the same task)",
        "",
        "| " + " | ".join(["method", "runs", "IQM", "mean"] + [f"P(> {a})" for a in ref]) + " |",
        "|---|---|---|---|" + "---|" * len(ref),
    ]
    for m, strata in finals.items():
        ivs = interval_summary(strata)
        cells = [f"{ivs[k]['value']:.3f} [{ivs[k]['ci95'][0]:.3f}, {ivs[k]['ci95'][1]:.3f}]" for k in ("iqm", "mean")]
        for a in ref:
            if a == m:
                cells.append("")
                continue
            low, high = improvement_ci(strata, finals[a])
            cells.append(f"{probability_of_improvement(strata, finals[a]):.2f} [{low:.2f}, {high:.2f}]")
        lines.append(f"| {m} | {ivs['scores']} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def critic_losses(args, tasks, last: int = 2_000) -> str:
    """The critics' TD loss over each finished run's last `last` gradient steps (from its
    log.csv), mean over seeds: how well each trunk fits its TD targets. Methods that log no
    critic loss (BC) get no column."""
    table = {}  # (task, method) -> cell
    for domain, task in tasks:
        for m in args.methods:
            per_seed = []
            for seed in args.seeds:
                rows = read_csv(run_dir_of(args.results_root, domain, task, m, seed) / "log.csv")
                end = max((int(r["step"]) for r in rows), default=0)
                vals = [float(r["critic_loss"]) for r in rows if int(r["step"]) > end - last and r.get("critic_loss")]
                if vals:
                    per_seed.append(np.mean(vals))
            if per_seed:
                table[f"{domain}-{task}", m] = f"{np.mean(per_seed):.3f} ({len(per_seed)})"
    methods = [m for m in args.methods if any(key[1] == m for key in table)]
    lines = [f"critic TD loss, last {last:,} steps (mean over seeds; seeds in brackets)", ""]
    lines += ["| task | " + " | ".join(methods) + " |", "|---|" + "---|" * len(methods)]
    for domain, task in tasks:
        cells = [table.get((f"{domain}-{task}", m), "") for m in methods]
        lines.append(f"| {domain}-{task} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def wide(summary: dict, methods) -> str:
    """The same finals, one row per task: return (seeds) per method, then the data and the expert."""
    shown = [m for m in methods if any(m in s["methods"] for s in summary.values())]
    lines = ["| task | " + " | ".join(shown) + " | data (mean) | TD3 expert |", "|---|" + "---|" * (len(shown) + 2)]
    for name, s in summary.items():
        if not s["methods"]:
            continue
        cells = []
        for m in shown:
            r = s["methods"].get(m)
            cells.append("" if r is None else f"{r['mean']:.1f} ± {r['std']:.1f} ({r['seeds']})")
        lines.append(f"| {name} | " + " | ".join(cells) + f" | {s['data_mean_return']} | {s['expert_return']} |")
    return "\n".join(lines)


def plot(summary, out: Path) -> Path:
    summary = {k: v for k, v in summary.items() if v["methods"]}  # tasks with at least one run
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(summary), figsize=(4.2 * len(summary), 3.4), squeeze=False)
    palette = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    colour = {m: palette[i % len(palette)] for i, m in enumerate(METHODS)}  # one colour per method, every panel
    for ax, (name, s) in zip(axes[0], summary.items()):
        for method, r in s["methods"].items():
            steps = sorted(set.intersection(*(set(v) for v in r["curves"].values())))
            vals = np.array([[v[t] for t in steps] for v in r["curves"].values()])
            ax.plot(steps, vals.mean(0), marker="o", ms=3, label=method, color=colour[method])
            if len(vals) > 1:
                ax.fill_between(steps, vals.min(0), vals.max(0), alpha=0.15, color=colour[method])
        if s["expert_return"] is not None:
            ax.axhline(s["expert_return"], color="k", ls="--", lw=1, label="TD3 expert")
        ax.set_title(name)
        ax.set_xlabel("gradient steps")
        ax.set_ylabel("return")
    legend = {}  # every method drawn in any panel, once
    for ax in axes[0]:
        for h, label in zip(*ax.get_legend_handles_labels()):
            legend.setdefault(label, h)
    labels, handles = list(legend), list(legend.values())
    fig.legend(handles, labels, loc="lower center", ncol=min(len(labels), 7), frameon=False)
    fig.tight_layout(rect=(0, 0.12, 1, 1))
    out.mkdir(parents=True, exist_ok=True)
    path = out / "offline_rl.png"
    fig.savefig(path, dpi=110)
    return path


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--tasks", nargs="+", default=["walker-walk", "walker-run", "walker-stand"])
    # this order splits the slow transformer runs evenly over --shard 0/2 and 1/2
    order = ["maskdp", "gpt", "mlp-td3", "mlp-bc", "scratch", "mlp-td3+bc"]
    p.add_argument("--methods", nargs="+", default=order, choices=list(METHODS))
    p.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2])
    d = FinetuneRecipe()
    p.add_argument("--steps", type=int, default=d.steps)
    p.add_argument("--batch-size", type=int, default=d.batch_size)
    p.add_argument("--eval-every", type=int, default=d.eval_every)
    p.add_argument("--episodes", type=int, default=d.episodes)
    p.add_argument("--context", type=int, default=d.context, help=f"transformer window in steps (default {d.context})")
    p.add_argument("--run-root", default="runs/offline", help="training state (removable once a run is finished)")
    p.add_argument("--results-root", default="results/offline", help="each run's returns.csv and log.csv")
    p.add_argument("--data-root", default=None)
    p.add_argument("--shard", default="0/1", help="i/n: train every n-th run of the grid, starting at i")
    p.add_argument("--report-only", action="store_true")
    p.add_argument("--out", default="docs/offline_rl")
    p.add_argument("--threads", type=int, default=1)
    args = p.parse_args()
    import torch

    torch.set_num_threads(args.threads)
    tasks = [tuple(t.split("-", 1)) for t in args.tasks]
    recipe = FinetuneRecipe(args.steps, args.batch_size, args.eval_every, args.episodes, args.context)
    if not args.report_only:
        i, n = (int(x) for x in args.shard.split("/"))
        data = {}
        for k, (seed, (domain, task), method) in enumerate(grid(tasks, args.methods, args.seeds)):
            if k % n != i:
                continue
            if (domain, task) not in data:
                data[(domain, task)] = load_data(domain, task, args.data_root)[0]
            out = finetune(
                method,
                domain,
                task,
                seed,
                recipe,
                args.run_root,
                dataset=data[(domain, task)],
                progress=False,
                results_root=args.results_root,
            )
            step, mean, std = out["curve"][-1]
            print(
                json.dumps(
                    {
                        "task": f"{domain}-{task}",
                        "method": method,
                        "seed": seed,
                        "step": step,
                        "return_mean": mean,
                        "return_std": std,
                    }
                ),
                flush=True,
            )
    summary = report(args, tasks)
    if any(s["methods"] for s in summary.values()):
        print("curves:", plot(summary, Path(args.out)))
        Path(args.out, "offline_rl.json").write_text(json.dumps(summary, indent=1) + "\n")


if __name__ == "__main__":
    main()
