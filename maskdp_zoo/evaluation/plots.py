"""Bar charts in the style of the paper's figures: one group of bars per task, one bar per method,
error bars = std over suite seeds."""

from __future__ import annotations

from pathlib import Path

import numpy as np


def bar_chart(
    results: list[dict], kind: str, path: str | Path, metric: str, ylabel: str, title: str, horizon: int | None = None
) -> Path | None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = [r for r in results if r["kind"] == kind and (horizon is None or r.get("horizon") == horizon)]
    if not rows:
        return None
    tasks = list(dict.fromkeys(r["task"] for r in rows))
    methods = list(dict.fromkeys(r["method"] for r in rows))
    width = 0.8 / len(methods)
    fig, ax = plt.subplots(figsize=(max(6, 1.3 * len(tasks) + 2), 4.0), dpi=110)
    for j, m in enumerate(methods):
        means, stds = [], []
        for t in tasks:
            r = next((r for r in rows if r["task"] == t and r["method"] == m), None)
            s = r["summary"].get(metric) if r else None
            means.append(np.nan if s is None else s["mean"])
            stds.append(0 if s is None else s["std"])
        ax.bar(
            np.arange(len(tasks)) + (j - (len(methods) - 1) / 2) * width, means, width, yerr=stds, capsize=2, label=m
        )
    ax.set_xticks(np.arange(len(tasks)), [t.replace("-", "\n", 1) for t in tasks], fontsize=8)
    ax.set_ylabel(ylabel)
    ax.set_title(title, fontsize=10)
    # The legend sits in its own row under the axes, so it never covers a bar.
    ax.legend(fontsize=7, ncol=min(len(methods), 6), loc="upper center", bbox_to_anchor=(0.5, -0.22), frameon=False)
    ax.grid(axis="y", alpha=0.3)
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path)
    plt.close(fig)
    return path


def all_charts(results: list[dict], out_dir: str | Path) -> list[Path]:
    out_dir = Path(out_dir)
    made = [
        bar_chart(
            results,
            "goal",
            out_dir / "single_goal.png",
            "distance",
            "L2 distance (lower is better)",
            "Single-goal reaching",
        ),
        bar_chart(
            results,
            "multigoal",
            out_dir / "multi_goal.png",
            "distance",
            "mean L2 distance over 5 goals",
            "Multi-goal reaching",
        ),
    ]
    for h in sorted({r["horizon"] for r in results if r["kind"] == "prompt"}):
        made.append(
            bar_chart(
                results,
                "prompt",
                out_dir / f"prompt_{h}.png",
                "ratio",
                "return / expert return (higher is better)",
                f"Skill prompting, {h} steps",
                horizon=h,
            )
        )
    return [p for p in made if p is not None]
