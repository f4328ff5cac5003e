"""Generate evaluation suites (goal, multigoal, prompt) from held-out ExoRL episodes.

Writes <out>/<domain>-<task>-<kind>-s<seed>.npz for each kind and seed, following the
paper's protocol (see envs/suite.py). By default it reads the task's `heldout` dataset
(build it with `maskdp-zoo collect --task <t> --dataset heldout`) and writes to
results/suites; evaluate on them with `maskdp-zoo eval --suite-dir results/suites`, or
pass one file as a goal, multigoal or prompt env's `suite=`:

  maskdp-zoo suites --task walker                      # all walker tasks, seeds 0 1 2
  maskdp-zoo suites --task walker-walk --episodes my/heldout --out my-suites

The bundled suites (envs/suites, which the envs, eval and benchmark load by name) are only
replaced when asked, for a maintainer's rebuild:

  maskdp-zoo suites --task walker --overwrite-bundled
"""

from __future__ import annotations

from pathlib import Path

from maskdp_zoo.commands.common import TASKS_HELP, check_writable_dir, nonnegative_int, parse_tasks


def add_arguments(p):
    p.add_argument("--task", type=parse_tasks, required=True, help=TASKS_HELP)
    p.add_argument("--episodes", default=None, help="directory of held-out episodes (default: the heldout dataset)")
    p.add_argument("--root", default=None, help="dataset root for the default heldout dataset")
    p.add_argument("--seeds", type=nonnegative_int, nargs="+", default=[0, 1, 2], help="suite seeds (default: 0 1 2)")
    p.add_argument(
        "--kinds",
        nargs="+",
        default=["goal", "multigoal", "prompt"],
        choices=["goal", "multigoal", "prompt"],
        help="which suites (default: all three)",
    )
    p.add_argument("--out", default=None, help="output directory (default: results/suites)")
    p.add_argument(
        "--overwrite-bundled",
        action="store_true",
        help="write into the bundled suites (envs/suites), replacing the ones every eval and benchmark uses",
    )
    p.add_argument(
        "--reference",
        choices=["expert", "data"],
        default="expert",
        help="prompt reference return: the committed expert's deterministic rollout from the prompt's "
        "start state (default), or the held-out episode's own return",
    )


def run(args) -> int:
    from maskdp_envs.suite import BUNDLED_DIR, GENERATORS, suite_name
    from maskdp_envs.tasks import task_spec
    from maskdp_zoo.data import read_episodes, read_metadata
    from maskdp_zoo.data.recipes import dataset_dir

    if args.episodes and len(args.task) > 1:
        raise SystemExit("--episodes names one task's episodes; give one <domain>-<task>")
    out = _out_dir(
        args, BUNDLED_DIR, [suite_name(*t, kind, seed) for t in args.task for kind in args.kinds for seed in args.seeds]
    )
    for domain, task in args.task:
        spec = task_spec(domain, task)
        src = args.episodes or dataset_dir(domain, task, "heldout", args.root)
        episodes = read_episodes(src, dims=(spec.obs_dim, spec.action_dim, spec.physics_dim))
        meta = read_metadata(src)
        recorded = (meta.get("domain"), meta.get("task"))
        if all(recorded) and recorded != (domain, task):  # prompt references are the episodes' own task rewards
            raise ValueError(
                f"{src} holds {recorded[0]}-{recorded[1]} episodes (its metadata.json), not {domain}-{task}'s"
            )
        for kind in args.kinds:
            for seed in args.seeds:
                suite = GENERATORS[kind](episodes, domain, task, seed=seed)
                if kind == "prompt" and args.reference == "expert":
                    _use_expert_reference(suite, domain, task)
                suite.meta["source"] = {
                    "dataset": meta.get("kind", str(src)),
                    "num_episodes": len(episodes),
                    "policies": [s.get("policy") for s in meta.get("sources", [])],
                    "dataset_seed": meta.get("seed"),
                }
                path = suite.save(f"{out}/{suite_name(domain, task, kind, seed)}.npz")
                print(f"{path}: {len(suite)} {kind} entries from {len(episodes)} episodes")
    return 0


def _out_dir(args, bundled: Path, names: list[str]) -> Path:
    """Where the suites go; refuses, before any work, to replace a bundled suite unless
    --overwrite-bundled says so, and an output directory that cannot be written."""
    out = Path(args.out or (bundled if args.overwrite_bundled else "results/suites"))
    into_bundled = out.resolve() == bundled.resolve()
    if args.overwrite_bundled and not into_bundled:
        raise SystemExit(f"--overwrite-bundled writes into the bundled suites {bundled}; --out {args.out} is elsewhere")
    existing = [n for n in names if (out / f"{n}.npz").exists()]
    if into_bundled and existing and not args.overwrite_bundled:
        raise SystemExit(
            f"{out} holds the bundled suites that eval and benchmark use, and this would replace "
            f"{len(existing)} of them ({existing[0]}.npz ...); write elsewhere with --out DIR, or pass "
            "--overwrite-bundled to rebuild them"
        )
    return check_writable_dir(out, "--out")


def _use_expert_reference(suite, domain, task) -> None:
    from maskdp_zoo.data.recipes import expert_dir
    from maskdp_zoo.data.reference import expert_reference_returns
    from maskdp_zoo.experts.actor import ExpertActor

    src = expert_dir(domain, task)
    suite.arrays["data_return"] = suite.arrays["reference_return"]
    suite.arrays["reference_return"] = expert_reference_returns(suite, ExpertActor.from_dir(src))
    suite.meta["reference"] = f"deterministic {src.name} from the prompt's start state; data_return: the episode's own"
