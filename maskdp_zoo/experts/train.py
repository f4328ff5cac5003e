"""The TD3 training loop: env interaction, replay, periodic evaluation, checkpoint/resume
(evaluation and export themselves live in `experts/export.py`). `maskdp-zoo train-expert`
is its command line.

Files of a run (`run_dir`, default runs/experts/td3-<domain>-<task>):

    checkpoint.json                 scalars: step, episodes, RNG states, config (commit point)
    checkpoint-<step>.json          the same, for each of the last 2 checkpoints
    checkpoint-<step>.safetensors   tensors: actor, critics, both targets, Adam states, torch RNG
    eval.csv                        step, wall_time_s, mean_return, std_return (appended)
    metrics.csv                     step, wall_time_s, steps_per_s, critic_loss, actor_loss, q_mean
    run.json                        task, seed and the command of every session (appended)

Files of the export (`export_dir`, default checkpoints/td3-<domain>-<task>; < 1.5 MB):

    model.safetensors, config.json  the expert: best actor by evaluation, fp32
    latest/                         the actor of the latest evaluation, same format
    snapshots/actor-step<N>.safetensors  fp16 actors at the --snapshot-at steps
    training_curve.csv              a copy of eval.csv
    README.md                       the model card

Resuming: the replay buffer is not checkpointed. A resumed run first refills it by
rolling out the checkpointed policy with exploration noise for `refill_steps` steps
(not counted toward the step total), then keeps training up to `steps`; logs are appended.
Checkpoints are `fit`'s format (`maskdp_zoo.training.checkpoint`: atomic, fsynced,
sha256-verified, the last 2 kept, a damaged newest one skipped with a warning), and
SIGTERM/SIGINT make the loop write a checkpoint before it exits.
"""

from __future__ import annotations

import json
import math
import os
import shutil
import signal
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np
import torch

from maskdp_envs.tasks import check_task, task_spec
from maskdp_zoo.experts.actor import CONFIG_FILE, WEIGHTS_FILE
from maskdp_zoo.experts.export import (
    FINAL_SEED,
    export_actor,
    measure_command,
    measure_export,
    save_snapshot,
    task_returns,
    write_model_card,
)
from maskdp_zoo.experts.td3 import NStepReplay, TD3Agent, TD3Config
from maskdp_zoo.fileio import append_csv, atomic_write_text
from maskdp_zoo.training.checkpoint import read_training_state, save_state

CHECKPOINT_FORMAT = 1
EVAL_COLUMNS = ["step", "wall_time_s", "mean_return", "std_return"]
METRIC_COLUMNS = ["step", "wall_time_s", "steps_per_s", "critic_loss", "actor_loss", "q_mean"]
EVAL_SEED = 1_000_000  # periodic evaluations use seeds EVAL_SEED + j (fixed across evaluations)


def default_run_dir(domain: str, task: str) -> str:
    return f"runs/experts/td3-{domain}-{task}"


def default_export_dir(domain: str, task: str) -> str:
    return f"checkpoints/td3-{domain}-{task}"


@dataclass
class RunConfig:
    """Settings of one training run (the algorithm's hyperparameters are in TD3Config)."""

    domain: str
    task: str
    steps: int
    run_dir: str
    export_dir: str
    seed: int = 0
    threads: int = 1
    eval_every: int = 10_000
    checkpoint_every: int = 25_000
    log_every: int = 5_000
    snapshot_at: list[int] = field(default_factory=list)
    stop_at_return: float | None = None
    progress: bool = True
    command: str = ""

    def check(self) -> "RunConfig":
        check_task(self.domain, self.task)
        for name in ("steps", "threads", "eval_every", "checkpoint_every", "log_every"):
            if int(getattr(self, name)) < 1:
                raise ValueError(f"{name} must be >= 1; got {getattr(self, name)}")
        bad = [s for s in self.snapshot_at if int(s) < 1]
        if bad:
            raise ValueError(f"snapshot steps must be >= 1; got {bad}")
        self.snapshot_at = sorted({int(s) for s in self.snapshot_at})
        return self


def default_snapshots(steps: int, eval_every: int) -> list[int]:
    """Early / middle / late: 10%, 30% and 60% of the steps, on evaluation steps."""
    out = {max(eval_every, int(round(steps * f / eval_every)) * eval_every) for f in (0.1, 0.3, 0.6)}
    return sorted(s for s in out if s < steps)


# -------------------------------------------------------------------------- checkpoints


