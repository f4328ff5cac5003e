"""One results table per domain, from the benchmark's JSON outputs (the README's results).

    python benchmarks/summary_table.py [--results results/limit100] [--before DIR] [--cells iqm|mean]

Reads `<results>/<domain>-reaching/benchmark.json` and `<results>/<domain>-prompting/benchmark.json`
(written by `maskdp-zoo benchmark ... --out results/limit100/<domain>-<reaching|prompting>`) and
prints, per domain, single-goal and multi-goal reaching (min-L2 distance, lower is better)
and prompting at 60 steps (return as a fraction of the expert's, higher is better). Each cell
is the IQM over every (suite seed, entry) score with its 95% stratified-bootstrap interval
(`maskdp_zoo.evaluation.report.cell`; prompting to 3 decimals, its intervals being narrow);
the best learned method of each row by IQM is in bold. An arm (Jaco) adds, under each reaching
row, the mean min distance of its pinch site to the goal's, in metres. The last column is closed-loop
MaskDP's call against each other learned method: better or worse only where the two
intervals do not overlap (`report.call`). With `--before DIR` (the same layout), each cell
also shows the IQM in DIR (its mean over suite seeds where DIR's results hold no intervals).
`--cells mean` shows mean ± std over suite seeds instead, the best by mean in bold, the
format of results written before the intervals.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from maskdp_zoo.evaluation import report

OURS = "MaskDP (closed)"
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


def result(rows: list[dict], task: str, kind: str, horizon, method: str) -> dict | None:
    for r in rows:
        if (r["task"], r["kind"], r.get("horizon"), r["method"]) == (task, kind, horizon, method):
            return r
    return None


SHORT = {"better": "better than", "worse": "worse than"}


def verdict(ours: dict | None, others: dict[str, dict], lower: bool) -> str:
    if ours is None or not ours.get("intervals"):
        return ""
    parts = []
    for m, r in others.items():
        if r.get("intervals"):
            c = report.call(ours, r, lower)
            parts.append(f"{SHORT[c]} {m}" if c in SHORT else f"overlaps {m}")
    return "; ".join(parts)


def table(domain: str, rows: list[dict], before: list[dict] | None, cells_as: str = "iqm") -> str:
    tasks = list(dict.fromkeys(r["task"] for r in rows))
    methods = [m for m in METHODS if any(r["method"] == m for r in rows)]
    out = [f"| {domain} | " + " | ".join(methods) + " | closed-loop MaskDP |", "|---|" + "---|" * (len(methods) + 1)]
    for task in tasks:
        for kind, horizon, label, metric, best in ROWS:
            cells = {m: result(rows, task, kind, horizon, m) for m in methods}
            if not any(cells.values()):
                continue
            center = report._center if cells_as == "iqm" else lambda c, k: c["summary"][k]["mean"]
            learned = {m: center(c, metric) for m, c in cells.items() if c and m != "random"}
            top = best(learned.values()) if learned else None
            texts = []
            for m in methods:
                c = cells[m]
                if c is None:
                    texts.append("")
                    continue
                if cells_as == "iqm":
                    text = report.cell(c, metric, digits=3 if metric == "ratio" else 2)
                else:
                    text = report.fmt(c["summary"], metric)
                if m in learned and learned[m] == top:
                    text = f"**{text}**"
                old = result(before, task, kind, horizon, m) if before is not None else None
                if old is not None:
                    text += f" (was {report._center(old, metric):.2f})"
                texts.append(text)
            others = {m: c for m, c in cells.items() if c and m not in ("random", OURS, "MaskDP (open)")}
            texts.append(verdict(cells.get(OURS), others, best is min))
            out.append(f"| {task} {label} | " + " | ".join(texts) + " |")
            if any(c and "pinch_distance" in c["summary"] for c in cells.values()):
                out.append(pinch_row(task, label, cells, methods))
    return "\n".join(out)


def pinch_row(task: str, label: str, cells: dict, methods: list[str]) -> str:
    """An arm's extra row: where the hand got, the pinch site's min distance to the goal's in
    metres, mean over suite seeds (the mean over entries within each); best learned in bold."""
    means = {
        m: c["summary"]["pinch_distance"]["mean"] for m, c in cells.items() if c and "pinch_distance" in c["summary"]
    }
    learned = [v for m, v in means.items() if m != "random"]
    texts = []
    for m in methods:
        if m not in means:
            texts.append("")
            continue
        text = f"{means[m]:.3f}"
        texts.append(f"**{text}**" if m != "random" and means[m] == min(learned) else text)
    return f"| {task} {label}, pinch site (m, mean) | " + " | ".join(texts) + " |  |"


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--results", default="results/limit100")
    p.add_argument("--before", default=None, help="an older results directory of the same layout, to compare with")
    p.add_argument("--domains", nargs="+", default=["walker", "cheetah", "quadruped", "jaco"])
    p.add_argument("--cells", choices=["iqm", "mean"], default="iqm", help="IQM [95%% interval] or mean ± std")
    args = p.parse_args()
    for domain in args.domains:
        rows = load(Path(args.results), domain)
        if not rows:
            print(f"{domain}: no results under {args.results}\n")
            continue
        before = load(Path(args.before), domain) if args.before else None
        print(table(domain, rows, before, args.cells) + "\n")


if __name__ == "__main__":
    main()
