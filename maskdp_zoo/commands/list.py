"""List the bundled checkpoints (name, model type, domain, task); exit code 1 when there are none or one
cannot be read (it is listed with the reason)."""

from __future__ import annotations

import json
import sys

USES_TORCH = False  # reading config.json files: the command line need not import torch


def add_arguments(p):
    p.add_argument("--json", action="store_true", help="print JSON instead of a table")


def run(args) -> int:
    from maskdp_zoo.hub import bundled_dir, list_models

    rows = list_models()
    if args.json:
        print(json.dumps(rows, indent=2))
    if not rows:
        print(
            f"maskdp-zoo list: no checkpoints in {bundled_dir()}; set MASKDP_ZOO_CHECKPOINTS to a directory "
            "holding checkpoint folders (each with config.json)",
            file=sys.stderr,
        )
        return 1
    if args.json:
        return 0
    w = {
        k: max([len(k if k != "model_type" else "type")] + [len(str(r[k])) for r in rows])
        for k in ("name", "model_type", "domain")
    }
    print(f"{'name':<{w['name']}}  {'type':<{w['model_type']}}  {'domain':<{w['domain']}}  task")
    for r in rows:
        if "error" in r:
            print(f"{r['name']:<{w['name']}}  unreadable: {r['error']}")
            continue
        print(
            f"{r['name']:<{w['name']}}  {r['model_type']:<{w['model_type']}}  {r['domain']:<{w['domain']}}  {r['task']}"
        )
    broken = [r["name"] for r in rows if "error" in r]
    if broken:
        print(f"maskdp-zoo list: {len(broken)} checkpoint(s) could not be read: {', '.join(broken)}", file=sys.stderr)
    return 1 if broken else 0
