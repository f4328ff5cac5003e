"""`fit`: the one training loop every policy shares (single process or DDP under torchrun)."""

from __future__ import annotations

import dataclasses
import json
import os
import time
import warnings
from pathlib import Path

import numpy as np
import torch
import torch.distributed as dist
from tqdm.auto import tqdm

from maskdp_zoo.fileio import append_csv
from maskdp_zoo.models.configs import ACTING_FIELDS, REMOVED_FIELDS, TrainConfig
from maskdp_zoo.signals import SignalFlag
from maskdp_zoo.threads import runs_on_threads
from maskdp_zoo.training.checkpoint import (
    STATE_NAME,
    checkpoint_steps,
    holds_a_run,
    load_training_state,
    remove_stale_temporaries,
    save_training_state,
)

_ARGS = ("batch_size", "lr", "betas", "weight_decay", "seed")  # must match for an exact resume
FUSED_DEVICES = ("cpu", "cuda")  # where fit uses torch's fused Adam kernel


@runs_on_threads
def fit(
    policy,
    dataset,
    steps=None,
    batch_size=None,
    lr=None,
    betas=None,
    weight_decay=None,
    seed=None,
    run_dir=None,
    log_every=None,
    checkpoint_every=None,
    resume=True,
    progress=True,
    config: TrainConfig | None = None,
    tensorboard=False,
    stop_after=None,
    device=None,
    snapshot_at=(),
    keep_checkpoints=None,
    allow_data_change=False,
) -> dict:
    """Train `policy` on `dataset` with Adam; returns {"history", "final", "step", "run_dir"}.

    Arguments left as None come from `config` (a `TrainConfig`, default `TrainConfig()`):
    steps: total optimizer steps (counting those of a resumed run). batch_size: the *global*
    batch; under DDP each of the W processes trains on its contiguous slice of B/W rows.
    lr, betas: Adam's; weight_decay > 0 switches to AdamW. seed: seeds torch and the one
    `np.random.default_rng(seed)` every batch is drawn from. log_every: a row of log means
    (step, the policy's logs, lr, wall_time_s) every this many steps and at the end.
    checkpoint_every: steps between training-state checkpoints (see `training.checkpoint`).
    keep_checkpoints: how many of the newest checkpoints to keep (default 2); resuming falls
    back to an older one when the newest does not verify.

    run_dir: where ``log.csv``, checkpoints, ``final/`` (`save_pretrained`) and, with
    `tensorboard=True` (if installed), ``tb/`` go; None trains without writing anything.
    resume: continue from run_dir's last checkpoint, bit for bit as if never stopped; log.csv
    is cut back to that checkpoint and appended to. progress: a tqdm bar with the loss.
    stop_after: return after this global step as if killed (nothing saved past the last
    checkpoint); for tests. device: "cpu", "cuda", ... (default: where the policy is, or
    cuda:LOCAL_RANK under torchrun with CUDA). snapshot_at: steps at which the policy is also
    saved, loadable, to ``snapshots/step-<step>/``, and then at the last step too (a learning
    curve can then be evaluated). allow_data_change: resume even though `dataset` is not the
    data the run was trained on (its fingerprint differs); refused by default. threads: torch
    CPU threads for the run (default `maskdp_zoo.threads.default_threads()`, 1 unless the
    command line's --threads changed it); the caller's count is restored afterwards.

    Safety: before the first step the data is checked against the policy (dimensions, finite
    values, actions inside [-1, 1]); a non-finite loss or gradient stops training with a
    FloatingPointError naming the step, before anything of that step is written, so the last
    good checkpoint survives. With a run_dir (one process), Ctrl-C or SIGTERM lets the step
    finish, checkpoints it and raises KeyboardInterrupt saying where: the same call resumes.

    DDP: if torch.distributed is initialised, or torchrun set RANK/WORLD_SIZE (then the
    group is created here: NCCL on CUDA, gloo on CPU), the policy is wrapped in
    DistributedDataParallel. Every rank draws the same global batch from the same rng, so a
    W-process run equals a 1-process run with the same batch_size up to float rounding. Only
    rank 0 writes; all ranks read run_dir to resume, so it must be on a shared filesystem.
    """
    given = dict(
        steps=steps,
        batch_size=batch_size,
        lr=lr,
        betas=betas,
        weight_decay=weight_decay,
        seed=seed,
        log_every=log_every,
        checkpoint_every=checkpoint_every,
        keep_checkpoints=keep_checkpoints,
    )
    # types and ranges are TrainConfig's own checks
    cfg = dataclasses.replace(config or TrainConfig(), **{k: v for k, v in given.items() if v is not None})
    fingerprint = check_dataset(policy, dataset)
    snapshots = {int(s) for s in snapshot_at}
    if any(s < 1 for s in snapshots):
        raise ValueError(f"snapshot_at steps must be >= 1; got {sorted(snapshots)}")
    rank, world, device, created = _distributed(policy, device)
    if cfg.batch_size % world:
        raise ValueError(f"batch_size {cfg.batch_size} must divide evenly over {world} processes")
    run_dir = Path(run_dir) if run_dir is not None else None
    was_training = policy.training
    policy.to(device).train()
    torch.manual_seed(cfg.seed)
    rng = np.random.default_rng(cfg.seed)
    optimizer = make_optimizer(policy, cfg, device)
    train_args = {k: list(v) if isinstance(v, tuple) else v for k, v in dataclasses.asdict(cfg).items() if k in _ARGS}

    step, history, accum, wall = 0, [], {}, 0.0
    model_config = trained_config(policy)
    if run_dir is not None and resume:
        check_same_config(run_dir, model_config, default_config(policy))  # before the weights are overwritten
    if run_dir is not None and not resume and holds_a_run(run_dir):
        raise ValueError(
            f"{run_dir} holds another run's checkpoints or snapshots; resume=False starts a new run, whose "
            "files would mix with them (and checkpoint retention would keep theirs): give an empty run_dir, "
            "or remove that run first"
        )
    if run_dir is not None and rank == 0 and run_dir.is_dir():
        remove_stale_temporaries(run_dir)

    def resumable(meta: dict) -> None:  # refusals come before the checkpoint is loaded into the policy
        lacking = [k for k in ("history", "log_accum", "wall_time_s", "train_args") if k not in meta]
        if lacking:
            raise ValueError(f"the checkpoint at step {meta['step']} in {run_dir} lacks {lacking}; not a fit run's")
        if int(meta["step"]) > cfg.steps:  # its weights are not a `steps`-step model, whatever a card would say
            raise ValueError(
                f"{run_dir} is at step {meta['step']}, past steps={cfg.steps}: nothing to train, and its "
                f"weights are not a {cfg.steps}-step model; pass steps >= {meta['step']}, or another run_dir"
            )
        trained_on = meta.get("data_fingerprint")
        if trained_on is not None and fingerprint is not None and trained_on != fingerprint and not allow_data_change:
            raise ValueError(
                f"{run_dir} was trained on other data (fingerprint {trained_on[:12]}..., this dataset "
                f"{fingerprint[:12]}...); pass allow_data_change=True to continue it on this data, "
                "or train in another run_dir"
            )

    resuming = run_dir is not None and resume
    meta = load_training_state(run_dir, policy, optimizer, rng, check=resumable) if resuming else None
    if meta is not None:
        step, history, accum, wall = meta["step"], meta["history"], meta["log_accum"], meta["wall_time_s"]
        changed = {k: (meta["train_args"].get(k), v) for k, v in train_args.items() if meta["train_args"].get(k) != v}
        if changed:
            warnings.warn(
                f"resuming {run_dir} with changed arguments (checkpoint, now): {changed}; not an exact resume",
                stacklevel=2,
            )
    elif bool((policy.state_std == 1).all()) and bool((policy.state_mean == 0).all()):
        policy.set_normalization(dataset.state_stats())
    model = policy
    if world > 1:
        model = torch.nn.parallel.DistributedDataParallel(
            policy, device_ids=[device.index] if device.type == "cuda" else None
        )

    writes = rank == 0 and run_dir is not None
    log_path = run_dir / "log.csv" if writes else None
    writer = None
    if writes:
        run_dir.mkdir(parents=True, exist_ok=True)
        _rewrite_log(log_path, history)
        if tensorboard:
            writer = _tensorboard(run_dir / "tb", purge_step=step + 1 if step else None)
    bar = tqdm(
        total=cfg.steps,
        initial=step,
        disable=not progress or rank != 0,
        desc=f"fit {type(policy).__name__}",
        dynamic_ncols=True,
    )
    start = time.perf_counter()
    after_step = getattr(policy, "after_optimizer_step", None)
    signals = SignalFlag(writes and world == 1)  # Ctrl-C or SIGTERM: finish the step, checkpoint, stop
    try:
        while step < cfg.steps:
            batch = _shard(policy.sample_batch(dataset, cfg.batch_size, rng), rank, world, cfg.batch_size, device)
            loss, logs = model(batch)
            optimizer.zero_grad(set_to_none=True)
            loss.backward()
            check_finite(step + 1, loss, policy, run_dir)
            optimizer.step()
            if after_step is not None:
                after_step()  # e.g. target networks following the trained ones (offline TD3)
            step += 1
            for k, v in {"n": 1.0, **logs}.items():
                accum[k] = accum.get(k, 0.0) + float(v)
            bar.update(1)
            bar.set_postfix(loss=f"{float(logs['loss'] if 'loss' in logs else loss.item()):.4f}", refresh=False)
            if step % cfg.log_every == 0 or step == cfg.steps:
                row = {
                    "step": step,
                    **_means(accum, world, device),
                    "lr": cfg.lr,
                    "wall_time_s": round(wall + time.perf_counter() - start, 3),
                }
                history.append(row)
                accum = {}
                if writes:
                    append_csv(log_path, row)
                if writer is not None:
                    for k, v in row.items():
                        if k != "step":
                            writer.add_scalar(f"train/{k}", v, step)
            if writes and (step % cfg.checkpoint_every == 0 or step == cfg.steps or signals.caught is not None):
                save_training_state(
                    run_dir,
                    step,
                    policy,
                    optimizer,
                    rng,
                    extra={
                        "history": history,
                        "log_accum": accum,
                        "train_args": train_args,
                        "world_size": world,
                        "model_config": model_config,
                        "data_fingerprint": fingerprint,
                        "wall_time_s": wall + time.perf_counter() - start,
                    },
                    keep=cfg.keep_checkpoints,
                )
            if writes and (step in snapshots or (snapshots and step == cfg.steps)):
                policy.save_pretrained(run_dir / "snapshots" / f"step-{step:09d}")
            if stop_after is not None and step >= stop_after:
                break
            if signals.caught is not None:
                raise KeyboardInterrupt(
                    f"stopped by signal {signals.caught} at step {step}, checkpointed in {run_dir}; "
                    "the same call resumes it"
                )
        if writes and step >= cfg.steps:
            policy.model_card = training_card(policy, dataset, cfg, history[-1] if history else {}, fingerprint)
            policy.save_pretrained(run_dir / "final")
        if world > 1:
            dist.barrier()
    finally:
        signals.restore()
        bar.close()
        if writer is not None:
            writer.close()
        policy.train(was_training)
        if created:
            dist.destroy_process_group()
    return {
        "history": history,
        "final": history[-1] if history else {},
        "step": step,
        "run_dir": str(run_dir) if run_dir is not None else None,
    }


