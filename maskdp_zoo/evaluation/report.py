"""Write evaluation results as JSON and markdown tables.

Each cell is the IQM over every (suite seed, entry) score with its 95% stratified-bootstrap
interval, rliable's recommendation (`maskdp_zoo.evaluation.stats`); results without
intervals (older files) show mean ± std over suite seeds. The interval table adds the mean
with its interval and, given at least 2 suite seeds, mean ± std over seeds; the calls say
whether MaskDP's interval lies entirely on one side of each baseline's."""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np

from maskdp_zoo.fileio import atomic_write_text


def fmt(summary: dict, key: str, index: int | None = None, digits: int = 2) -> str:
    m, s = summary[key]["mean"], summary[key]["std"]
    if index is not None:
        m, s = m[index], s[index]
    return f"{m:.{digits}f} ± {s:.{digits}f}"


def cell(result: dict, key: str, digits: int = 2) -> str:
    """The table's cell: IQM [95% interval] when the result holds intervals, else mean ± std."""
    iv = result.get("intervals")
    if iv is None:
        return fmt(result["summary"], key, digits=digits)
    lo, hi = iv["iqm"]["ci95"]
    return f"{iv['iqm']['value']:.{digits}f} [{lo:.{digits}f}, {hi:.{digits}f}]"


def _center(result: dict, key: str) -> float:
    iv = result.get("intervals")
    return iv["iqm"]["value"] if iv is not None else result["summary"][key]["mean"]


def call(a: dict, b: dict, lower_is_better: bool) -> str:
    """ "better" / "worse" when a's IQM interval lies entirely on one side of b's, else "overlap"."""
    for r in (a, b):
        if not r.get("intervals"):
            raise ValueError(
                f"{r.get('method', 'a result')} on {r.get('task')} {r.get('kind')} has no intervals to compare "
                "(a prompt horizon without expert references, or an older results file)"
            )
    (alo, ahi), (blo, bhi) = a["intervals"]["iqm"]["ci95"], b["intervals"]["iqm"]["ci95"]
    if ahi < blo:
        return "better" if lower_is_better else "worse"
    if alo > bhi:
        return "worse" if lower_is_better else "better"
    return "overlap"


KINDS = {  # kind: (table key, lower is better, title)
    "goal": ("distance", True, "single-goal min L2 distance"),
    "multigoal": ("distance", True, "multi-goal mean min L2 distance"),
    "prompt": ("ratio", False, "prompting return / expert return"),
}


def interval_table(results: list[dict]) -> str:
    """Per (kind, task, method): IQM and mean with 95% intervals over all (seed, entry) scores,
    and mean ± std over suite seeds when there are at least 2."""
    rows = [r for r in results if r.get("intervals") and r["kind"] in KINDS]
    if not rows:
        return ""
    several = all(len(r["seeds"]) >= 2 for r in rows)
    head = "| kind | task | method | IQM [95% CI] | mean [95% CI] |" + (" mean ± std over seeds |" if several else "")
    lines = ["#### Intervals", "", head, "|---|---|---|---|---|" + ("---|" if several else "")]
    for r in rows:
        key = KINDS[r["kind"]][0]
        iv = r["intervals"]
        task = r["task"] + (f", {r['horizon']} steps" if r["kind"] == "prompt" else "")
        mean = f"{iv['mean']['value']:.2f} [{iv['mean']['ci95'][0]:.2f}, {iv['mean']['ci95'][1]:.2f}]"
        extra = f" {fmt(r['summary'], key)} |" if several else ""
        lines.append(f"| {r['kind']} | {task} | {r['method']} | {cell(r, key)} | {mean} |{extra}")
    counts = sorted({r["intervals"]["scores"] for r in rows})  # rows may differ (undefined prompt ratios)
    count = str(counts[0]) if len(counts) == 1 else f"{counts[0]}-{counts[-1]}"
    lines += [
        "",
        f"{count} scores per row (suite seeds x entries); "
        f"{rows[0]['intervals']['bootstrap']['reps']} bootstrap resamples, seed "
        f"{rows[0]['intervals']['bootstrap']['seed']}, stratified by suite seed.",
        "",
    ]
    return "\n".join(lines)


