"""A TD3 run on disk: its checkpoints (`fit`'s format), its start or resume from them, and
the record of its sessions (run.json)."""

from __future__ import annotations

import json
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np
import torch

from maskdp_envs.tasks import task_spec
from maskdp_zoo.experts.export import Exporter
from maskdp_zoo.experts.td3 import TD3Agent, TD3Config
from maskdp_zoo.fileio import atomic_write_text, cut_csv, read_csv, read_json_record
from maskdp_zoo.training.checkpoint import read_training_state, remove_stale_temporaries, save_state

CHECKPOINT_FORMAT = 1


def save_checkpoint(run_dir: Path, agent: TD3Agent, scalars: dict, keep: int = 2, extra: dict | None = None) -> None:
    """The run's state at `scalars["step"]`, in the checkpoint format `fit` uses (see
    `maskdp_zoo.training.checkpoint`): the last `keep` are kept, each sha256-verified.
    `extra` tensors (an explorer's RND) are saved beside the agent's."""
    meta = {"format": CHECKPOINT_FORMAT, **scalars, **agent.state_scalars()}
    save_state(run_dir, int(scalars["step"]), {**agent.state_tensors(), **(extra or {})}, meta, keep=keep)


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


def _merge_config(saved: dict, overrides: dict, log: Callable[[str], None]) -> TD3Config:
    cfg = TD3Config.from_dict(saved)
    for k, v in overrides.items():
        if v is None:
            continue
        old = getattr(cfg, k)
        new = tuple(v) if k == "hidden_sizes" else v
        if k == "hidden_sizes" and tuple(old) != tuple(new):
            raise ValueError(f"checkpoint was trained with hidden_sizes={list(old)}; cannot resume with {list(new)}")
        if k == "intrinsic" and old != new:  # an explorer and a task learner are different runs
            raise ValueError(
                f"checkpoint was trained with intrinsic={old!r}; cannot resume with {new!r} "
                "(train it in another --run-dir)"
            )
        if old != new:
            log(f"note: {k} = {new} (checkpoint had {old})")
            setattr(cfg, k, new)
    return cfg.check()


@dataclass
class RunState:
    """What the loop carries between steps, restored from a checkpoint on resume."""

    agent: TD3Agent
    cfg: TD3Config
    rng: np.random.Generator
    seed: int
    step: int = 0
    episodes: int = 0
    wall_before: float = 0.0
    last_eval: tuple[float, float] | None = None
    resumed: bool = False
    tensors: dict | None = None  # the checkpoint's tensors, for what the agent does not hold (RND)


def start(run, overrides: dict, exporter: Exporter, log) -> tuple[RunState, dict | None]:
    """A fresh run, or the run in `run.run_dir` restored from its newest readable checkpoint.
    Returns it and the checkpoint's scalars (None for a fresh run)."""
    spec = task_spec(run.domain, run.task)
    run_dir = Path(run.run_dir)
    if run_dir.is_dir():
        remove_stale_temporaries(run_dir)  # what a kill in the middle of a write left
    ckpt = load_checkpoint(run_dir)
    if ckpt is None:
        leftovers = [p.name for p in (run_dir / "eval.csv", run_dir / "metrics.csv") if p.exists()]
        if leftovers and not stopped_before_checkpoint(run):
            raise ValueError(
                f"{run_dir} has logs ({', '.join(leftovers)}) but no checkpoint.json, and is not a run of "
                f"{run.domain}-{run.task} with seed {run.seed} stopped before its first checkpoint (step "
                f"{run.checkpoint_every}); remove the directory or choose another --run-dir"
            )
        if leftovers:  # the same run, stopped before its first checkpoint: it starts again
            log(f"{run_dir}: stopped before its first checkpoint; starting again from step 0")
            for name in ("eval.csv", "metrics.csv", "run.json"):
                (run_dir / name).unlink(missing_ok=True)
        cfg = TD3Config(
            **{k: (tuple(v) if k == "hidden_sizes" else v) for k, v in overrides.items() if v is not None}
        ).check()
        agent = TD3Agent(spec.obs_dim, spec.action_dim, cfg, seed=run.seed)
        return RunState(agent, cfg, np.random.default_rng(run.seed), run.seed), None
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
    for name in ("eval.csv", "metrics.csv"):  # rows past the checkpoint are logged again from it
        cut_csv(run_dir / name, int(meta["step"]))
    rng = np.random.default_rng()
    rng.bit_generator.state = meta["numpy_rng"]
    exporter.restore(meta)
    state = RunState(
        agent,
        cfg,
        rng,
        seed,
        step=int(meta["step"]),
        episodes=int(meta["episodes"]),
        wall_before=float(meta["wall_time_s"]),
        last_eval=tuple(meta["last_eval"]) if meta.get("last_eval") else None,
        resumed=True,
        tensors=tensors,
    )
    return state, meta


