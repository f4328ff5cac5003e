"""Write a rollout video (mp4 or gif, at the env's real fps): goal reaching with the goal shown
beside the scene, or prompting. Examples:

  maskdp-zoo video --model maskdp-walker --task walker-walk --kind goal --index 3 --out walker.gif
  maskdp-zoo video --model td3-cheetah-run --task cheetah-run --kind prompt --out cheetah.mp4
"""

from __future__ import annotations

from maskdp_zoo.commands.common import TASK_HELP, check_writable_file, nonnegative_int, parse_task, positive_int


def add_arguments(p):
    p.add_argument("--model", required=True, help="zoo name, checkpoint dir, or 'random'")
    p.add_argument("--task", type=parse_task, required=True, help=TASK_HELP)
    p.add_argument("--kind", default="goal", choices=["goal", "multigoal", "prompt"])
    p.add_argument("--index", type=nonnegative_int, default=0, help="suite entry (default 0)")
    p.add_argument("--suite", default=None, help="suite name or path (default: the bundled seed-0 suite)")
    p.add_argument("--mode", choices=["closed-loop", "open-loop"], default=None)
    p.add_argument("--horizon", type=positive_int, default=60, help="prompt horizon (default 60)")
    p.add_argument("--width", type=positive_int, default=160)
    p.add_argument("--height", type=positive_int, default=120)
    p.add_argument("--out", required=True, help="output .gif or .mp4 (mp4 needs the 'video' extra)")


def run(args) -> int:
    import json

    from maskdp_zoo.commands.eval import load_policy
    from maskdp_zoo.evaluation.video import record

    domain, task = args.task
    check_writable_file(args.out, "--out")
    policy = load_policy(args.model, domain, args.mode)
    info = record(
        policy,
        domain,
        task,
        args.kind,
        args.out,
        index=args.index,
        suite=args.suite,
        horizon=args.horizon,
        width=args.width,
        height=args.height,
    )
    print(json.dumps(info))
    return 0