def _said(verdict: str, method: str) -> str:
    return f"{verdict} than {method}" if verdict != "overlap" else f"overlaps {method}"


def _where(r: dict) -> str:
    return r["task"] + (f", {r['horizon']} steps" if r["kind"] == "prompt" else "")


def calls_against(results: list[dict], row: dict) -> dict[str, str]:
    """`row`'s call ("better", "worse", "overlap") against every other learned method measured
    on the same kind, task and horizon in `results`."""
    if not row.get("intervals") or row["kind"] not in KINDS:
        return {}
    lower = KINDS[row["kind"]][1]
    where = (row["kind"], row["task"], row.get("horizon"))
    return {
        r["method"]: call(row, r, lower)
        for r in results
        if (r["kind"], r["task"], r.get("horizon")) == where
        and r["method"] not in (row["method"], "random")
        and r.get("intervals")
    }


def calls(results: list[dict], ours: str = "MaskDP (closed)") -> str:
    """Win/loss of `ours` against every other learned method, task by task, by IQM interval.
    Rows that carry their own "calls" (a model card's rows, measured against the other methods
    of their run) are listed with those instead."""
    lines = []
    for kind, (_, _, title) in KINDS.items():
        for r in results:
            if r["kind"] != kind:
                continue
            verdicts = r.get("calls") or (calls_against(results, r) if r["method"] == ours else {})
            if verdicts:
                said = "; ".join(_said(v, m) for m, v in verdicts.items())
                lines.append(f"- {title}, {_where(r)}: {r['method']} {said}.")
    if not lines:
        return ""
    return "\n".join(
        ["#### Calls (95% IQM intervals: better / worse only where they do not overlap)", ""] + lines + [""]
    )


def _methods(rows: list[dict]) -> list[str]:
    return list(dict.fromkeys(r["method"] for r in rows))


def _wide(rows: list[dict], key: str, lower_is_better: bool, group=lambda r: (r["task"],)) -> list[str]:
    """Rows grouped by `group` (task, or task and horizon), one column per method; the best
    learned method of each row (random excluded) in bold."""
    methods = _methods(rows)
    cells: dict[tuple, dict[str, dict]] = {}
    for r in rows:
        if key in r["summary"]:
            cells.setdefault(group(r), {})[r["method"]] = r
    out = []
    for g, by_method in cells.items():
        means = {m: _center(v, key) for m, v in by_method.items() if m != "random"}
        best = (min if lower_is_better else max)(means, key=means.get) if means else None
        row = []
        for m in methods:
            if m not in by_method:
                row.append("–")
                continue
            text = cell(by_method[m], key, digits=3 if key == "ratio" else 2)  # ratios near 1 need 3 digits
            row.append(f"**{text}**" if m == best and len(means) > 1 else text)
        out.append("| " + " | ".join(map(str, g)) + " | " + " | ".join(row) + " |")
    return out


def comparison(results: list[dict]) -> str:
    """The paper's layout: one row per task (and horizon), one column per method."""
    lines = []
    for kind, key, lower, title, group, head in (
        (
            "goal",
            "distance",
            True,
            "Single-goal reaching: min L2 distance to the goal (lower is better)",
            lambda r: (r["task"],),
            ["task"],
        ),
        (
            "multigoal",
            "distance",
            True,
            "Multi-goal reaching: mean over the 5 goals of the min L2 distance (lower is better)",
            lambda r: (r["task"],),
            ["task"],
        ),
        (
            "prompt",
            "ratio",
            False,
            "Skill prompting: return as a fraction of the expert's over the same steps (higher is better)",
            lambda r: (r["task"], r["horizon"]),
            ["task", "steps"],
        ),
    ):
        rows = [r for r in results if r["kind"] == kind]
        body = _wide(rows, key, lower, group) if rows else []
        if not body:  # nothing of this kind, or nothing with this score
            continue
        methods = _methods(rows)
        lines += [
            f"#### {title}",
            "",
            "| " + " | ".join(head + methods) + " |",
            "|" + "---|" * (len(head) + len(methods)),
        ]
        lines += body + [""]
    if lines:
        seeds = sorted({tuple(r["seeds"]) for r in results})[0]
        shown = [r for r in results if r["kind"] in KINDS and KINDS[r["kind"]][0] in r["summary"]]
        with_intervals = [bool(r.get("intervals")) for r in shown]
        what = (
            "IQM [95% stratified-bootstrap interval] over every (suite seed, entry) score"
            if all(with_intervals)
            else "Mean ± std over suite seeds"
            if not any(with_intervals)
            else "IQM [95% stratified-bootstrap interval] over every (suite seed, entry) score where a cell "
            "shows an interval, else mean ± std over suite seeds"
        )
        left = len(results) - len(shown)
        note = (
            f" {left} result(s) without this score are not in the tables (prompting at a horizon with no "
            "expert reference has no ratio)."
            if left
            else ""
        )
        lines += [
            f"{what}; suite seeds {', '.join(map(str, seeds))}"
            + entries_evaluated(results)
            + "; the best learned method of each row is in bold."
            + note,
            "",
        ]
    return "\n".join(lines)


