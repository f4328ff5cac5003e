"""Train a TD3 expert for one task (resumable), or re-measure an exported one.

Training writes logs and checkpoints to --run-dir and the exported expert (best actor by
periodic evaluation, the latest actor, fp16 snapshots and a model card) to --export-dir.
Rerunning the same command resumes from the run's checkpoint and continues to --steps;
the replay buffer is not checkpointed, so a resumed run first refills it with
--refill-steps steps of the checkpointed policy plus exploration noise (not counted as
training steps). SIGTERM / Ctrl-C write a checkpoint before exiting. --evaluate-only
measures an exported expert and compares it with its card, changing nothing; add
--update-card to record the measurement in its config.json and model card.

Examples:
  maskdp-zoo train-expert --task walker-stand --steps 250000 --stop-at-return 930
  maskdp-zoo train-expert --task walker-stand --steps 400000     # resume, continue to 400k
  maskdp-zoo train-expert --evaluate-only --export-dir checkpoints/td3-walker-stand --episodes 10 --seed 0
  maskdp-zoo train-expert --evaluate-only --export-dir runs/my-expert --update-card   # rewrite its card
"""

from __future__ import annotations

import argparse
import json
import shlex
import sys

from maskdp_zoo.commands.common import TASK_HELP, check_writable_dir, check_writable_dirs, parse_task, positive_int


def _int_list(value: str) -> list[int]:
    try:
        out = [int(float(v)) for v in value.replace(" ", "").split(",") if v]
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected comma-separated integers, e.g. 50000,150000; got {value!r}"
        ) from None
    if any(v < 1 for v in out):
        raise argparse.ArgumentTypeError(f"values must be positive; got {value!r}")
    return out


def _steps(value: str) -> int:
    """Accept 250000, 250k, 1.5M."""
    v = value.strip().lower()
    mult = {"k": 1_000, "m": 1_000_000}.get(v[-1:], 1)
    try:
        n = int(float(v[:-1] if mult > 1 else v) * mult)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a step count such as 250000 or 250k; got {value!r}") from None
    if n < 1:
        raise argparse.ArgumentTypeError(f"step count must be >= 1; got {value!r}")
    return n


# TD3Config field -> argparse type (help comes from the field docstrings in td3.py)
_HYPER_TYPES = {
    "hidden_sizes": _int_list,
    "actor_lr": float,
    "critic_lr": float,
    "batch_size": int,
    "discount": float,
    "n_step": int,
    "tau": float,
    "policy_noise": float,
    "noise_clip": float,
    "policy_delay": int,
    "exploration_noise": float,
    "exploration_noise_start": float,
    "exploration_decay_steps": int,
    "learning_starts": int,
    "buffer_size": int,
    "refill_steps": int,
    "episode_steps": int,
    "train_episode_steps": int,
    "train_starts": str,
    "eval_episodes": int,
    "final_eval_episodes": int,
    "update_every": int,
    "intrinsic": str,
}


