"""One results table per domain, from the benchmark's JSON outputs (the README's results).

    python benchmarks/summary_table.py [--results results/limit100] [--before DIR]

Reads `<results>/<domain>-reaching/benchmark.json` and `<results>/<domain>-prompting/benchmark.json`
(written by `maskdp-zoo benchmark ... --out results/limit100/<domain>-<reaching|prompting>`) and
prints, per domain, single-goal and multi-goal reaching (mean min-L2 distance, lower is better)
and prompting at 60 steps (return as a fraction of the expert's, higher is better), mean ± std
over the suite seeds. The best learned method of each row is in bold. With `--before DIR` (the
same layout), each cell also shows the value in DIR and the table adds nothing else.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

METHODS = ("MaskDP (closed)", "MaskDP (open)", "Goal-MLP", "Goal-GPT", "GPT", "random")
ROWS = (
    ("goal", None, "single goal", "distance", min),
    ("multigoal", None, "multi-goal", "distance", min),
    ("prompt", 60, "prompt, 60 steps", "ratio", max),
)


def load(results: Path, domain: str) -> list[dict]:
    rows = []
    for part in ("reaching", "prompting"):
        path = results / f"{domain}-{part}" / "benchmark.json"
        if path.exists():
            rows += json.loads(path.read_text())
    return rows


def cell(rows: list[dict], task: str, kind: str, horizon, method: str, metric: str):
    for r in rows:
        if (r["task"], r["kind"], r.get("horizon"), r["method"]) == (task, kind, horizon, method):
            s = r["summary"][metric]
            return s["mean"], s["std"], len(r["seeds"])
    return None


def table(domain: str, rows: list[dict], before: list[dict] | None) -> str:
    tasks = list(dict.fromkeys(r["task"] for r in rows))
    methods = [m for m in METHODS if any(r["method"] == m for r in rows)]
    out = [f"| {domain} | " + " | ".join(methods) + " |", "|---|" + "---|" * len(methods)]
    for task in tasks:
        for kind, horizon, label, metric, best in ROWS:
            cells = {m: cell(rows, task, kind, horizon, m, metric) for m in methods}
            if not any(cells.values()):
                continue
            learned = [c[0] for m, c in cells.items() if c and m != "random"]
            top = best(learned) if learned else None
            texts = []
            for m in methods:
                c = cells[m]
                if c is None:
                    texts.append("")
                    continue
                text = f"{c[0]:.2f} ± {c[1]:.2f}" if c[2] > 1 else f"{c[0]:.2f}"
                if m != "random" and c[0] == top:
                    text = f"**{text}**"
                old = cell(before, task, kind, horizon, m, metric) if before is not None else None
                if old is not None:
                    text += f" (was {old[0]:.2f})"
                texts.append(text)
            out.append(f"| {task} {label} | " + " | ".join(texts) + " |")
    return "\n".join(out)


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--results", default="results/limit100")
    p.add_argument("--before", default=None, help="an older results directory of the same layout, to compare with")
    p.add_argument("--domains", nargs="+", default=["walker", "cheetah", "quadruped"])
    args = p.parse_args()
    for domain in args.domains:
        rows = load(Path(args.results), domain)
        if not rows:
            print(f"{domain}: no results under {args.results}\n")
            continue
        before = load(Path(args.before), domain) if args.before else None
        print(table(domain, rows, before) + "\n")


if __name__ == "__main__":
    main()
