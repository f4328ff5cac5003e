"""The examples run as a user runs them, and print what the README says they print."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def run_example(*args: str) -> str:
    out = subprocess.run([sys.executable, *args], cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr[-2000:]
    return out.stdout


def test_quickstart_prints_the_readmes_numbers():
    printed = run_example("examples/quickstart.py")
    readme = (ROOT / "README.md").read_text()
    stated = re.search(r"min distance\s+([\d.]+) for the single episode, (\[[^\]]+\]) for the vector envs", readme)
    assert stated, "the README no longer states the quickstart's numbers"
    assert f"min distance to the goal {stated.group(1)} " in printed
    assert f"min distances {stated.group(2)}" in printed
    compared = re.search(r"and ([\d.]+)\s+for MaskDP against ([\d.]+) for Goal-MLP", readme)
    assert compared, "the README no longer states the quickstart's comparison"
    assert f"maskdp-walker: mean min distance {compared.group(1)} " in printed
    assert f"goal-mlp-walker: mean min distance {compared.group(2)} " in printed


def test_the_offline_rl_example_evaluates_the_bundled_actors_in_sb3():
    printed = run_example("examples/offline_rl.py", "--task", "stand", "--episodes", "1", "--sb3-episodes", "1")
    for method in ("maskdp", "gpt", "scratch"):
        assert re.search(rf"1\. {method}-td3-walker-stand: [\d.]+ ± 0\.0 over 1 episodes", printed), printed
        assert f"2. {method}-td3-walker-stand in SB3's evaluate_policy" in printed


def test_compare_bc_prints_the_readmes_comparison():
    printed = run_example("examples/compare_bc.py")
    assert "maskdp-walker is tied with (the intervals overlap) my BC" in printed
    row = re.search(r"\| walker-walk \| \*\*([\d.]+ \[[\d.]+, [\d.]+\])\*\* \| ([\d.]+ \[[\d.]+, [\d.]+\]) \|", printed)
    assert row, printed
    readme = (ROOT / "README.md").read_text()
    assert f"MaskDP {row.group(1)} against {row.group(2)} for a BC MLP" in " ".join(readme.split())


def test_the_rebuild_tables_in_the_docs_are_what_summary_table_prints():
    printed = run_example(
        "benchmarks/summary_table.py", "--before", "docs/data/first-suites", "--cells", "mean", "--domains", "walker",
        "cheetah", "quadruped",
    )  # fmt: skip
    doc = (ROOT / "docs" / "reproducibility.md").read_text()
    rows = [line for line in doc.splitlines() if "(was " in line]
    assert len(rows) == 21
    printed_rows = {"|".join(line.split("|")[:8]) for line in printed.splitlines()}  # less the calls column
    for row in rows:
        assert "|".join(row.split("|")[:8]) in printed_rows, row