def training_card(policy, dataset, cfg: TrainConfig, final: dict, fingerprint: str | None) -> str:
    """The model card of `fit`'s final save: what it trained on and from what. A policy
    loaded with `from_pretrained` (pretrain, then finetune) names its source; the source's
    own card, whose results are not this model's, is not carried over."""
    c = policy.config
    source = getattr(policy, "pretrained_from", None)
    data = f"{len(dataset)} episodes, {dataset.num_steps:,} steps" if hasattr(dataset, "num_steps") else "a dataset"
    lines = [
        f"# {c.model_type} ({c.domain or 'unknown domain'})",
        "",
        f"Trained by `maskdp_zoo.fit`: {cfg.steps:,} steps, batch {cfg.batch_size}, lr {cfg.lr}, seed {cfg.seed}, "
        f"on {data}" + (f" (data fingerprint {fingerprint[:16]})" if fingerprint else "") + ".",
        "",
        f"Started from the weights of `{source}`, with a fresh optimiser."
        if source
        else "Started from initial weights.",
        "",
        f"Final training log: {json.dumps({k: round(v, 6) for k, v in final.items() if isinstance(v, float)})}",
        "",
        "No results are measured on this card.",
        "",
    ]
    return "\n".join(lines)


def check_dataset(policy, dataset) -> str | None:
    """Check a TrajectoryDataset against the policy before any step: dimensions, finite values,
    actions inside [-1, 1]. Returns the data's fingerprint (None for other dataset types)."""
    if not hasattr(dataset, "fingerprint"):
        return None
    config = getattr(policy, "config", None)
    want = (getattr(config, "obs_dim", dataset.obs_dim), getattr(config, "action_dim", dataset.action_dim))
    if (dataset.obs_dim, dataset.action_dim) != want:
        raise ValueError(
            f"dataset has observations of {dataset.obs_dim} and actions of {dataset.action_dim} dims; "
            f"this policy expects {want[0]} and {want[1]}"
            + (f" ({config.domain})" if getattr(config, "domain", None) else "")
        )
    dataset.check_values()
    policy.sample_batch(dataset, 1, np.random.default_rng(0))  # episodes too short for its window: now, not at step 1
    return dataset.fingerprint()


