"""Train a domain's zoo models (MaskDP, Goal-MLP, Goal-GPT, GPT) on its multi-task near-expert data.

Builds the near-expert datasets first if they are missing, trains with the same steps and
batch for every model (resumable from runs/zoo/<name>), and exports fp16 checkpoints with a
model card to checkpoints/<model>-<domain>. Examples:

  maskdp-zoo train-zoo --domain walker                       # all four models, CPU scale, 80k steps
  maskdp-zoo train-zoo --domain walker --jobs 2              # the same, two models at a time (2 cores)
  maskdp-zoo train-zoo --domain cheetah --model maskdp --steps 40000
  maskdp-zoo train-zoo --domain walker --scale paper --steps 400000 --batch-size 384   # GPU recipe
  maskdp-zoo train-zoo --domain walker --model maskdp goal-gpt --data mixed --scale large  # maskdp-mixed-large-walker
  maskdp-zoo train-zoo --domain walker --model maskdp --set '{"loss": "masked"}' \
      --run-root runs/variants --export-root runs/variants/export    # a variant, kept apart from the zoo
"""

from __future__ import annotations

from pathlib import Path

from maskdp_zoo.commands.common import (
    check_writable_dirs,
    nonnegative_int,
    parse_device,
    positive_float,
    positive_int,
)
from maskdp_zoo.models.configs import CONFIG_CLASSES, ZOO_STEPS, TrainConfig


