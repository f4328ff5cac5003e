"""Evaluate a model on a task's bundled suites (or your own) by the paper's protocol; writes JSON + markdown.

Examples:
  maskdp-zoo eval --model maskdp-walker --task walker-walk --kind goal multigoal
  maskdp-zoo eval --model td3-walker-walk --task walker-walk --kind prompt --horizon 20 40 60
  maskdp-zoo eval --model random --task cheetah-run --kind goal --seeds 0 --limit 50
  maskdp-zoo eval --model maskdp-walker --task walker-run --set '{"goal_slack": 0}'   # acting fields
  maskdp-zoo eval --model maskdp-mixed-small-walker --task walker-walk --kind goal --update-cards
  maskdp-zoo eval --model maskdp-walker --task walker-walk --suite-dir results/suites   # `maskdp-zoo suites`' own
  maskdp-zoo eval --model maskdp-walker --task walker-walk --kind goal multigoal --jobs 2   # the seeds on 2 processes
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

from maskdp_zoo.commands.common import (
    TASK_HELP,
    check_distinct,
    check_writable_dir,
    nonnegative_int,
    parse_overrides,
    parse_task,
    positive_int,
)


def add_arguments(p):
    p.add_argument("--model", required=True, help="a bundled name, local checkpoint dir, Hub id, or 'random'")
    p.add_argument("--task", type=parse_task, required=True, help=TASK_HELP)
    p.add_argument("--kind", nargs="+", default=["goal"], choices=["goal", "multigoal", "prompt"])
    p.add_argument("--mode", choices=["closed-loop", "open-loop"], default=None, help="MaskDP execution mode")
    p.add_argument(
        "--set",
        default=None,
        metavar="JSON",
        help="config fields to override at load time, e.g. '{\"goal_slack\": 0}' (acting fields)",
    )
    p.add_argument("--seeds", type=nonnegative_int, nargs="+", default=[0, 1, 2], help="suite seeds (default: 0 1 2)")
    p.add_argument("--limit", type=positive_int, default=None, help="only the first N entries of each suite")
    p.add_argument(
        "--start",
        type=nonnegative_int,
        default=0,
        help="skip the suite's first entries: evaluate entries START .. START + LIMIT - 1 (default: 0)",
    )
    p.add_argument("--horizon", type=positive_int, nargs="+", default=[60], help="prompt horizons (default: 60)")
    p.add_argument(
        "--suite-dir",
        default=None,
        help="read the suites <domain>-<task>-<kind>-s<seed>.npz from this directory, as `maskdp-zoo suites` "
        "writes them (default: the bundled suites)",
    )
    p.add_argument("--num-envs", type=positive_int, default=16, help="sub-envs of the vector env (default: 16)")
    p.add_argument(
        "--jobs",
        type=positive_int,
        default=1,
        help="worker processes sharing the suite seeds, each on --threads torch threads (default: 1; one per "
        "core is fastest, and every number is the same whatever the count)",
    )
    p.add_argument("--out", default="results/eval", help="output directory (default: results/eval)")
    p.add_argument(
        "--json", action="store_true", help="print the full results as JSON (machine output) instead of the table"
    )
    p.add_argument(
        "--update-cards",
        action="store_true",
        help="write the results, with this command, into the bundled model's card (a bundled --model, no --set)",
    )


def load_policy(name: str, domain: str, mode: str | None = None, seed: int = 0, overrides: dict | None = None):
    import maskdp_zoo
    from maskdp_envs.tasks import TASKS, task_spec
    from maskdp_zoo.evaluation import RandomPolicy

    fields = {**(overrides or {}), **({"mode": mode} if mode else {})}  # --mode wins over --set's mode
    if name == "random":
        if fields:
            raise ValueError(f"the random policy has no config fields to set; got {sorted(fields)}")
        return RandomPolicy(task_spec(domain, TASKS[domain][0]).action_dim, seed=seed)
    return maskdp_zoo.from_pretrained(name, **fields)


def check_suites_exist(task: str, kinds, seeds, suite_dir=None) -> None:
    """Every (kind, seed) suite the call needs, found before any rollout (a missing seed used
    to fail after the others had run)."""
    from maskdp_envs.suite import BUNDLED_DIR, suite_name

    domain, _, name = task.partition("-")
    where = Path(suite_dir) if suite_dir else BUNDLED_DIR
    lacking = [
        suite_name(domain, name, k, s)
        for k in kinds
        for s in seeds
        if not (where / f"{suite_name(domain, name, k, s)}.npz").is_file()
    ]
    if lacking:
        have = sorted(p.stem for p in where.glob(f"{domain}-{name}-*.npz")) if where.is_dir() else []
        raise ValueError(
            f"no suite {', '.join(lacking)} in {'--suite-dir ' + str(where) if suite_dir else 'the bundle'} "
            f"(it holds {have or 'none for this task'}); build more with `maskdp-zoo suites --task {task} "
            "--seeds ...` and pass their folder as --suite-dir"
        )


def seed_runs(task, cache: dict):
    """`eval`'s suite runs of one task, in order, yielding ((evaluation, seed), result); `cache`
    keeps the loaded model of the process running them (`maskdp_zoo.workers`)."""
    from maskdp_zoo.evaluation.harness import evaluate_seed

    (name, domain, mode, overrides), task_name, runs, settings = task
    if "policy" not in cache:
        cache["policy"] = load_policy(name, domain, mode, overrides=overrides)
    for i, kind, h, seed in runs:
        yield (i, seed), evaluate_seed(cache["policy"], task_name, kind, seed, horizon=h or 60, **settings)


def run(args) -> int:
    import torch
    from tqdm.auto import tqdm

    from maskdp_zoo.evaluation.harness import check_seeds, combine_seeds
    from maskdp_zoo.evaluation.report import markdown, write
    from maskdp_zoo.workers import run_tasks

    args.seeds = check_seeds(args.seeds)  # distinct: a repeated seed would count its episodes twice
    check_distinct("--kind", args.kind)
    check_distinct("--horizon", args.horizon)

    if args.threads:
        torch.set_num_threads(args.threads)
    domain, task = args.task
    overrides = parse_overrides(args.set)
    if args.update_cards:
        from maskdp_zoo.hub import bundled_names

        if args.model not in bundled_names() or overrides or args.suite_dir:
            raise ValueError(
                "--update-cards writes into a bundled model's card: give a bundled --model "
                f"(maskdp-zoo list), no --set and no --suite-dir; got {args.model!r}"
                + (f" with --set {args.set}" if overrides else "")
                + (f" with --suite-dir {args.suite_dir}" if args.suite_dir else "")
            )
    check_writable_dir(args.out, "--out")
    check_suites_exist(f"{domain}-{task}", args.kind, args.seeds, args.suite_dir)  # before any rollout
    if args.jobs > 1:  # a bad name or field fails here, before any worker starts
        load_policy(args.model, domain, args.mode, overrides=overrides)
    model = (args.model, domain, args.mode, overrides)
    method = args.model + (f" ({args.mode})" if args.mode else "") + (f" {json.dumps(overrides)}" if overrides else "")
    evaluations = [(kind, h) for kind in args.kind for h in (args.horizon if kind == "prompt" else [None])]
    runs = [(i, kind, h, seed) for i, (kind, h) in enumerate(evaluations) for seed in args.seeds]
    settings = dict(
        num_envs=args.num_envs, limit=args.limit, start=args.start, suite_dir=args.suite_dir, progress=args.jobs == 1
    )
    # The random policy's draws carry on from one suite to the next: its runs stay in one task, in order.
    name = f"{domain}-{task}"
    tasks = [(model, name, runs, settings)] if args.model == "random" else [(model, name, [r], settings) for r in runs]
    done = {}
    bar = tqdm(total=len(runs), desc=f"eval {args.model}", unit="suite", disable=args.jobs == 1)
    for key, result in run_tasks(seed_runs, tasks, jobs=args.jobs):
        done[key] = result
        bar.update(1)
    bar.close()
    results = []
    for i, _ in enumerate(evaluations):
        r = combine_seeds([done[(i, seed)] for seed in args.seeds])
        results.append(
            {**r, "method": method, "model": args.model, **({"suite_dir": args.suite_dir} if args.suite_dir else {})}
        )
    js, md = write(results, args.out, stem=f"{output_stem(args.model)}-{domain}-{task}")
    cards = []
    if args.update_cards:
        from maskdp_zoo.zoo.cards import update_cards

        cards = update_cards(results, "maskdp-zoo " + " ".join(args._argv))
    if args.json:  # machine output only on stdout; what else was written goes to stderr
        print(js.read_text().strip())
        for card in cards:
            print(f"updated {card}", file=sys.stderr)
        return 0
    print(markdown(results))
    print(f"wrote {js} and {md}")
    for card in cards:
        print(f"updated {card}")
    return 0


def output_stem(model: str) -> str:
    """The results' file name for `--model`: a bundled or hub name with '/' as '_', a local
    folder by its own name (`./maskdp-walker/` gives `maskdp-walker`)."""
    path = Path(model)
    if path.is_dir():
        return path.resolve().name
    return model.replace("/", "_")
