"""Export one of our datasets to another format: Minari (the maintained successor of D4RL's).

  maskdp-zoo export --format minari --data ~/.cache/maskdp-zoo/datasets/walker-walk/exploratory \\
      --id maskdp/walker-walk-exploratory-v0 [--root DIR]

The Minari dataset lands under --root (default: $MINARI_DATASETS_PATH or ~/.minari/datasets);
`minari.load_dataset(id)` reads it and `recover_environment()` gives our task env back. Load
it for training with `TrajectoryDataset.from_minari(id)`. Needs the minari extra.
"""

from __future__ import annotations

import json
import re

from maskdp_zoo.commands.common import check_writable_dir


def add_arguments(p):
    p.add_argument("--format", required=True, choices=["minari"])
    p.add_argument("--data", required=True, help="a dataset directory of episode_*.npz files with metadata.json")
    p.add_argument("--id", required=True, help="the Minari dataset id, namespace/name-v<N>")
    p.add_argument("--root", default=None, help="Minari datasets root (default: Minari's own)")


def run(args) -> int:
    from pathlib import Path

    if not re.fullmatch(r"[\w.-]+/[\w.-]+-v\d+", args.id):
        raise SystemExit(f"--id must look like namespace/name-v0 (Minari's dataset ids); got {args.id!r}")
    if not Path(args.data, "metadata.json").exists():
        raise FileNotFoundError(f"{args.data} is not one of our dataset directories (no metadata.json)")
    from maskdp_zoo.data.minari_io import datasets_root, to_minari

    where = "--root" if args.root else "Minari's datasets root (--root, $MINARI_DATASETS_PATH)"
    check_writable_dir(datasets_root(args.root), where)

    dataset = to_minari(args.data, args.id, root=args.root)
    print(json.dumps({"id": args.id, "episodes": dataset.total_episodes, "steps": dataset.total_steps}))
    return 0
