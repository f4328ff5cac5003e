"""Charts of benchmark results.

- `bar_chart`: the paper's style, one group of bars per task, one bar per method, error bars
  = std over suite seeds;
- `interval_chart`: each method's IQM with its 95% stratified-bootstrap interval, per task
  (rliable's interval estimates);
- `profile_chart`: performance profiles, per task, the fraction of all (seed, entry) scores
  better than each threshold (at most τ for distances, at least τ for return ratios).
"""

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


def _figure(n_panels: int):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, n_panels, figsize=(3.6 * n_panels, 3.2), dpi=110, squeeze=False)
    return plt, fig, axes[0]


def _save(plt, fig, axes, path) -> Path:
    handles, labels = axes[0].get_legend_handles_labels()
    if labels:  # the legend in its own row under the panels, never over the data
        fig.legend(handles, labels, loc="lower center", ncol=min(len(labels), 6), fontsize=7, frameon=False)
    fig.tight_layout(rect=(0, 0.1 if labels else 0, 1, 1))
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path)
    plt.close(fig)
    return path


def _rows(results, kind, horizon, need):
    rows = [
        r for r in results if r["kind"] == kind and r.get(need) and (horizon is None or r.get("horizon") == horizon)
    ]
    return rows, list(dict.fromkeys(r["task"] for r in rows)), list(dict.fromkeys(r["method"] for r in rows))


def interval_chart(results: list[dict], kind: str, path, xlabel: str, horizon: int | None = None) -> Path | None:
    rows, tasks, methods = _rows(results, kind, horizon, "intervals")
    if not rows:
        return None
    plt, fig, axes = _figure(len(tasks))
    for ax, t in zip(axes, tasks):
        for j, m in enumerate(methods):
            r = next((r for r in rows if r["task"] == t and r["method"] == m), None)
            if r is None:
                continue
            v, (lo, hi) = r["intervals"]["iqm"]["value"], r["intervals"]["iqm"]["ci95"]
            ax.errorbar(v, j, xerr=[[v - lo], [hi - v]], fmt="o", capsize=3, color=f"C{j}", label=m)
        ax.set_yticks(range(len(methods)), methods, fontsize=7)
        ax.invert_yaxis()
        ax.set_title(t, fontsize=9)
        ax.set_xlabel(xlabel, fontsize=8)
        ax.grid(axis="x", alpha=0.3)
    return _save(plt, fig, [axes[0]], path)


def profile_chart(results: list[dict], kind: str, path, xlabel: str, lower_is_better: bool, horizon=None):
    rows, tasks, methods = _rows(results, kind, horizon, "entry_scores")
    if not rows:
        return None
    plt, fig, axes = _figure(len(tasks))
    for ax, t in zip(axes, tasks):
        task_rows = [r for r in rows if r["task"] == t]
        pooled = {
            r["method"]: np.concatenate([np.asarray(v, float) for v in r["entry_scores"].values()]) for r in task_rows
        }
        everything = np.concatenate(list(pooled.values()))
        taus = np.linspace(everything.min(), everything.max(), 200)
        for j, m in enumerate(methods):
            if m not in pooled:
                continue
            x = pooled[m]
            frac = [(x <= tau).mean() if lower_is_better else (x >= tau).mean() for tau in taus]
            ax.plot(taus, frac, color=f"C{j}", label=m)
        ax.set_title(t, fontsize=9)
        ax.set_xlabel(xlabel, fontsize=8)
        ax.set_ylabel(f"fraction of scores {'≤' if lower_is_better else '≥'} τ", fontsize=8)
        ax.grid(alpha=0.3)
    return _save(plt, fig, [axes[0]], path)


def all_charts(results: list[dict], out_dir: str | Path) -> list[Path]:
    """Bar, interval and performance-profile charts for every kind present."""
    out_dir = Path(out_dir)
    extra = []
    for kind, stem, label, lower in (
        ("goal", "single_goal", "min L2 distance τ", True),
        ("multigoal", "multi_goal", "mean min L2 distance τ", True),
    ):
        extra.append(interval_chart(results, kind, out_dir / f"{stem}_intervals.png", "IQM distance (95% CI)"))
        extra.append(profile_chart(results, kind, out_dir / f"{stem}_profile.png", label, lower))
    for h in _scored_horizons(results):
        extra.append(
            interval_chart(results, "prompt", out_dir / f"prompt_{h}_intervals.png", "IQM return ratio", horizon=h)
        )
        extra.append(
            profile_chart(results, "prompt", out_dir / f"prompt_{h}_profile.png", "return ratio τ", False, horizon=h)
        )
    return _bars(results, out_dir) + [p for p in extra if p is not None]


def _scored_horizons(results: list[dict]) -> list[int]:
    """The prompt horizons with a return ratio to chart (none without expert references)."""
    return sorted({r["horizon"] for r in results if r["kind"] == "prompt" and "ratio" in r["summary"]})


def _bars(results: list[dict], out_dir: Path) -> list[Path]:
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
    for h in _scored_horizons(results):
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
