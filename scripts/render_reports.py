"""Re-render the markdown of stored results after the report code changed, without rolling
anything out again: each `results/<run>/benchmark.md` from its `benchmark.json`, and each
bundled model card's "## Results" section from its `results.json`.

    python scripts/render_reports.py                      # results/limit100/* and every card
    python scripts/render_reports.py --results results/limit100/walker-reaching --no-cards
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from maskdp_zoo.evaluation.report import write
from maskdp_zoo.hub import bundled_dir, bundled_names
from maskdp_zoo.zoo.cards import render_card


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--results", nargs="*", default=sorted(str(d) for d in Path("results/limit100").iterdir()))
    p.add_argument("--no-cards", action="store_true", help="leave the model cards alone")
    args = p.parse_args()
    for folder in map(Path, args.results):
        rows = json.loads((folder / "benchmark.json").read_text())
        write(rows, folder, stem="benchmark")
        print(f"rendered {folder / 'benchmark.md'}")
    if not args.no_cards:
        for name in bundled_names():
            if (bundled_dir() / name / "results.json").exists():
                print(f"rendered {render_card(bundled_dir() / name)}")


if __name__ == "__main__":
    main()