def make_optimizer(policy, cfg: TrainConfig, device: torch.device) -> torch.optim.Optimizer:
    """Adam (AdamW when weight_decay > 0) over the policy's parameters, in the groups (and
    learning rates) its `parameter_groups(lr)` gives where it has one. On CPU and CUDA it is
    torch's fused kernel, one call per step instead of a Python loop over every tensor: the
    same update up to float rounding, 5x faster on the zoo's model (`benchmarks/model_speed.py`)."""
    opt_cls, extra = (
        (torch.optim.AdamW, {"weight_decay": cfg.weight_decay}) if cfg.weight_decay > 0 else (torch.optim.Adam, {})
    )
    extra["fused"] = torch.device(device).type in FUSED_DEVICES
    groups = getattr(policy, "parameter_groups", None)
    params = groups(cfg.lr) if groups is not None else policy.parameters()
    return opt_cls(params, lr=cfg.lr, betas=tuple(cfg.betas), **extra)


def check_finite(step: int, loss: torch.Tensor, policy, run_dir) -> None:
    """Raise FloatingPointError if the loss or any gradient is NaN or infinite (before the
    optimizer applies it, so nothing of this step is written)."""
    grads = [p.grad for p in policy.parameters() if p.grad is not None]
    finite = bool(torch.isfinite(loss.detach()).all())
    if finite and grads:
        finite = bool(torch.isfinite(torch.stack(torch._foreach_norm(grads))).all())
    if finite:
        return
    kept = ""
    if run_dir is not None and checkpoint_steps(run_dir):
        kept = f"; the last good checkpoint (step {max(checkpoint_steps(run_dir))}) in {run_dir} is kept"
    what = "loss" if not bool(torch.isfinite(loss.detach()).all()) else "gradient"
    raise FloatingPointError(
        f"non-finite {what} at step {step} (loss {float(loss.detach())}); training stopped "
        f"before that step was applied{kept}. Check the data and the learning rate."
    )


