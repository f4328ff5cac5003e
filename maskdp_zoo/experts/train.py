"""The TD3 training loop, read top to bottom in `train`: act (random, then actor plus
noise), store the transition, one TD3 update per env step, and every so often log, evaluate
and checkpoint. The run's state on disk is `experts/runs.py`; evaluation, export and the
model card are `experts/export.py` and `experts/card.py`. `maskdp-zoo train-expert` is its
command line.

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

import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np
import torch

from maskdp_envs.tasks import check_task, task_spec
from maskdp_zoo.experts.export import FINAL_SEED, QUADRUPED_UPRIGHT, Exporter, measure_export, task_returns
from maskdp_zoo.experts.rnd import RND
from maskdp_zoo.experts.runs import already_done, checkpoint, export_meta, record_session, start
from maskdp_zoo.experts.td3 import NStepReplay, TD3Agent
from maskdp_zoo.fileio import append_csv
from maskdp_zoo.signals import SignalFlag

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


MAX_REDRAWS = 1000  # resets tried for a start that `train_starts` accepts


def start_filter(domain: str, train_starts: str):
    """The predicate on a reset's observation that `TD3Config.train_starts` asks for (None: any)."""
    if train_starts == "any":
        return None
    if domain != "quadruped":
        raise ValueError(f"train_starts={train_starts!r} is for quadruped (its torso_upright); got domain {domain!r}")
    return lambda obs: float(obs[QUADRUPED_UPRIGHT]) <= 0.0


class _Collector:
    """Steps the training env, resets it after truncation (episode e uses seed derived from
    (seed, e)) and feeds the replay buffer; and, given a `recorder`, every transition to it
    (`recorder.begin(e, obs, info)`, `.step(obs, action, reward, info)`, `.end()`)."""

    def __init__(
        self, env, replay: NStepReplay, seed: int, episodes: int, episode_steps: int, recorder=None, start_ok=None
    ):
        self.env, self.replay, self.seed, self.episodes = env, replay, seed, episodes
        self.episode_steps, self.recorder = episode_steps, recorder
        self.start_ok = start_ok  # None, or obs -> bool: the reset is redrawn until it holds
        self.refilling, self.refill_episodes = False, 0  # episodes that end while refilling are not counted
        self._begin()

    def _begin(self) -> None:
        base = self.seed * 100_003 + self.episodes + self.refill_episodes
        for attempt in range(MAX_REDRAWS):
            self.obs, info = self.env.reset(seed=(base + attempt * 1_000_003) % 2**31)
            if self.start_ok is None or self.start_ok(self.obs):
                break
        else:
            raise RuntimeError(f"no acceptable training start in {MAX_REDRAWS} resets from seed base {base}")
        self.t = 0
        self.replay.end_episode()
        if self.recorder is not None:
            self.recorder.begin(self.episodes, self.obs, info)

    def step(self, action: np.ndarray) -> None:
        next_obs, reward, terminated, truncated, info = self.env.step(action)
        self.t += 1
        truncated = truncated or self.t >= self.episode_steps
        self.replay.add(self.obs, action, reward, next_obs, terminated, truncated)
        if self.recorder is not None:
            self.recorder.step(next_obs, action, reward, info)
        self.obs = next_obs
        if terminated or truncated:
            if self.recorder is not None:
                self.recorder.end()
            if self.refilling:
                self.refill_episodes += 1
            else:
                self.episodes += 1
            self._begin()


def _progress_bar(run: RunConfig, step: int):
    if not run.progress:
        return None
    from tqdm import tqdm

    tty = sys.stderr.isatty()
    return tqdm(
        total=run.steps,
        initial=step,
        desc=f"td3 {run.domain}-{run.task}",
        unit="step",
        dynamic_ncols=tty,
        mininterval=1.0 if tty else 60.0,
        smoothing=0.05,
        ascii=not tty,
        ncols=None if tty else 110,
        file=sys.stderr if tty else _LineStream(sys.stderr),
    )