def add_arguments(p: argparse.ArgumentParser) -> None:
    from maskdp_zoo.experts.config import TD3Config, config_field_docs

    g = p.add_argument_group("run")
    g.add_argument("--task", type=parse_task, help=TASK_HELP + " (required for training)")
    g.add_argument(
        "--steps",
        type=_steps,
        default=1_000_000,
        help="total env steps to train to; a resumed run continues to this total (default: 1000000; 250k ok)",
    )
    g.add_argument("--run-dir", help="logs and checkpoints (default: runs/experts/td3-<domain>-<task>)")
    g.add_argument("--export-dir", help="exported expert (default: checkpoints/td3-<domain>-<task>)")
    g.add_argument(
        "--overwrite-bundled",
        action="store_true",
        help="allow training into a bundled expert's folder (the default --export-dir, run from the repository "
        "root, is one: the zoo's datasets are rebuilt from those experts)",
    )
    g.add_argument(
        "--seed",
        type=int,
        default=0,
        help="training seed; with --evaluate-only, episode j is reset with seed+j (default: 0)",
    )
    g.add_argument(
        "--eval-every", type=_steps, default=10_000, help="steps between evaluations/exports (default: 10000)"
    )
    g.add_argument("--checkpoint-every", type=_steps, default=25_000, help="steps between checkpoints (default: 25000)")
    g.add_argument("--log-every", type=_steps, default=5_000, help="steps between metrics.csv rows (default: 5000)")
    g.add_argument(
        "--snapshot-at",
        type=_int_list,
        help="comma-separated steps at which fp16 actor snapshots are kept (default: 10%%,30%%,60%% of "
        "--steps, on evaluation steps)",
    )
    g.add_argument(
        "--stop-at-return",
        type=float,
        help="stop once a periodic evaluation reaches this mean return and a confirming "
        "--final-eval-episodes x full-episode measurement does too",
    )
    g.add_argument("--no-progress", action="store_true", help="no tqdm progress bar")
    g.add_argument(
        "--record-episodes",
        metavar="DIR",
        help="also write every training episode to DIR in the ExoRL format (with --intrinsic rnd: "
        "an explorer's task-free data; rewards can be relabelled for any task of the domain); its "
        "metadata.json names the run, and a folder holding another collection's episodes is refused",
    )
    g = p.add_argument_group("measure an exported expert")
    g.add_argument(
        "--evaluate-only",
        action="store_true",
        help="no training: evaluate --export-dir, print mean ± std and compare it with its card; writes nothing",
    )
    g.add_argument(
        "--update-card",
        action="store_true",
        help="with --evaluate-only: record the measurement in --export-dir's config.json, README.md and sha256.json",
    )
    g.add_argument("--episodes", type=positive_int, default=10, help="episodes to measure (default: 10)")
    g = p.add_argument_group("compose a quadruped expert with a righting actor")
    g.add_argument(
        "--compose-righting",
        metavar="DIR",
        help="no training: write --export-dir as the expert --from, acting with DIR's actor (one trained with "
        "--train-starts upside-down) while torso_upright <= --switch-at; then measure it over --episodes",
    )
    g.add_argument("--from", dest="compose_from", metavar="DIR", help="the expert for every other state")
    g.add_argument("--switch-at", type=float, default=0.0, help="torso_upright at or below which DIR acts (default: 0)")
    g = p.add_argument_group("TD3 hyperparameters (a fresh run uses the default; a resumed run its checkpoint's)")
    docs = config_field_docs()
    defaults = TD3Config()
    for name, typ in _HYPER_TYPES.items():
        default = getattr(defaults, name)
        shown = ",".join(map(str, default)) if isinstance(default, tuple) else default
        g.add_argument(
            "--" + name.replace("_", "-"),
            dest=name,
            type=typ,
            default=None,
            help=f"{docs.get(name, '')} (default: {shown})".replace("%", "%%"),
        )


def run(args) -> int:
    if args.update_card and not args.evaluate_only:
        raise ValueError("--update-card records an --evaluate-only measurement; add --evaluate-only")
    if args.evaluate_only:
        return _evaluate_only(args)
    if args.compose_righting:
        return _compose(args)
    if args.task is None:
        raise ValueError("--task is required for training (e.g. --task walker-walk)")
    from maskdp_zoo.experts.config import TD3Config
    from maskdp_zoo.experts.export import Exporter
    from maskdp_zoo.experts.train import RunConfig, default_export_dir, default_run_dir, default_snapshots, train

    domain, task = args.task
    snapshots = args.snapshot_at if args.snapshot_at is not None else default_snapshots(args.steps, args.eval_every)
    run_cfg = RunConfig(
        domain=domain,
        task=task,
        steps=args.steps,
        run_dir=args.run_dir or default_run_dir(domain, task),
        export_dir=args.export_dir or default_export_dir(domain, task),
        seed=args.seed,
        threads=args.threads,
        eval_every=args.eval_every,
        checkpoint_every=args.checkpoint_every,
        log_every=args.log_every,
        snapshot_at=snapshots,
        stop_at_return=args.stop_at_return,
        progress=not args.no_progress,
        command="maskdp-zoo " + " ".join(shlex.quote(a) for a in sys.argv[1:])
        if sys.argv and sys.argv[0].endswith(("maskdp-zoo", "cli.py"))
        else "",
    )
    overrides = {name: getattr(args, name) for name in _HYPER_TYPES}
    # Refuse bad values before any directory is made (a resume merges them with its checkpoint's).
    TD3Config(**{k: (tuple(v) if k == "hidden_sizes" else v) for k, v in overrides.items() if v is not None}).check()
    run_cfg.check()
    check_not_bundled(run_cfg.export_dir, args.overwrite_bundled)
    check_writable_dirs(
        ("--run-dir", run_cfg.run_dir),
        ("--export-dir", run_cfg.export_dir),
        ("--record-episodes", args.record_episodes),
    )
    recorder = None
    if args.record_episodes:
        from pathlib import Path

        from maskdp_zoo.data.record import EpisodeRecorder
        from maskdp_zoo.experts.runs import run_seed

        run_dir = Path(run_cfg.run_dir).resolve()
        seed = run_seed(run_dir, run_cfg.seed)  # a resumed run keeps its own seed, whatever --seed says
        recipe = {"source": "train-expert", "domain": domain, "task": task, "run_dir": str(run_dir), "seed": seed}
        recorder = EpisodeRecorder(args.record_episodes, recipe, resuming=(run_dir / "run.json").exists())
    result = train(run_cfg, overrides, handle_signals=True, exporter=Exporter(run_cfg.export_dir), recorder=recorder)
    return 130 if result.stopped == "signal" else 0