def save_checkpoint(run_dir: Path, agent: TD3Agent, scalars: dict, keep: int = 2) -> None:
    """The run's state at `scalars["step"]`, in the checkpoint format `fit` uses (see
    `maskdp_zoo.training.checkpoint`): the last `keep` are kept, each sha256-verified."""
    meta = {"format": CHECKPOINT_FORMAT, **scalars, **agent.state_scalars()}
    save_state(run_dir, int(scalars["step"]), agent.state_tensors(), meta, keep=keep)


def load_checkpoint(run_dir: Path) -> tuple[dict, dict[str, torch.Tensor]] | None:
    """(scalars, tensors) of the run's newest readable checkpoint, None if it has none;
    ValueError if every one is unreadable or inconsistent."""
    found = read_training_state(run_dir)
    if found is None:
        return None
    tensors, meta = found
    for key in ("format", "step", "domain", "task", "obs_dim", "action_dim", "td3"):
        if key not in meta:
            raise ValueError(f"checkpoint in {run_dir} is not a TD3 run's: no {key!r}")
    if meta["format"] != CHECKPOINT_FORMAT:
        raise ValueError(f"checkpoint in {run_dir} has format {meta['format']}; this code reads {CHECKPOINT_FORMAT}")
    return meta, tensors


# ------------------------------------------------------------------------------- train


@dataclass
class TrainResult:
    agent: TD3Agent
    step: int
    episodes: int
    wall_time_s: float
    stopped: str  # "steps", "target", "signal" or "already-done"
    last_eval: tuple[float, float] | None
    final_returns: np.ndarray | None


class _LineStream:
    """tqdm target for a log file: each refresh on its own line instead of carriage returns."""

    def __init__(self, stream):
        self.stream = stream

    def write(self, text: str) -> None:
        text = text.replace("\r", "\n").replace("\x1b[A", "")
        lines = [ln.rstrip() for ln in text.split("\n") if ln.strip()]
        if lines:
            self.stream.write("\n".join(lines) + "\n")

    def flush(self) -> None:
        self.stream.flush()


class _Collector:
    """Steps the training env, resets it after truncation (episode e uses seed derived from
    (seed, e)) and feeds the replay buffer."""

    def __init__(self, env, replay: NStepReplay, seed: int, episodes: int, episode_steps: int):
        self.env, self.replay, self.seed, self.episodes = env, replay, seed, episodes
        self.episode_steps = episode_steps
        self._begin()

    def _begin(self) -> None:
        self.obs, _ = self.env.reset(seed=(self.seed * 100_003 + self.episodes) % 2**31)
        self.t = 0
        self.replay.end_episode()

    def step(self, action: np.ndarray) -> None:
        next_obs, reward, terminated, truncated, _ = self.env.step(action)
        self.t += 1
        truncated = truncated or self.t >= self.episode_steps
        self.replay.add(self.obs, action, reward, next_obs, terminated, truncated)
        self.obs = next_obs
        if terminated or truncated:
            self.episodes += 1
            self._begin()


def _merge_config(saved: dict, overrides: dict, log: Callable[[str], None]) -> TD3Config:
    cfg = TD3Config.from_dict(saved)
    for k, v in overrides.items():
        if v is None:
            continue
        old = getattr(cfg, k)
        new = tuple(v) if k == "hidden_sizes" else v
        if k == "hidden_sizes" and tuple(old) != tuple(new):
            raise ValueError(f"checkpoint was trained with hidden_sizes={list(old)}; cannot resume with {list(new)}")
        if old != new:
            log(f"note: {k} = {new} (checkpoint had {old})")
            setattr(cfg, k, new)
    return cfg.check()


