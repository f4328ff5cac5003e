"""List the bundled checkpoints (name, model type, domain, task)."""

from __future__ import annotations

import json


def add_arguments(p):
    p.add_argument("--json", action="store_true", help="print JSON instead of a table")


def run(args) -> int:
    from maskdp_zoo.hub import bundled_dir, list_models

    rows = list_models()
    if args.json:
        print(json.dumps(rows, indent=2))
        return 0
    if not rows:
        print(f"no bundled checkpoints in {bundled_dir()}")
        return 0
    print(f"{'name':<32} {'type':<10} {'domain':<10} task")
    for r in rows:
        print(f"{r['name']:<32} {r['model_type']:<10} {r['domain']:<10} {r['task']}")
    return 0