def check_not_bundled(export_dir, allowed: bool) -> None:
    """Refuse to train into a bundled expert's folder unless --overwrite-bundled says so: the
    periodic exports would replace the expert every dataset is rebuilt from."""
    from maskdp_zoo.commands.common import bundled_models_in

    replaced = [] if allowed else bundled_models_in([export_dir])
    if replaced:
        raise ValueError(
            f"--export-dir {export_dir} is the bundled expert {replaced[0]}, which training would replace; "
            "pass another --export-dir, or --overwrite-bundled to retrain the bundled one"
        )


def _evaluate_only(args) -> int:
    import torch

    from maskdp_envs.tasks import task_spec
    from maskdp_zoo.experts.export import by_orientation, measure_export
    from maskdp_zoo.experts.train import default_export_dir
    from maskdp_zoo.hub import read_config

    torch.set_num_threads(args.threads)
    export_dir = args.export_dir or (default_export_dir(*args.task) if args.task else None)
    if export_dir is None:
        raise ValueError("--evaluate-only needs --export-dir (or --task for the default one)")
    if args.update_card:
        check_writable_dir(export_dir, "--export-dir")
    c = read_config(export_dir)  # what the card states, before any update
    starts: list = []
    returns = measure_export(
        export_dir, args.episodes, args.seed, expect_task=args.task, record=args.update_card, starts=starts
    )
    shown = ", ".join(f"{round(float(r), 3):.1f}" for r in returns)  # rounded as the card rounds them
    print(
        f"{export_dir}: mean return {returns.mean():.1f} ± {returns.std():.1f} over {args.episodes} deterministic "
        f"{task_spec(c['domain'], c['task']).episode_steps}-step episodes "
        f"(seeds {args.seed}..{args.seed + args.episodes - 1}); returns [{shown}]"
    )
    if c["domain"] == "quadruped":  # its random starts include upside-down ones: both kinds, as the card
        parts = []
        for name, v in by_orientation(returns, starts).items():
            mean = "none" if v["mean_return"] is None else f"{v['mean_return']:.1f} over {v['episodes']} episodes"
            parts.append(f"{name.replace('_', ' ')} starts: {mean}")
        print("by start orientation (torso_upright > 0 at reset, or not): " + "; ".join(parts))
    print(_against_card(c, returns, args.episodes, args.seed))
    if args.update_card:
        print(f"recorded in {export_dir}: config.json, README.md, sha256.json")
    return 0


def _against_card(c: dict, returns, episodes: int, seed: int) -> str:
    """The measurement set against the final one the card states (config.json's eval_*)."""
    if c.get("eval_kind") != "final":
        return "its card states no final measurement to compare with (--update-card records this one)"
    stated = (
        f"the card states {c['eval_mean_return']:.1f} ± {c['eval_std_return']:.1f} over {c['eval_episodes']} "
        f"episode{'s' * (c['eval_episodes'] != 1)} (seeds {c['eval_seed']}..{c['eval_seed'] + c['eval_episodes'] - 1})"
    )
    if (c["eval_episodes"], c["eval_seed"]) != (episodes, seed):
        return f"{stated}; pass --episodes {c['eval_episodes']} --seed {c['eval_seed']} to measure the same episodes"
    if [round(float(r), 3) for r in returns] == c.get("eval_returns"):
        return f"{stated}: the same returns, episode by episode"
    return (
        f"{stated}: this measurement differs by {returns.mean() - c['eval_mean_return']:+.1f} "
        "(its config.json's eval_stack says what the card was measured on)"
    )


def _compose(args) -> int:
    import torch

    from maskdp_zoo.experts.righting import compose_righting

    torch.set_num_threads(args.threads)
    if not args.compose_from or not args.export_dir:
        raise ValueError("--compose-righting needs --from (the expert for upright states) and --export-dir")
    check_writable_dir(args.export_dir, "--export-dir")
    returns = compose_righting(
        args.compose_from, args.compose_righting, args.export_dir, args.switch_at, args.episodes, args.seed
    )
    from maskdp_zoo.hub import read_config

    split = read_config(args.export_dir).get("eval_by_start", {})
    print(
        f"{args.export_dir}: mean return {returns.mean():.1f} ± {returns.std():.1f} over {args.episodes} episodes "
        f"(seeds {args.seed}..{args.seed + args.episodes - 1}); by start: {json.dumps(split)}"
    )
    return 0
