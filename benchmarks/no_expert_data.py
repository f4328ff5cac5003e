"""Pretraining without expert data (the paper's appendix "mixed-v2"), on walker.

    python benchmarks/no_expert_data.py                 # train what is missing, score, report (resumable)
    python benchmarks/no_expert_data.py --report-only

1. The data. For each task, the sources of `mixed` and `mixed-v2` with their episodes' mean
   return (read from the episode files) against the expert's. `mixed-v2` keeps only the
   expert's training snapshots that returned under half the expert's return, plus a uniform
   random policy (`maskdp_zoo.data.recipes.without_expert_data`); the script says whether
   each dataset holds an expert-level source (mean return >= half the expert's).
2. MaskDP pretrained on `mixed-v2` with the size study's recipe (the zoo's small preset,
   20k steps, batch 64, Adam lr 1e-3, seed 0), as `maskdp-zoo train-zoo --domain walker
   --model maskdp --data mixed-v2 --steps 20000`, into ~/.cache/maskdp-zoo/scaling/.
3. Zero-shot scores on the near-expert single- and multi-goal suites (suite seed 0, the first
   100 entries of each task; mean min-L2 distance over the three tasks, lower is better) of:
   that model; `maskdp-mixed-small-walker` (mixed, the same recipe); `maskdp-walker` (the
   zoo's model, near-expert data at its 80k-step budget); and a uniform random policy.
   Rows are appended to results/scaling/<domain>/no_expert.csv, so an interrupted run resumes.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import torch

from maskdp_envs.tasks import TASKS, task_spec
from maskdp_zoo.fileio import append_csv, read_csv

COLUMNS = ["arm", "task", "kind", "distance", "entries"]
EXPERT_LEVEL = 0.5  # of the expert's return, as mixed-v2's cut


def source_returns(domain: str, task: str, recipe: str, root=None) -> list[dict] | None:
    """Each source of a mixed dataset with its episodes' mean return (episode e comes from
    source e mod n, as the recipe builds it); None while the dataset is not built."""
    from maskdp_zoo.data.episodes import episode_paths, read_episode, read_metadata
    from maskdp_zoo.data.recipes import dataset_dir

    d = dataset_dir(domain, task, recipe, root)
    if not (d / "metadata.json").exists():
        return None
    meta = read_metadata(d)
    if "sources" not in meta:  # still being collected
        return None
    sources = meta["sources"]
    returns: dict[int, list[float]] = {i: [] for i in range(len(sources))}
    for path in episode_paths(d):
        index = int(path.name.split("_")[1])
        returns[index % len(sources)].append(float(read_episode(path)["reward"].sum()))
    expert = meta["expert"]["return"]
    return [
        {
            "source": s["policy"],
            "episodes": len(returns[i]),
            "mean_return": float(np.mean(returns[i])),
            "expert_return": expert,
            "expert_level": float(np.mean(returns[i])) >= EXPERT_LEVEL * expert,
        }
        for i, s in enumerate(sources)
    ]


def arms(domain: str) -> dict[str, object]:
    """arm name -> a directory or bundled name to load (None: the random policy)."""
    cache = Path.home() / ".cache" / "maskdp-zoo" / "scaling"
    return {
        "maskdp mixed-v2 (20k)": cache / f"maskdp-mixed-v2-small-{domain}",
        "maskdp mixed (20k)": f"maskdp-mixed-small-{domain}",
        "maskdp near-expert (zoo, 80k)": f"maskdp-{domain}",
        "random": None,
    }


def pretrain(domain: str, steps: int) -> None:
    from maskdp_zoo.zoo.train import train_zoo_model

    out = Path.home() / ".cache" / "maskdp-zoo" / "scaling"
    train_zoo_model(
        "maskdp",
        domain,
        steps,
        64,
        1e-3,
        seed=0,
        scale="zoo",
        run_root=f"runs/scaling/{domain}/pretrain",
        export_root=str(out / f"maskdp-mixed-v2-small-{domain}"),
        data="mixed-v2",
    )


def score(domain: str, limit: int, path: Path) -> None:
    from maskdp_zoo import evaluate, from_pretrained
    from maskdp_zoo.evaluation import RandomPolicy
    from maskdp_zoo.zoo.scaling import distance_cells

    done = {(r["arm"], r["task"], r["kind"]) for r in read_csv(path)}
    for arm, source in arms(domain).items():
        policy = None
        for kind in ("goal", "multigoal"):
            if source is None:  # random starts afresh for each kind, as in `benchmark`
                policy = RandomPolicy(task_spec(domain, TASKS[domain][0]).action_dim, seed=0)
            for task in TASKS[domain]:
                name = f"{domain}-{task}"
                if (arm, name, kind) in done:
                    continue
                policy = policy or from_pretrained(source)
                out = evaluate(policy, name, kind, seeds=(0,), limit=limit, progress=False)
                row = {"arm": arm, "task": name, "kind": kind, **distance_cells(out)}
                append_csv(path, row, COLUMNS)
                print(row, flush=True)


def report(domain: str, path: Path) -> None:
    cut = f"{EXPERT_LEVEL:.0%}"
    print(f"## {domain}: the data (mean episode return per source; expert-level: >= {cut} of the expert's)\n")
    print("| task | dataset | source | episodes | mean return | expert | expert-level |")
    print("|---|---|---|---|---|---|---|")
    for task in TASKS[domain]:
        for recipe in ("mixed", "mixed-v2"):
            rows = source_returns(domain, task, recipe)
            if rows is None:
                print(f"| {domain}-{task} | {recipe} | (not built) | | | | |")
                continue
            for r in rows:
                level = "yes" if r["expert_level"] else "no"
                print(
                    f"| {domain}-{task} | {recipe} | {r['source']} | {r['episodes']} | {r['mean_return']:.1f} "
                    f"| {r['expert_return']:.1f} | {level} |"
                )
    rows = read_csv(path)
    n = len(TASKS[domain])
    print("\n## zero-shot mean min-L2 distance over the tasks (suite seed 0, first entries of each task)\n")
    print("| arm | single goal | multi-goal |")
    print("|---|---|---|")
    for arm in arms(domain):
        cells = []
        for kind in ("goal", "multigoal"):
            v = [float(r["distance"]) for r in rows if r["arm"] == arm and r["kind"] == kind]
            cells.append(f"{np.mean(v):.2f}" if len(v) == n else "not measured")
        print(f"| {arm} | {cells[0]} | {cells[1]} |")
    tasks = [f"{domain}-{t}" for t in TASKS[domain]]
    print("\n## the same per task\n")
    print("| arm | kind | " + " | ".join(tasks) + " |")
    print("|---|---|" + "---|" * len(tasks))
    for arm in arms(domain):
        for kind in ("goal", "multigoal"):
            by_task = {r["task"]: float(r["distance"]) for r in rows if r["arm"] == arm and r["kind"] == kind}
            print(
                f"| {arm} | {kind} | " + " | ".join(f"{by_task[t]:.2f}" if t in by_task else "" for t in tasks) + " |"
            )


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--domain", default="walker", choices=list(TASKS))
    p.add_argument("--steps", type=int, default=20_000, help="MaskDP's pretraining steps on mixed-v2")
    p.add_argument("--limit", type=int, default=100, help="suite entries per task")
    p.add_argument("--results-root", default="results/scaling")
    p.add_argument("--report-only", action="store_true")
    p.add_argument("--threads", type=int, default=1)
    args = p.parse_args()
    torch.set_num_threads(args.threads)
    path = Path(args.results_root) / args.domain / "no_expert.csv"
    if not args.report_only:
        path.parent.mkdir(parents=True, exist_ok=True)
        pretrain(args.domain, args.steps)
        score(args.domain, args.limit, path)
    report(args.domain, path)


if __name__ == "__main__":
    main()