def step_list(text: str) -> list[int]:
    """'5000,10000' -> [5000, 10000], for --snapshot-at."""
    import argparse

    try:
        steps = [int(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected comma-separated step counts such as 5000,10000; got {text!r}")
    if any(s < 1 for s in steps):
        raise argparse.ArgumentTypeError(f"snapshot steps must be >= 1; got {text!r}")
    return steps


def add_arguments(p):
    from maskdp_envs.tasks import TASKS

    MODEL_TYPES = tuple(CONFIG_CLASSES)  # the zoo's four model types, without importing torch

    p.add_argument("--domain", required=True, choices=list(TASKS))
    p.add_argument("--model", nargs="+", default=list(MODEL_TYPES), choices=list(MODEL_TYPES))
    p.add_argument(
        "--scale",
        default="zoo",
        choices=["tiny", "zoo", "large", "paper"],
        help="config preset (default: zoo, the paper's 'small' depth; large: 5 attention layers)",
    )
    p.add_argument(
        "--data",
        default="near-expert",
        choices=["near-expert", "mixed", "mixed-v2"],
        help="pretraining data (default: near-expert, the zoo's); mixed trains <model>-mixed-<small|large>-<domain> "
        "(small: the zoo scale), mixed-v2 (no expert-level episodes) <model>-mixed-v2-<small|large>-<domain>",
    )
    p.add_argument(
        "--steps",
        type=positive_int,
        default=None,
        help="training steps (default: the zoo's budget for the domain, "
        + ", ".join(f"{v} for {k}" for k, v in ZOO_STEPS.items())
        + ")",
    )
    recipe = TrainConfig.zoo("walker")
    p.add_argument("--batch-size", type=positive_int, default=None, help=f"(default: {recipe.batch_size})")
    p.add_argument("--lr", type=positive_float, default=None, help=f"Adam learning rate (default: {recipe.lr})")
    p.add_argument("--seed", type=nonnegative_int, default=None, help=f"(default: {recipe.seed})")
    p.add_argument(
        "--episodes", type=positive_int, default=None, help="near-expert episodes per task if they must be built"
    )
    p.add_argument("--data-root", default=None)
    p.add_argument("--run-root", default="runs/zoo")
    p.add_argument(
        "--export-root",
        default=None,
        help="export to <export-root>/<model>-<domain> instead of the bundled checkpoints/ (experiments)",
    )
    p.add_argument(
        "--overwrite-bundled",
        action="store_true",
        help="without --export-root, replace bundled models of the same name (refused otherwise)",
    )
    p.add_argument(
        "--snapshot-at",
        type=step_list,
        default=[],
        help="comma-separated steps at which to also save the policy to <run-root>/<name>/snapshots/ "
        "(for learning curves), e.g. 5000,10000",
    )
    p.add_argument(
        "--device",
        type=parse_device,
        default=None,
        help="torch device, e.g. cuda or cpu (default: cuda when available)",
    )
    p.add_argument(
        "--jobs",
        type=positive_int,
        default=1,
        help="models trained side by side, one worker process each, on --threads torch threads (default: 1). "
        "The weights are those of training them one after another; a worker's progress is in its run's log.csv",
    )
    p.add_argument(
        "--set",
        default=None,
        metavar="JSON",
        help='config fields over the preset, e.g. \'{"loss": "masked"}\'; with --model naming one '
        "model type. Pair it with its own --run-root and --export-root, so the zoo is left as it is",
    )


def run(args) -> int:
    import torch

    from maskdp_zoo.commands.common import parse_overrides
    from maskdp_zoo.workers import run_tasks

    fields = parse_overrides(args.set)
    if fields and len(args.model) != 1:
        raise SystemExit(f"--set sets fields of one model type's config; name one with --model (got {args.model})")
    if fields and (args.export_root is None or Path(args.run_root) == Path("runs/zoo")):
        raise SystemExit(
            "--set trains a variant: give it its own --run-root (not runs/zoo, whose runs it would "
            "resume) and an --export-root (not checkpoints/, whose models it would replace)"
        )

    from maskdp_zoo.hub import bundled_dir

    check_writable_dirs(
        ("--run-root", args.run_root),
        (
            "--export-root" if args.export_root else "the bundled checkpoints (--export-root)",
            args.export_root or bundled_dir(),
        ),
    )
    if args.export_root is None and not args.overwrite_bundled:
        from maskdp_zoo.commands.common import bundled_models_in
        from maskdp_zoo.zoo.train import zoo_name

        there = bundled_models_in(bundled_dir() / zoo_name(m, args.domain, args.data, args.scale) for m in args.model)
        if there:
            raise SystemExit(
                f"without --export-root the export replaces the bundled {', '.join(there)}; pass --export-root DIR, "
                "or --overwrite-bundled to retrain the bundled models"
            )
    if args.threads:
        torch.set_num_threads(args.threads)
    device = args.device or ("cuda" if torch.cuda.is_available() else "cpu")
    given = {"steps": args.steps, "batch_size": args.batch_size, "lr": args.lr, "seed": args.seed}
    recipe = TrainConfig.zoo(args.domain, **{k: v for k, v in given.items() if v is not None})
    settings = dict(
        steps=recipe.steps,
        batch_size=recipe.batch_size,
        lr=recipe.lr,
        seed=recipe.seed,
        scale=args.scale,
        data_root=args.data_root,
        episodes=args.episodes,
        run_root=args.run_root,
        device=device,
        snapshot_at=args.snapshot_at,
        data=args.data,
        progress=args.jobs == 1,
        **fields,
    )
    if args.jobs > 1:  # the data is built (if missing) once, here, before the workers read it
        from maskdp_zoo.zoo.train import domain_data_dirs

        domain_data_dirs(args.domain, args.data_root, args.episodes, data=args.data)
    tasks = [(model_type, args.domain, args.export_root, settings) for model_type in args.model]
    for model_type, out in run_tasks(zoo_model, tasks, jobs=args.jobs):
        print(f"exported {out}")
    return 0


def zoo_model(task, cache: dict):
    """Train and export one zoo model, yielding (model type, where it was exported)."""
    from maskdp_zoo.zoo.train import train_zoo_model, zoo_name

    model_type, domain, export_root, settings = task
    export = None
    if export_root is not None:
        export = Path(export_root) / zoo_name(model_type, domain, settings["data"], settings["scale"])
    yield model_type, str(train_zoo_model(model_type, domain, export_root=export, **settings))
