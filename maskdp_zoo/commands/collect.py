"""Roll policies out and write ExoRL-format episodes (episode_{idx}_{len}.npz with physics).

Two uses:

  # the zoo's datasets, rebuilt deterministically from the committed experts
  maskdp-zoo collect --task walker --dataset near-expert        # all walker tasks
  maskdp-zoo collect --task walker-walk --dataset heldout --episodes 20
  maskdp-zoo collect --task walker --dataset exploratory        # offline-RL data, every task

  # any policy, anywhere
  maskdp-zoo collect --task walker-walk --policy random --episodes 10 --out data/walker-walk-random
  maskdp-zoo collect --task walker-walk --policy td3-walker-walk --noise 0.2 --out data/ww

Datasets land in $MASKDP_ZOO_DATA (default ~/.cache/maskdp-zoo/datasets)/<domain>-<task>/<kind>.
"""

from __future__ import annotations

import json
import time

from maskdp_zoo.commands.common import (
    TASKS_HELP,
    check_writable_dir,
    nonnegative_float,
    nonnegative_int,
    parse_tasks,
    positive_int,
)


def add_arguments(p):
    p.add_argument("--task", type=parse_tasks, required=True, help=TASKS_HELP)
    p.add_argument(
        "--dataset",
        choices=["near-expert", "heldout", "mixed", "mixed-v2", "exploratory"],
        help="build one of the zoo's datasets from the committed expert",
    )
    p.add_argument(
        "--root", default=None, help="dataset root (default: $MASKDP_ZOO_DATA or ~/.cache/maskdp-zoo/datasets)"
    )
    p.add_argument(
        "--policy",
        default="random",
        help="without --dataset: 'random', a bundled expert (td3-walker-walk; maskdp-zoo list) or an exported "
        "expert directory (default: random)",
    )
    p.add_argument(
        "--episodes",
        type=positive_int,
        default=None,
        help="episodes (default: near-expert 200, heldout 20, mixed and mixed-v2 200 of 1000 steps, four "
        "times as many of Jaco's 250; else 10)",
    )
    p.add_argument(
        "--noise",
        type=nonnegative_float,
        default=0.0,
        help="without --dataset: std of Gaussian action noise (default 0)",
    )
    p.add_argument(
        "--seed", type=nonnegative_int, default=0, help="without --dataset: episode e is reset with seed+e (default 0)"
    )
    p.add_argument(
        "--start-index", type=nonnegative_int, default=0, help="without --dataset: index of the first episode file"
    )
    p.add_argument("--out", default=None, help="without --dataset: output directory")


def run(args) -> int:
    from pathlib import Path

    import gymnasium as gym

    import maskdp_zoo  # noqa: F401  (registers envs)
    from maskdp_zoo.data import collect, episode_paths, write_metadata
    from maskdp_zoo.data.episodes import check_continues
    from maskdp_zoo.data.recipes import build_dataset, data_root

    t0 = time.time()
    if args.dataset and args.out:
        raise ValueError("--out is for a collection without --dataset; a zoo dataset goes under --root")
    if args.dataset:
        check_writable_dir(
            data_root(args.root), "--root" if args.root else "the dataset root (--root, $MASKDP_ZOO_DATA)"
        )
        built = set()
        for domain, task in args.task:
            if args.dataset == "exploratory" and domain in built:
                continue  # one build writes every task of the domain
            built.add(domain)
            out = build_dataset(domain, task, args.dataset, episodes=args.episodes, root=args.root)
            print(
                json.dumps(
                    {
                        "task": f"{domain}-{task}",
                        "dataset": args.dataset,
                        "out": str(out),
                        "seconds": round(time.time() - t0, 1),
                    }
                )
            )
        return 0
    if len(args.task) != 1 or not args.out:
        raise SystemExit("without --dataset, give one <domain>-<task> and --out")
    ((domain, task),) = args.task
    check_writable_dir(args.out, "--out")
    recipe = {"domain": domain, "task": task, "policy": args.policy, "action_noise": args.noise, "seed": args.seed}
    check_continues(args.out, recipe)
    policy = args.policy
    if policy != "random":
        from maskdp_zoo.experts.actor import ExpertActor
        from maskdp_zoo.hub import resolve

        policy = ExpertActor.from_dir(resolve(policy))  # a bundled name or a directory, as every command takes
    episodes = 10 if args.episodes is None else args.episodes

    def record() -> None:  # what the folder holds: this call's episodes and those it continues
        held = [int(p.name.split("_")[1]) for p in episode_paths(args.out)] if Path(args.out).is_dir() else []
        meta = {"episodes": len(held), "start_index": min([*held, args.start_index])}
        write_metadata(args.out, {"format_version": 1, **recipe, **meta})

    record()  # before the episodes, so a collection stopped part way is continued by the same command
    paths = collect(
        gym.make(f"maskdp/{domain}-{task}-v0"),
        policy,
        episodes,
        args.noise,
        args.seed,
        args.out,
        start_index=args.start_index,
    )
    record()
    print(json.dumps({"episodes": len(paths), "out": args.out, "seconds": round(time.time() - t0, 1)}))
    return 0
