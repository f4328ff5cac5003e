"""Generate evaluation suites (goal, multigoal, prompt) from held-out ExoRL episodes.

Writes <out>/<domain>-<task>-<kind>-s<seed>.npz for each kind and seed, following the
paper's protocol (see envs/suite.py). Example:
  maskdp-zoo suites --task walker-walk --episodes data/walker-walk/heldout --seeds 0 1 2 --out envs/suites
"""
from __future__ import annotations

from maskdp_zoo.commands.common import TASK_HELP, parse_task


def add_arguments(p):
    p.add_argument("--task", type=parse_task, required=True, help=TASK_HELP)
    p.add_argument("--episodes", required=True, help="directory of held-out episode files")
    p.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2], help="suite seeds (default: 0 1 2)")
    p.add_argument("--kinds", nargs="+", default=["goal", "multigoal", "prompt"],
                   choices=["goal", "multigoal", "prompt"], help="which suites (default: all three)")
    p.add_argument("--out", default=None, help="output directory (default: the bundled envs/suites)")


def run(args) -> int:
    from envs.suite import BUNDLED_DIR, GENERATORS, suite_name
    from envs.tasks import task_spec
    from maskdp_zoo.data import read_episodes

    domain, task = args.task
    spec = task_spec(domain, task)
    episodes = read_episodes(args.episodes, dims=(spec.obs_dim, spec.action_dim, spec.physics_dim))
    out = args.out or BUNDLED_DIR
    for kind in args.kinds:
        for seed in args.seeds:
            suite = GENERATORS[kind](episodes, domain, task, seed=seed)
            suite.meta["source"] = {"episodes_dir": str(args.episodes), "num_episodes": len(episodes)}
            path = suite.save(f"{out}/{suite_name(domain, task, kind, seed)}.npz")
            print(f"{path}: {len(suite)} {kind} entries from {len(episodes)} episodes")
    return 0