def _span(row: dict) -> str:
    """The entries of each suite `row` evaluated: 'first 10 entries per suite', 'entries
    299-299 (1 per suite)' (a slice cut at the suite's end), or '' for whole suites."""
    start = int(row.get("start") or 0)
    counts = [s["episodes"] for s in row.get("per_seed", {}).values() if "episodes" in s]
    n = min(counts) if counts else row.get("limit")
    if not (start or row.get("limit")) or not n:
        return ""
    return f"entries {start}-{start + n - 1} ({n} per suite)" if start else f"first {n} entries per suite"


def entries_evaluated(rows: list[dict]) -> str:
    """The tables' footnote on what `rows` evaluated ('; first 10 entries per suite'; per kind
    where kinds differ), and '; suites from DIR' for suites that are not the bundled ones."""
    said = list(dict.fromkeys((r["kind"], span) for r in rows if (span := _span(r))))
    one = len({span for _, span in said}) == 1
    parts = dict.fromkeys(span if one else f"{kind}: {span}" for kind, span in said)
    dirs = dict.fromkeys(str(r["suite_dir"]) for r in rows if r.get("suite_dir"))
    return "".join(f"; {p}" for p in parts) + (f"; suites from {', '.join(dirs)}" if dirs else "")


SINGLE_GOAL_SHARE = (5, 7)  # the zoo's single-goal target, set on its 7 DMC tasks: ahead on at least 5 of them


def targets(results: list[dict]) -> str:
    """The zoo's targets, checked on these results; an empty string when the
    results lack the methods a target compares."""
    lines = []
    by = {(r["kind"], r["task"], r["method"], r.get("horizon")): r["summary"] for r in results}
    tasks = lambda kind: list(dict.fromkeys(r["task"] for r in results if r["kind"] == kind))  # noqa: E731
    for kind, unit in (("multigoal", "domains"), ("goal", "tasks")):
        groups: dict[str, list] = {}  # task (single goal) or domain (multi goal: mean over its tasks)
        for t in tasks(kind):
            m = by.get((kind, t, "MaskDP (closed)", None))
            base = [by.get((kind, t, b, None)) for b in ("Goal-MLP", "Goal-GPT")]
            if m is None or None in base:
                continue
            key = t.split("-")[0] if kind == "multigoal" else t
            groups.setdefault(key, []).append([m["distance"]["mean"]] + [b["distance"]["mean"] for b in base])
        means = {g: [float(np.mean([v[i] for v in vals])) for i in range(3)] for g, vals in groups.items()}
        wins = [g for g, (m, mlp, gpt) in means.items() if m < min(mlp, gpt)]
        if means:
            wanted, of = SINGLE_GOAL_SHARE
            need = (
                "every domain"
                if kind == "multigoal"
                else f"at least {-(-wanted * len(means) // of)} of {len(means)} tasks, {wanted}/{of} of them"
            )
            lines.append(
                f"- {'multi' if kind == 'multigoal' else 'single'}-goal: MaskDP (closed)'s mean over suite seeds "
                f"is below both Goal-MLP's and Goal-GPT's in {len(wins)} of {len(means)} {unit}"
                f"{': ' + ', '.join(wins) if wins else ''} (target: {need})."
            )
        if kind == "multigoal":  # what the domain check compared
            lines += [
                f"  - {g}, mean over its tasks: MaskDP (closed) {m:.3f}, Goal-MLP {mlp:.3f}, Goal-GPT {gpt:.3f}"
                for g, (m, mlp, gpt) in means.items()
            ]
    prompt = [
        (t, by[("prompt", t, "MaskDP (closed)", 60)]["ratio"]["mean"])
        for t in tasks("prompt")
        if ("prompt", t, "MaskDP (closed)", 60) in by and "ratio" in by[("prompt", t, "MaskDP (closed)", 60)]
    ]
    if prompt:
        ok = [t for t, v in prompt if v >= 0.9]
        lines.append(
            f"- skill prompting: MaskDP (closed) reaches 90% of the expert's 60-step return on {len(ok)} of "
            f"{len(prompt)} tasks (target: all)."
        )
    return "\n".join(["#### Targets", ""] + lines + [""]) if lines else ""