def _distributed(policy, device):
    """(rank, world size, device, whether this call created the process group)."""
    created = False
    env_world = int(os.environ.get("WORLD_SIZE", "1"))
    local = int(os.environ.get("LOCAL_RANK", "0"))
    if device is None:
        device = "cuda" if env_world > 1 and torch.cuda.is_available() else next(policy.parameters()).device
    device = torch.device(device)
    if device.type == "cuda" and device.index is None:
        device = torch.device("cuda", local if env_world > 1 else torch.cuda.current_device())
    if device.type == "cuda":
        torch.cuda.set_device(device)
    if not dist.is_initialized() and env_world > 1 and "RANK" in os.environ:
        dist.init_process_group("nccl" if device.type == "cuda" else "gloo")
        created = True
    if not dist.is_initialized():
        return 0, 1, device, created
    return dist.get_rank(), dist.get_world_size(), device, created


def _shard(batch, rank, world, batch_size, device):
    """This rank's contiguous slice of every tensor (all of it in one process), on `device`."""
    per = batch_size // world
    out = {}
    for k, v in batch.items():
        if v.shape[0] != batch_size:
            raise ValueError(
                f"sample_batch returned {k!r} with first dim {v.shape[0]}, not the batch size {batch_size}"
            )
        out[k] = v[rank * per : (rank + 1) * per].to(device, non_blocking=True)
    return out


