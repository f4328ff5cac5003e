"""Evaluating and exporting TD3 experts: deterministic evaluation episodes, the exported
actor (fp32 weights + config.json), fp16 snapshots, the model card, and re-measurement."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Callable

import numpy as np
import torch

from maskdp_envs import stack
from maskdp_envs.tasks import task_spec
from maskdp_zoo.experts.actor import CONFIG_FILE, MODEL_TYPE, WEIGHTS_FILE, ExpertActor
from maskdp_zoo.experts.card import FINAL_SEED, measure_command, write_model_card  # noqa: F401 - re-exported
from maskdp_zoo.experts.td3 import Actor
from maskdp_zoo.fileio import atomic_write, atomic_write_text
from maskdp_zoo.hub import write_manifest

# ---------------------------------------------------------------------------- small io


def _atomic_save_tensors(tensors: dict[str, torch.Tensor], path: Path, metadata: dict | None = None) -> None:
    from safetensors.torch import save_file

    atomic_write(path, lambda tmp: save_file({k: v.contiguous() for k, v in tensors.items()}, tmp, metadata=metadata))


# -------------------------------------------------------------------------- evaluation


def task_returns(
    policy: Callable[[np.ndarray], np.ndarray],
    domain: str,
    task: str,
    episodes: int,
    seed: int,
    max_steps: int = 1000,
    env=None,
    starts: list | None = None,
) -> np.ndarray:
    """Undiscounted returns of `episodes` episodes of a deterministic policy; episode j
    starts from `reset(seed=seed + j)` and lasts until truncation or `max_steps` steps.
    A list passed as `starts` receives each episode's first observation."""
    from maskdp_envs.base import DMControlEnv

    own = env is None
    env = env or DMControlEnv(domain, task)
    returns = np.zeros(int(episodes))
    try:
        for j in range(int(episodes)):
            obs, _ = env.reset(seed=int(seed) + j)
            if starts is not None:
                starts.append(obs)
            for _ in range(int(max_steps)):
                obs, reward, terminated, truncated, _ = env.step(policy(obs))
                returns[j] += reward
                if terminated or truncated:
                    break
    finally:
        if own:
            env.close()
    return returns


# ------------------------------------------------------------------------------ export


def export_actor(actor: Actor, out_dir: Path, meta: dict) -> None:
    """Write `<out_dir>/model.safetensors` (fp32) and `<out_dir>/config.json`."""
    out_dir.mkdir(parents=True, exist_ok=True)
    tensors = {k: v.detach().to(torch.float32).clone() for k, v in actor.state_dict().items()}
    _atomic_save_tensors(tensors, out_dir / WEIGHTS_FILE, metadata={"model_type": MODEL_TYPE})
    config = {
        "model_type": MODEL_TYPE,
        "obs_dim": actor.obs_dim,
        "action_dim": actor.action_dim,
        "hidden_sizes": list(actor.hidden_sizes),
        "activation": "relu",
        "output_activation": "tanh",
        **meta,
    }
    atomic_write_text(out_dir / CONFIG_FILE, json.dumps(config, indent=2) + "\n")
    write_manifest(out_dir)


def save_snapshot(actor: Actor, export_dir: Path, step: int, eval_mean: float | None) -> dict:
    snap_dir = export_dir / "snapshots"
    snap_dir.mkdir(parents=True, exist_ok=True)
    name = f"actor-step{step}.safetensors"
    tensors = {k: v.detach().to(torch.float16).clone() for k, v in actor.state_dict().items()}
    _atomic_save_tensors(tensors, snap_dir / name, metadata={"model_type": MODEL_TYPE, "step": str(step)})
    write_manifest(export_dir)
    return {
        "step": int(step),
        "file": f"snapshots/{name}",
        "dtype": "float16",
        "eval_mean_return": None if eval_mean is None else round(float(eval_mean), 3),
    }


def measure_export(
    export_dir: str | Path,
    episodes: int = 10,
    seed: int = FINAL_SEED,
    expect_task: tuple[str, str] | None = None,
    record: bool = True,
    starts: list | None = None,
) -> np.ndarray:
    """Evaluate an exported expert for `episodes` deterministic full-length episodes and, if
    `record`, record the result in its config.json (eval_*) and rewrite its model card.
    `starts` (a list), if given, receives each episode's first observation."""
    export_dir = Path(export_dir)
    expert = ExpertActor.from_dir(export_dir)
    c = expert.config
    if "domain" not in c or "task" not in c:
        raise ValueError(f"{export_dir / CONFIG_FILE} lacks domain/task")
    spec = task_spec(c["domain"], c["task"])
    if expect_task is not None and tuple(expect_task) != (c["domain"], c["task"]):
        raise ValueError(f"{export_dir} holds an expert for {spec.name}, not {expect_task[0]}-{expect_task[1]}")
    if (spec.obs_dim, spec.action_dim) != (expert.obs_dim, expert.action_dim):
        raise ValueError(
            f"{export_dir}: actor sizes ({expert.obs_dim}, {expert.action_dim}) do not match "
            f"{spec.name} ({spec.obs_dim}, {spec.action_dim})"
        )
    starts = [] if starts is None else starts
    returns = task_returns(expert.act, c["domain"], c["task"], episodes, seed, starts=starts)
    if not record:
        return returns
    c.pop("eval_by_start", None)
    if c["domain"] == "quadruped":  # its random starts include upside-down ones: report both kinds
        c["eval_by_start"] = by_orientation(returns, starts)
    c.update(
        eval_mean_return=round(float(returns.mean()), 3),
        eval_std_return=round(float(returns.std()), 3),
        eval_episodes=int(episodes),
        eval_seed=int(seed),
        eval_kind="final",
        eval_returns=[round(float(r), 3) for r in returns],
        eval_command=measure_command(export_dir, episodes, seed),
        eval_stack=stack.current(),
    )
    atomic_write_text(export_dir / CONFIG_FILE, json.dumps(c, indent=2) + "\n")
    write_manifest(export_dir)
    write_model_card(export_dir)
    return returns