def run_record(run_dir) -> dict:
    """The run's run.json: its task, seed and sessions ({} if it has none yet)."""
    return read_json_record(Path(run_dir) / "run.json", "the run's sessions")


def sessions(run_dir) -> list[dict]:
    """The sessions run.json records (none if it is missing)."""
    return run_record(run_dir).get("sessions", [])


def run_seed(run_dir, seed: int) -> int:
    """The seed a run in `run_dir` trains with: the one its run.json records (a resume keeps
    it), else `seed` for a fresh run."""
    return int(run_record(run_dir).get("seed", seed))


def stopped_before_checkpoint(run) -> bool:
    """Whether `run.run_dir` holds this run stopped before its first checkpoint, which a fresh
    start replays step for step: its run.json has the same task and seed and only sessions
    that started at step 0, and its logs end before `run.checkpoint_every` (logs past it mean
    checkpoints that are gone, not a run that never made one)."""
    run_dir = Path(run.run_dir)
    info = run_record(run_dir)
    if not info:
        return False
    if (info.get("domain"), info.get("task"), info.get("seed")) != (run.domain, run.task, run.seed):
        return False
    if any(int(s.get("start_step", 0)) != 0 for s in info.get("sessions", [])):
        return False
    logged = [int(float(r["step"])) for name in ("eval.csv", "metrics.csv") for r in read_csv(run_dir / name)]
    return max(logged, default=0) < int(run.checkpoint_every)


def already_done(run, state: RunState, meta: dict | None, log) -> bool:
    if meta is None:
        return False
    target = meta.get("target_return")
    if meta.get("stopped") == "target" and run.stop_at_return is not None and target is not None:
        if float(target) >= run.stop_at_return:
            log(f"{run.run_dir}: already reached the target return ({target}) at step {state.step}; nothing to do")
            return True
    if state.step >= run.steps:
        log(f"{run.run_dir}: checkpoint is at step {state.step} >= --steps {run.steps}; nothing to do")
        return True
    return False


def record_session(run, state: RunState) -> str:
    """Append this session to run.json; returns the run's first command (for the card)."""
    path = Path(run.run_dir) / "run.json"
    info = run_record(run.run_dir) or {"domain": run.domain, "task": run.task, "seed": state.seed, "sessions": []}
    info["sessions"].append(
        {
            "start_step": state.step,
            "target_steps": run.steps,
            "command": run.command,
            "started": time.strftime("%Y-%m-%d %H:%M:%S"),
            "threads": run.threads,
        }
    )
    atomic_write_text(path, json.dumps(info, indent=1) + "\n")
    return info["sessions"][0]["command"]


def export_meta(run, state: RunState, wall: float, first_command: str, eval_seed: int) -> dict:
    """The config.json fields of the actor exported at this evaluation."""
    mean, std = state.last_eval
    return {
        "domain": run.domain,
        "task": run.task,
        "train_steps": int(state.step),
        "wall_time_s": round(wall, 1),
        "seed": state.seed,
        "threads": run.threads,
        "eval_mean_return": round(float(mean), 3),
        "eval_std_return": round(float(std), 3),
        "eval_episodes": state.cfg.eval_episodes,
        "eval_seed": eval_seed,
        "eval_kind": "periodic",
        "periodic_eval_episodes": state.cfg.eval_episodes,
        "algo": "td3",
        "hyperparameters": state.cfg.to_dict(),
        "train_command": first_command,
    }


def checkpoint(run, state: RunState, episodes: int, wall: float, exporter: Exporter, rnd=None, **stop) -> None:
    spec = task_spec(run.domain, run.task)
    scalars = {
        "step": state.step,
        "episodes": episodes,
        "wall_time_s": round(wall, 3),
        "domain": run.domain,
        "task": run.task,
        "obs_dim": spec.obs_dim,
        "action_dim": spec.action_dim,
        "seed": state.seed,
        "td3": state.cfg.to_dict(),
        "numpy_rng": state.rng.bit_generator.state,
        "last_eval": list(state.last_eval) if state.last_eval else None,
        "stopped": stop.get("stopped"),
        "target_return": stop.get("target_return"),
        **exporter.state(),
    }
    save_checkpoint(Path(run.run_dir), state.agent, scalars, extra=None if rnd is None else rnd.state_tensors())