def _means(accum, world, device):
    """Per-key means since the last log row, averaged over ranks ("loss" first)."""
    n = accum.get("n", 1.0)
    keys = sorted((k for k in accum if k != "n"), key=lambda k: (k != "loss", k))
    values = torch.tensor([accum[k] / n for k in keys], dtype=torch.float64)
    if world > 1:
        on = device if dist.get_backend() == "nccl" else torch.device("cpu")
        values = values.to(on)
        dist.all_reduce(values)
        values = values.cpu() / world
    return {k: float(v) for k, v in zip(keys, values)}


def _rewrite_log(path: Path, rows) -> None:
    """log.csv as the rows up to the resumed checkpoint (drops rows logged after it)."""
    path.unlink(missing_ok=True)
    for row in rows:
        append_csv(path, row)


def _tensorboard(log_dir, purge_step):
    try:
        from torch.utils.tensorboard import SummaryWriter
    except ImportError:
        warnings.warn("tensorboard=True but tensorboard is not installed; logging to log.csv only", stacklevel=3)
        return None
    return SummaryWriter(str(log_dir), purge_step=purge_step)


def trained_config(policy) -> dict | None:
    """The policy's config (or a config itself) without its acting fields: what a resumed run must share."""
    config = policy if hasattr(policy, "to_dict") else getattr(policy, "config", None)
    if config is None or not hasattr(config, "to_dict"):
        return None
    return {k: v for k, v in json.loads(json.dumps(config.to_dict())).items() if k != "acting"}


def default_config(policy) -> dict | None:
    """`trained_config` of a fresh config of the policy's class: what fields missing from an
    older checkpoint stood for."""
    config = getattr(policy, "config", None)
    return trained_config(type(config)()) if config is not None and hasattr(config, "to_dict") else None


def check_same_config(run_dir: Path, model_config: dict | None, defaults: dict | None = None) -> None:
    """Refuse to resume a run of another model config (say another loss), which would silently
    continue the old model under the new config's name. Fields the checkpoint lacks (added to
    the library since) count as their `defaults`. Runs saved before checkpoints recorded
    their config cannot be checked."""
    try:
        saved = json.loads((Path(run_dir) / STATE_NAME).read_text()).get("model_config")
    except (OSError, ValueError):
        return  # no checkpoint (a fresh run); a corrupt one is reported by load_training_state
    if saved is None or model_config is None:
        return
    # Older runs: acting fields sat at the top level, and fields since removed are dropped
    # where they hold the one value this version implements (else they show in the diff).
    saved = {
        k: v
        for k, v in {**(defaults or {}), **saved}.items()
        if k not in ACTING_FIELDS and not (k in REMOVED_FIELDS and v == REMOVED_FIELDS[k])
    }
    if saved == model_config:
        return
    diff = {
        k: (saved.get(k), model_config.get(k))
        for k in sorted(set(saved) | set(model_config))
        if saved.get(k) != model_config.get(k)
    }
    raise ValueError(
        f"{run_dir} holds a run of another model config (checkpoint, this policy): {diff}; resume "
        "it with its own config, or train this one in another run_dir"
    )