def train(
    run: RunConfig, overrides: dict | None = None, log: Callable[[str], None] = print, handle_signals: bool = False
) -> TrainResult:
    """Train (or resume) a TD3 expert to `run.steps` env steps; see the module docstring.

    `overrides` are TD3Config fields (None = default for a fresh run, the checkpoint's value
    on resume)."""
    run.check()
    overrides = dict(overrides or {})
    spec = task_spec(run.domain, run.task)
    torch.set_num_threads(run.threads)
    run_dir, export_dir = Path(run.run_dir), Path(run.export_dir)
    run_dir.mkdir(parents=True, exist_ok=True)

    ckpt = load_checkpoint(run_dir)
    if ckpt is None:
        leftovers = [p.name for p in (run_dir / "eval.csv", run_dir / "metrics.csv") if p.exists()]
        if leftovers:
            raise ValueError(
                f"{run_dir} has logs ({', '.join(leftovers)}) but no checkpoint.json; "
                "remove the directory or choose another --run-dir"
            )
        cfg = TD3Config(
            **{k: (tuple(v) if k == "hidden_sizes" else v) for k, v in overrides.items() if v is not None}
        ).check()
        agent = TD3Agent(spec.obs_dim, spec.action_dim, cfg, seed=run.seed)
        rng = np.random.default_rng(run.seed)
        step, episodes, wall_before = 0, 0, 0.0
        best = {"mean": -math.inf, "step": None}
        snapshots: list[dict] = []
        last_eval = None
        stopped_before = None
        seed = run.seed
    else:
        meta, tensors = ckpt
        if (meta["domain"], meta["task"]) != (run.domain, run.task):
            raise ValueError(
                f"checkpoint in {run_dir} is for {meta['domain']}-{meta['task']}, not "
                f"{run.domain}-{run.task}; choose another --run-dir"
            )
        if (meta["obs_dim"], meta["action_dim"]) != (spec.obs_dim, spec.action_dim):
            raise ValueError(
                f"checkpoint in {run_dir} has obs_dim={meta['obs_dim']}, action_dim={meta['action_dim']}; "
                f"{spec.name} has {spec.obs_dim}, {spec.action_dim}"
            )
        cfg = _merge_config(meta["td3"], overrides, log)
        seed = int(meta["seed"])
        if seed != run.seed:
            log(f"note: resuming with the checkpoint's seed {seed} (not {run.seed})")
        agent = TD3Agent(spec.obs_dim, spec.action_dim, cfg, seed=seed)
        agent.load_state(tensors, meta)
        rng = np.random.default_rng()
        rng.bit_generator.state = meta["numpy_rng"]
        step, episodes, wall_before = int(meta["step"]), int(meta["episodes"]), float(meta["wall_time_s"])
        best = {
            "mean": -math.inf if meta["best_eval_mean"] is None else float(meta["best_eval_mean"]),
            "step": meta["best_eval_step"],
        }
        snapshots = list(meta.get("snapshots", []))
        last_eval = tuple(meta["last_eval"]) if meta.get("last_eval") else None
        stopped_before = meta.get("stopped")
        if (
            stopped_before == "target"
            and run.stop_at_return is not None
            and meta.get("target_return") is not None
            and float(meta["target_return"]) >= run.stop_at_return
        ):
            log(f"{run_dir}: already reached the target return ({meta['target_return']}) at step {step}; nothing to do")
            return TrainResult(agent, step, episodes, wall_before, "already-done", last_eval, None)
        if step >= run.steps:
            log(f"{run_dir}: checkpoint is at step {step} >= --steps {run.steps}; nothing to do")
            return TrainResult(agent, step, episodes, wall_before, "already-done", last_eval, None)
        log(f"resuming {spec.name} from step {step} ({episodes} episodes, {wall_before:.0f} s of training)")

    runinfo_path = run_dir / "run.json"
    runinfo = (
        json.loads(runinfo_path.read_text())
        if runinfo_path.exists()
        else {"domain": run.domain, "task": run.task, "seed": seed, "sessions": []}
    )
    runinfo["sessions"].append(
        {
            "start_step": step,
            "target_steps": run.steps,
            "command": run.command,
            "started": time.strftime("%Y-%m-%d %H:%M:%S"),
            "threads": run.threads,
        }
    )
    atomic_write_text(runinfo_path, json.dumps(runinfo, indent=1) + "\n")
    first_command = runinfo["sessions"][0]["command"]

    from maskdp_envs.base import DMControlEnv

    env, eval_env = DMControlEnv(run.domain, run.task), DMControlEnv(run.domain, run.task)
    replay = NStepReplay(
        spec.obs_dim, spec.action_dim, min(cfg.buffer_size, run.steps + cfg.refill_steps + 10), cfg.n_step, cfg.discount
    )
    collector = _Collector(env, replay, seed, episodes, cfg.episode_steps)
    act_dim = spec.action_dim

    def explore(obs: np.ndarray) -> np.ndarray:
        a = agent.act(obs) + rng.normal(0.0, cfg.exploration_std(step), act_dim).astype(np.float32)
        return np.clip(a, -1.0, 1.0, out=a)

    if ckpt is not None and cfg.refill_steps:
        log(
            f"refilling the replay buffer: {cfg.refill_steps} steps of the checkpointed policy "
            f"(exploration noise {cfg.exploration_std(step)}); not counted as training steps"
        )
        for _ in range(cfg.refill_steps):
            collector.step(explore(collector.obs))

    stop_flag = {"sig": None}
    old_handlers = {}
    if handle_signals:

        def _on_signal(signum, frame):
            stop_flag["sig"] = signum

        for s in (signal.SIGTERM, signal.SIGINT):
            old_handlers[s] = signal.signal(s, _on_signal)

    session_start = time.time()

    def wall() -> float:
        return wall_before + time.time() - session_start

    def meta_for_export(train_steps: int, mean: float, std: float) -> dict:
        return {
            "domain": run.domain,
            "task": run.task,
            "train_steps": int(train_steps),
            "wall_time_s": round(wall(), 1),
            "seed": seed,
            "threads": run.threads,
            "eval_mean_return": round(float(mean), 3),
            "eval_std_return": round(float(std), 3),
            "eval_episodes": cfg.eval_episodes,
            "eval_seed": EVAL_SEED,
            "eval_kind": "periodic",
            "periodic_eval_episodes": cfg.eval_episodes,
            "algo": "td3",
            "hyperparameters": cfg.to_dict(),
            "train_command": first_command,
            "snapshots": snapshots,
        }

    def checkpoint(stopped: str | None = None, target_return: float | None = None) -> None:
        save_checkpoint(
            run_dir,
            agent,
            {
                "step": step,
                "episodes": collector.episodes,
                "wall_time_s": round(wall(), 3),
                "domain": run.domain,
                "task": run.task,
                "obs_dim": spec.obs_dim,
                "action_dim": spec.action_dim,
                "seed": seed,
                "td3": cfg.to_dict(),
                "numpy_rng": rng.bit_generator.state,
                "best_eval_mean": None if best["mean"] == -math.inf else best["mean"],
                "best_eval_step": best["step"],
                "last_eval": list(last_eval) if last_eval else None,
                "snapshots": snapshots,
                "stopped": stopped,
                "target_return": target_return,
            },
        )

    def final_measure() -> np.ndarray:
        """Measure best and latest for final_eval_episodes x 1000 steps; keep the higher."""
        best_r = measure_export(export_dir, cfg.final_eval_episodes, FINAL_SEED)
        latest_dir = export_dir / "latest"
        if (
            latest_dir.exists()
            and json.loads((latest_dir / CONFIG_FILE).read_text())["train_steps"]
            != json.loads((export_dir / CONFIG_FILE).read_text())["train_steps"]
        ):
            latest_r = measure_export(latest_dir, cfg.final_eval_episodes, FINAL_SEED)
            if latest_r.mean() > best_r.mean():
                for f in (WEIGHTS_FILE, CONFIG_FILE):
                    shutil.copyfile(latest_dir / f, export_dir / f".{f}.tmp")
                    os.replace(export_dir / f".{f}.tmp", export_dir / f)
                c = json.loads((export_dir / CONFIG_FILE).read_text())
                c["eval_command"] = measure_command(export_dir, cfg.final_eval_episodes, FINAL_SEED)
                c["selected"] = (
                    "latest evaluation (scored higher than the best periodic evaluation in the final measurement)"
                )
                atomic_write_text(export_dir / CONFIG_FILE, json.dumps(c, indent=2) + "\n")
                write_model_card(export_dir)
                best_r = latest_r
        return best_r

    bar = None
    if run.progress:
        from tqdm import tqdm

        tty = sys.stderr.isatty()
        bar = tqdm(
            total=run.steps,
            initial=step,
            desc=f"td3 {spec.name}",
            unit="step",
            dynamic_ncols=tty,
            mininterval=1.0 if tty else 60.0,
            smoothing=0.05,
            ascii=not tty,
            ncols=None if tty else 110,
            file=sys.stderr if tty else _LineStream(sys.stderr),
        )
    window_t, window_step = time.time(), step
    last_metrics = None
    snap_set = set(run.snapshot_at)
    stopped = "steps"
    final_returns = None
    try:
        while step < run.steps:
            if step < cfg.learning_starts and ckpt is None:
                action = rng.uniform(-1.0, 1.0, act_dim).astype(np.float32)
            else:
                action = explore(collector.obs)
            collector.step(action)
            step += 1
            if step > cfg.learning_starts or (ckpt is not None and len(replay) >= cfg.batch_size):
                m = agent.update(replay.sample(cfg.batch_size, agent.generator))
                if m is not None:
                    last_metrics = m
            if bar is not None:
                bar.update(1)

            if step % run.log_every == 0:
                now = time.time()
                sps = (step - window_step) / max(now - window_t, 1e-9)
                window_t, window_step = now, step
                append_csv(
                    run_dir / "metrics.csv",
                    {
                        "step": step,
                        "wall_time_s": round(wall(), 1),
                        "steps_per_s": round(sps, 2),
                        **(
                            {
                                "critic_loss": round(float(last_metrics["critic_loss"]), 5),
                                "actor_loss": round(float(last_metrics["actor_loss"]), 5),
                                "q_mean": round(float(last_metrics["q"]), 4),
                            }
                            if last_metrics
                            else {"critic_loss": "", "actor_loss": "", "q_mean": ""}
                        ),
                    },
                    METRIC_COLUMNS,
                )
                if bar is not None:
                    bar.set_postfix(
                        {"eval": "-" if last_eval is None else f"{last_eval[0]:.1f}", "steps/s": f"{sps:.1f}"},
                        refresh=False,
                    )

            evaluated = None
            if step % run.eval_every == 0 or step == run.steps:
                r = task_returns(
                    agent.act, run.domain, run.task, cfg.eval_episodes, EVAL_SEED, cfg.episode_steps, env=eval_env
                )
                last_eval = (float(r.mean()), float(r.std()))
                evaluated = last_eval[0]
                append_csv(
                    run_dir / "eval.csv",
                    {
                        "step": step,
                        "wall_time_s": round(wall(), 1),
                        "mean_return": round(last_eval[0], 3),
                        "std_return": round(last_eval[1], 3),
                    },
                    EVAL_COLUMNS,
                )
                if step in snap_set:
                    snapshots = [s for s in snapshots if s["step"] != step]
                    snapshots.append(save_snapshot(agent.actor, export_dir, step, evaluated))
                    snapshots.sort(key=lambda s: s["step"])
                meta = meta_for_export(step, *last_eval)
                export_actor(agent.actor, export_dir / "latest", meta)
                if last_eval[0] > best["mean"] or not (export_dir / WEIGHTS_FILE).exists():
                    best = {"mean": last_eval[0], "step": step}
                    export_actor(agent.actor, export_dir, meta)
                else:  # keep the best actor; refresh its snapshot list
                    c = json.loads((export_dir / CONFIG_FILE).read_text())
                    c["snapshots"] = snapshots
                    atomic_write_text(export_dir / CONFIG_FILE, json.dumps(c, indent=2) + "\n")
                shutil.copyfile(run_dir / "eval.csv", export_dir / "training_curve.csv")
                write_model_card(export_dir)
                if bar is not None:
                    bar.set_postfix({"eval": f"{last_eval[0]:.1f}", "best": f"{best['mean']:.1f}"}, refresh=False)
                else:
                    log(f"step {step}: eval {last_eval[0]:.1f} ± {last_eval[1]:.1f}")
            elif step in snap_set:
                snapshots.append(save_snapshot(agent.actor, export_dir, step, None))
                snapshots.sort(key=lambda s: s["step"])

            if evaluated is not None and run.stop_at_return is not None and evaluated >= run.stop_at_return:
                # Confirm with the final protocol on this actor before stopping.
                r = task_returns(
                    agent.act, run.domain, run.task, cfg.final_eval_episodes, FINAL_SEED, 1000, env=eval_env
                )
                log(
                    f"step {step}: eval {evaluated:.1f} >= --stop-at-return {run.stop_at_return}; "
                    f"confirmation over {cfg.final_eval_episodes} x 1000 steps: {r.mean():.1f} ± {r.std():.1f}"
                )
                if r.mean() >= run.stop_at_return:
                    export_actor(agent.actor, export_dir, meta_for_export(step, *last_eval))
                    best = {"mean": max(best["mean"], evaluated), "step": step}
                    final_returns = measure_export(export_dir, cfg.final_eval_episodes, FINAL_SEED)
                    checkpoint("target", float(final_returns.mean()))
                    stopped = "target"
                    break

            if step % run.checkpoint_every == 0 and step < run.steps:
                checkpoint()
            if stop_flag["sig"] is not None:
                checkpoint()
                stopped = "signal"
                log(f"signal {stop_flag['sig']}: checkpoint written at step {step}; rerun the same command to resume")
                break
    finally:
        if bar is not None:
            bar.close()
        for s, h in old_handlers.items():
            signal.signal(s, h)
        env.close()
        eval_env.close()

    if stopped == "steps":
        checkpoint("steps")
        final_returns = final_measure()
        log(
            f"{spec.name}: {step} steps; final {cfg.final_eval_episodes}-episode return "
            f"{final_returns.mean():.1f} ± {final_returns.std():.1f}  ({wall():.0f} s of training)"
        )
    return TrainResult(agent, step, collector.episodes, wall(), stopped, last_eval, final_returns)