QUADRUPED_UPRIGHT = 47  # index of torso_upright (the torso z-axis' vertical component) in its observation


def by_orientation(returns: np.ndarray, starts: list) -> dict:
    """Quadruped returns split by how each episode started: upright (torso_upright > 0) or
    upside down (<= 0), each with its episode count and mean return."""
    upright = np.array([float(o[QUADRUPED_UPRIGHT]) > 0.0 for o in starts])
    out = {}
    for name, rows in (("upright", upright), ("upside_down", ~upright)):
        r = returns[rows]
        out[name] = {"episodes": int(rows.sum()), "mean_return": round(float(r.mean()), 3) if r.size else None}
    return out


# ------------------------------------------------------------------------ the run's export


class Exporter:
    """What a training run exports to `export_dir` as it goes: the best actor by periodic
    evaluation (model.safetensors + config.json), the latest one (latest/), fp16 snapshots at
    chosen steps, the training curve and the model card. Its state (the best evaluation and
    the snapshot list) travels in the run's checkpoints (`state` / `restore`)."""

    def __init__(self, export_dir: str | Path):
        self.dir = Path(export_dir)
        self.best_mean, self.best_step = -np.inf, None
        self.snapshots: list[dict] = []

    def state(self) -> dict:
        best = None if self.best_mean == -np.inf else float(self.best_mean)
        return {"best_eval_mean": best, "best_eval_step": self.best_step, "snapshots": self.snapshots}

    def restore(self, meta: dict) -> None:
        self.best_mean = -np.inf if meta.get("best_eval_mean") is None else float(meta["best_eval_mean"])
        self.best_step = meta.get("best_eval_step")
        # the snapshots this export folder holds (a resume may export elsewhere than before)
        self.snapshots = [s for s in meta.get("snapshots", []) if (self.dir / s["file"]).exists()]

    def snapshot(self, actor: Actor, step: int, eval_mean: float | None) -> None:
        self.snapshots = sorted(
            [s for s in self.snapshots if s["step"] != step] + [save_snapshot(actor, self.dir, step, eval_mean)],
            key=lambda s: s["step"],
        )

    def record(self, actor: Actor, mean: float, meta: dict, curve: Path) -> None:
        """After a periodic evaluation of mean return `mean`: export the actor as the latest,
        and as the best where it beats every earlier evaluation; refresh the card."""
        meta = {**meta, "snapshots": self.snapshots}
        export_actor(actor, self.dir / "latest", meta)
        if mean > self.best_mean or not (self.dir / WEIGHTS_FILE).exists():
            self.best_mean, self.best_step = mean, meta["train_steps"]
            export_actor(actor, self.dir, meta)
        else:  # keep the best actor; refresh its snapshot list
            c = json.loads((self.dir / CONFIG_FILE).read_text())
            c["snapshots"] = self.snapshots
            atomic_write_text(self.dir / CONFIG_FILE, json.dumps(c, indent=2) + "\n")
            write_manifest(self.dir)  # config.json changed: its recorded sha256 must follow
        atomic_write(self.dir / "training_curve.csv", lambda tmp: Path(tmp).write_bytes(Path(curve).read_bytes()))
        write_model_card(self.dir)

    def promote(self, actor: Actor, mean: float, meta: dict) -> None:
        """Export `actor`, evaluated at `mean`, as the expert (it reached the run's target)."""
        export_actor(actor, self.dir, {**meta, "snapshots": self.snapshots})
        self.best_mean, self.best_step = max(self.best_mean, mean), meta["train_steps"]

    def measured(self) -> bool:
        """Whether the export holds its final measurement (not only periodic evaluations)."""
        try:
            return json.loads((self.dir / CONFIG_FILE).read_text()).get("eval_kind") == "final"
        except (OSError, ValueError):
            return False

    def finish(self, episodes: int, seed: int = FINAL_SEED) -> np.ndarray:
        """The final measurement: the best and the latest actor over `episodes` deterministic
        full-length episodes; the higher-scoring one stays the expert. Returns its returns."""
        best = measure_export(self.dir, episodes, seed)
        latest_dir = self.dir / "latest"
        if not latest_dir.exists() or _train_steps(latest_dir) == _train_steps(self.dir):
            return best
        latest = measure_export(latest_dir, episodes, seed)
        if latest.mean() <= best.mean():
            return best
        for f in (WEIGHTS_FILE, CONFIG_FILE):
            atomic_write(self.dir / f, lambda tmp, f=f: Path(tmp).write_bytes((latest_dir / f).read_bytes()))
        c = json.loads((self.dir / CONFIG_FILE).read_text())
        c["eval_command"] = measure_command(self.dir, episodes, seed)
        c["selected"] = "latest evaluation (scored higher than the best periodic evaluation in the final measurement)"
        atomic_write_text(self.dir / CONFIG_FILE, json.dumps(c, indent=2) + "\n")
        write_manifest(self.dir)
        write_model_card(self.dir)
        return latest


def _train_steps(export_dir: Path) -> int:
    return json.loads((export_dir / CONFIG_FILE).read_text())["train_steps"]