def markdown(results: list[dict], ours: str = "MaskDP (closed)") -> str:
    """The comparison tables, the calls of `ours` against the other methods, the target check,
    then one detailed table per kind (rows are (task, method); multi-goal per goal index).
    Each result needs a "method": the name of its column (`evaluate` leaves it to you)."""
    check_methods(results)
    lines = [comparison(results), calls(results, ours), targets(results), interval_table(results), "### Details", ""]
    for kind in ("goal", "multigoal", "prompt"):
        rows = [r for r in results if r["kind"] == kind]
        if not rows:
            continue
        seeds = sorted({tuple(r["seeds"]) for r in rows})
        if kind == "goal":
            lines += [
                "#### Single-goal reaching: min L2 distance to the goal (lower is better)",
                "",
                "| task | method | distance |",
                "|---|---|---|",
            ]
            lines += [f"| {r['task']} | {r['method']} | {fmt(r['summary'], 'distance')} |" for r in rows]
        elif kind == "multigoal":
            lines += [
                "#### Multi-goal reaching: min L2 distance per goal (lower is better)",
                "",
                "| task | method | goal 1 | goal 2 | goal 3 | goal 4 | goal 5 | mean |",
                "|---|---|---|---|---|---|---|---|",
            ]
            lines += [
                f"| {r['task']} | {r['method']} | "
                + " | ".join(fmt(r["summary"], "per_goal", i) for i in range(5))
                + f" | {fmt(r['summary'], 'distance')} |"
                for r in rows
            ]
        else:
            lines += [
                "#### Skill prompting: return over the horizon, as a fraction of the expert's (higher is better)",
                "",
                "| task | method | horizon | return | expert | ratio |",
                "|---|---|---|---|---|---|",
            ]
            for r in rows:
                ratio = fmt(r["summary"], "ratio") if "ratio" in r["summary"] else "n/a"
                ref = fmt(r["summary"], "reference_return", digits=1) if "reference_return" in r["summary"] else "n/a"
                lines.append(
                    f"| {r['task']} | {r['method']} | {r['horizon']} | {fmt(r['summary'], 'return', digits=1)} "
                    f"| {ref} | {ratio} |"
                )
        lines += [
            "",
            f"Mean ± std over suite seeds {', '.join(map(str, seeds[0]))}" + entries_evaluated(rows) + ".",
            "",
        ]
    return "\n".join(lines)


def check_methods(results: list[dict]) -> None:
    """Refuse results that do not say which method they are (the tables' columns)."""
    unnamed = [i for i, r in enumerate(results) if not isinstance(r.get("method"), str) or not r.get("method")]
    if unnamed:
        raise ValueError(
            f"result(s) {unnamed} have no 'method' name, which the tables use as the column; "
            'set one on each, e.g. result["method"] = "my BC"'
        )


def write(
    results: list[dict], out_dir: str | os.PathLike, stem: str = "results", ours: str = "MaskDP (closed)"
) -> tuple[Path, Path]:
    """`<stem>.json` (the results as given) and `<stem>.md` (`markdown`) in `out_dir`."""
    check_methods(results)
    out_dir = Path(out_dir)
    js, md = out_dir / f"{stem}.json", out_dir / f"{stem}.md"
    atomic_write_text(js, json.dumps(results, indent=2) + "\n")
    atomic_write_text(md, markdown(results, ours))
    return js, md