def _metrics_row(step: int, wall: float, sps: float, m: dict | None) -> dict:
    losses = (
        {
            "critic_loss": round(float(m["critic_loss"]), 5),
            "actor_loss": round(float(m["actor_loss"]), 5),
            "q_mean": round(float(m["q"]), 4),
        }
        if m
        else {"critic_loss": "", "actor_loss": "", "q_mean": ""}
    )
    return {"step": step, "wall_time_s": round(wall, 1), "steps_per_s": round(sps, 2), **losses}


def train(
    run: RunConfig,
    overrides: dict | None = None,
    log: Callable[[str], None] = print,
    handle_signals: bool = False,
    exporter: Exporter | None = None,
    recorder=None,
) -> TrainResult:
    """Train (or resume) a TD3 expert to `run.steps` env steps; see the module docstring.

    `overrides` are TD3Config fields (None = default for a fresh run, the checkpoint's value
    on resume). `exporter` (default: one for `run.export_dir`) receives the actor at every
    periodic evaluation; after the last step its `finish` makes the final measurement."""
    run.check()
    torch.set_num_threads(run.threads)
    run_dir = Path(run.run_dir)
    run_dir.mkdir(parents=True, exist_ok=True)
    exporter = exporter or Exporter(run.export_dir)
    state, meta = start(run, dict(overrides or {}), exporter, log)
    agent, cfg, rng = state.agent, state.cfg, state.rng
    if already_done(run, state, meta, log):
        final = None
        if meta.get("stopped") == "steps" and (exporter.dir / "config.json").exists() and not exporter.measured():
            log(f"{run.export_dir}: its final measurement was stopped part way; making it now")
            final = exporter.finish(cfg.final_eval_episodes)
        return TrainResult(agent, state.step, state.episodes, state.wall_before, "already-done", state.last_eval, final)
    if state.resumed:
        log(
            f"resuming {run.domain}-{run.task} from step {state.step} ({state.episodes} episodes, "
            f"{state.wall_before:.0f} s of training)"
        )
    first_command = record_session(run, state)

    from maskdp_envs.base import DMControlEnv

    env, eval_env = DMControlEnv(run.domain, run.task), DMControlEnv(run.domain, run.task)
    capacity = min(cfg.buffer_size, run.steps + cfg.refill_steps + 10)
    replay = NStepReplay(agent.obs_dim, agent.action_dim, capacity, cfg.n_step, cfg.discount)
    starts = start_filter(run.domain, cfg.train_starts)
    collector = _Collector(env, replay, state.seed, state.episodes, cfg.training_episode_steps(), recorder, starts)
    rnd = None
    if cfg.intrinsic == "rnd":  # an explorer: it learns from RND's reward, not the task's
        rnd = RND(agent.obs_dim, seed=state.seed)
        if state.tensors is not None:
            rnd.load_state_tensors(state.tensors)

    def explore(obs: np.ndarray) -> np.ndarray:
        noise = rng.normal(0.0, cfg.exploration_std(state.step), agent.action_dim).astype(np.float32)
        return np.clip(agent.act(obs) + noise, -1.0, 1.0)

    if state.resumed and cfg.refill_steps:  # the replay buffer is not checkpointed
        log(
            f"refilling the replay buffer: {cfg.refill_steps} steps of the checkpointed policy "
            f"(exploration noise {cfg.exploration_std(state.step)}); not counted as training steps"
        )
        collector.refilling = True
        for _ in range(cfg.refill_steps):
            collector.step(explore(collector.obs))
        collector.refilling = False

    signals = SignalFlag(handle_signals)
    session_start = time.time()

    def wall() -> float:
        return state.wall_before + time.time() - session_start

    bar = _progress_bar(run, state.step)
    window_t, window_step, last_metrics = time.time(), state.step, None
    snap_set = set(run.snapshot_at)
    stopped, final_returns = "steps", None
    try:
        while state.step < run.steps:
            # 1. act: uniform random actions until learning starts (a fresh run), then the
            #    actor plus Gaussian exploration noise
            if state.step < cfg.learning_starts and not state.resumed:
                action = rng.uniform(-1.0, 1.0, agent.action_dim).astype(np.float32)
            else:
                action = explore(collector.obs)
            collector.step(action)
            state.step += 1
            # 2. learn: one TD3 update every `update_every` env steps (default: every step)
            learning = state.step > cfg.learning_starts or (state.resumed and len(replay) >= cfg.batch_size)
            if learning and state.step % cfg.update_every == 0:
                batch = replay.sample(cfg.batch_size, agent.generator)
                if rnd is not None:  # the reward of each sampled transition, computed now
                    batch[2] = rnd.reward(batch[4])
                last_metrics = agent.update(batch) or last_metrics
            if bar is not None:
                bar.update(1)
            step = state.step
            # 3. log, evaluate and export, checkpoint
            if step % run.log_every == 0:
                sps = (step - window_step) / max(time.time() - window_t, 1e-9)
                window_t, window_step = time.time(), step
                append_csv(run_dir / "metrics.csv", _metrics_row(step, wall(), sps, last_metrics), METRIC_COLUMNS)
            evaluated = None
            if step % run.eval_every == 0 or step == run.steps:
                r = task_returns(
                    agent.act, run.domain, run.task, cfg.eval_episodes, EVAL_SEED, cfg.episode_steps, env=eval_env
                )
                state.last_eval = (float(r.mean()), float(r.std()))
                evaluated = state.last_eval[0]
                row = {
                    "step": step,
                    "wall_time_s": round(wall(), 1),
                    "mean_return": round(evaluated, 3),
                    "std_return": round(state.last_eval[1], 3),
                }
                append_csv(run_dir / "eval.csv", row, EVAL_COLUMNS)
                if step in snap_set:
                    exporter.snapshot(agent.actor, step, evaluated)
                exporter.record(
                    agent.actor,
                    evaluated,
                    export_meta(run, state, wall(), first_command, EVAL_SEED),
                    run_dir / "eval.csv",
                )
                if bar is not None:
                    bar.set_postfix({"eval": f"{evaluated:.1f}", "best": f"{exporter.best_mean:.1f}"}, refresh=False)
                else:
                    log(f"step {step}: eval {evaluated:.1f} ± {state.last_eval[1]:.1f}")
            elif step in snap_set:
                exporter.snapshot(agent.actor, step, None)
            if evaluated is not None and run.stop_at_return is not None and evaluated >= run.stop_at_return:
                # Confirm with the final protocol on this actor before stopping.
                full = task_spec(run.domain, run.task).episode_steps  # the final protocol's episode length
                r = task_returns(
                    agent.act, run.domain, run.task, cfg.final_eval_episodes, FINAL_SEED, full, env=eval_env
                )
                log(
                    f"step {step}: eval {evaluated:.1f} >= --stop-at-return {run.stop_at_return}; "
                    f"confirmation over {cfg.final_eval_episodes} x {full} steps: {r.mean():.1f} ± {r.std():.1f}"
                )
                if r.mean() >= run.stop_at_return:
                    exporter.promote(agent.actor, evaluated, export_meta(run, state, wall(), first_command, EVAL_SEED))
                    final_returns = measure_export(exporter.dir, cfg.final_eval_episodes, FINAL_SEED)
                    checkpoint(
                        run,
                        state,
                        collector.episodes,
                        wall(),
                        exporter,
                        rnd,
                        stopped="target",
                        target_return=float(final_returns.mean()),
                    )
                    stopped = "target"
                    break
            if step % run.checkpoint_every == 0 and step < run.steps:
                checkpoint(run, state, collector.episodes, wall(), exporter, rnd)
            if signals.caught is not None:
                checkpoint(run, state, collector.episodes, wall(), exporter, rnd)
                stopped = "signal"
                log(f"signal {signals.caught}: checkpoint written at step {step}; rerun the same command to resume")
                break
    finally:
        if bar is not None:
            bar.close()
        signals.restore()
        env.close()
        eval_env.close()

    if stopped == "steps":
        checkpoint(run, state, collector.episodes, wall(), exporter, rnd, stopped="steps")
        final_returns = exporter.finish(cfg.final_eval_episodes)
        log(
            f"{run.domain}-{run.task}: {state.step} steps; final {cfg.final_eval_episodes}-episode return "
            f"{final_returns.mean():.1f} ± {final_returns.std():.1f}  ({wall():.0f} s of training)"
        )
    return TrainResult(agent, state.step, collector.episodes, wall(), stopped, state.last_eval, final_returns)
