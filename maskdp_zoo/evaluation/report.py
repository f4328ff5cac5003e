"""Write evaluation results as JSON and markdown tables (mean ± std over suite seeds)."""
from __future__ import annotations

import json
import os
from pathlib import Path

from maskdp_zoo.fileio import atomic_write_text


def fmt(summary: dict, key: str, index: int | None = None, digits: int = 2) -> str:
    m, s = summary[key]["mean"], summary[key]["std"]
    if index is not None:
        m, s = m[index], s[index]
    return f"{m:.{digits}f} ± {s:.{digits}f}"


def markdown(results: list[dict]) -> str:
    """One table per kind; rows are (task, method)."""
    lines = []
    for kind in ("goal", "multigoal", "prompt"):
        rows = [r for r in results if r["kind"] == kind]
        if not rows:
            continue
        seeds = sorted({tuple(r["seeds"]) for r in rows})
        if kind == "goal":
            lines += ["### Single-goal reaching: min L2 distance to the goal (lower is better)", "",
                      "| task | method | distance |", "|---|---|---|"]
            lines += [f"| {r['task']} | {r['method']} | {fmt(r['summary'], 'distance')} |" for r in rows]
        elif kind == "multigoal":
            lines += ["### Multi-goal reaching: min L2 distance per goal (lower is better)", "",
                      "| task | method | goal 1 | goal 2 | goal 3 | goal 4 | goal 5 | mean |", "|---|---|---|---|---|---|---|---|"]
            lines += [f"| {r['task']} | {r['method']} | " + " | ".join(fmt(r["summary"], "per_goal", i) for i in range(5))
                      + f" | {fmt(r['summary'], 'distance')} |" for r in rows]
        else:
            lines += ["### Skill prompting: return over the horizon, as a fraction of the expert's (higher is better)", "",
                      "| task | method | horizon | return | expert | ratio |", "|---|---|---|---|---|---|"]
            for r in rows:
                ratio = fmt(r["summary"], "ratio") if "ratio" in r["summary"] else "n/a"
                ref = fmt(r["summary"], "reference_return", digits=1) if "reference_return" in r["summary"] else "n/a"
                lines.append(f"| {r['task']} | {r['method']} | {r['horizon']} | {fmt(r['summary'], 'return', digits=1)} "
                             f"| {ref} | {ratio} |")
        lines += ["", f"Mean ± std over suite seeds {', '.join(map(str, seeds[0]))}"
                      + (f"; first {rows[0]['limit']} entries per suite" if rows[0].get("limit") else "") + ".", ""]
    return "\n".join(lines)


def write(results: list[dict], out_dir: str | os.PathLike, stem: str = "results") -> tuple[Path, Path]:
    out_dir = Path(out_dir)
    js, md = out_dir / f"{stem}.json", out_dir / f"{stem}.md"
    atomic_write_text(js, json.dumps(results, indent=2) + "\n")
    atomic_write_text(md, markdown(results))
    return js, md
