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
from maskdp_zoo.experts.targets import TARGETS
from maskdp_zoo.experts.td3 import Actor
from maskdp_zoo.fileio import atomic_write, atomic_write_text, read_csv
from maskdp_zoo.hub import write_manifest

FINAL_SEED = 0  # seeds 0..episodes-1 of the final measurement (the card's command)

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
) -> np.ndarray:
    """Undiscounted returns of `episodes` episodes of a deterministic policy; episode j
    starts from `reset(seed=seed + j)` and lasts until truncation or `max_steps` steps."""
    from maskdp_envs.base import DMControlEnv

    own = env is None
    env = env or DMControlEnv(domain, task)
    returns = np.zeros(int(episodes))
    try:
        for j in range(int(episodes)):
            obs, _ = env.reset(seed=int(seed) + j)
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


def measure_command(export_dir: str | Path, episodes: int, seed: int) -> str:
    return f"maskdp-zoo train-expert --evaluate-only --export-dir {export_dir} --episodes {episodes} --seed {seed}"


def write_model_card(export_dir: str | Path) -> Path:
    """(Re)write `<export_dir>/README.md` from its config.json and training_curve.csv."""
    export_dir = Path(export_dir)
    c = json.loads((export_dir / CONFIG_FILE).read_text())
    name = f"{c['domain']}-{c['task']}"
    final = c.get("eval_kind") == "final"
    lines = [
        f"# TD3 expert for `maskdp/{name}-v0`",
        "",
        f"A deterministic TD3 actor (MLP {' x '.join(map(str, c['hidden_sizes']))}, ReLU, tanh output) for the "
        f"dm-control task {name} (obs {c['obs_dim']} dims, action {c['action_dim']} dims in [-1, 1], "
        "1000-step episodes, action repeat 1), trained with `maskdp_zoo.experts` (our own TD3 code).",
        "",
    ]
    lines += ["## Measured return", ""]
    if final:
        lines += [
            f"**{c['eval_mean_return']:.1f} ± {c['eval_std_return']:.1f}** (mean ± std of the undiscounted "
            f"return over {c['eval_episodes']} deterministic 1000-step episodes, reset seeds "
            f"{c['eval_seed']}..{c['eval_seed'] + c['eval_episodes'] - 1}), measured with:",
            "",
            "```",
            c["eval_command"],
            "```",
            "",
        ]
        if c.get("eval_stack"):
            lines += [f"On {stack.describe(c['eval_stack'])}.", ""]
        if c.get("eval_returns"):
            lines += ["Per episode: " + ", ".join(f"{r:.1f}" for r in c["eval_returns"]) + ".", ""]
        target = TARGETS.get((c["domain"], c["task"]))
        if target is not None and c["eval_mean_return"] < target:
            lines += [
                f"**Below its target of {target}.** This is the best actor (by periodic evaluation) that the "
                "project's compute gave; see the training curve below.",
                "",
            ]
    else:
        lines += [
            "Provisional (training in progress): "
            f"{c['eval_mean_return']:.1f} ± {c['eval_std_return']:.1f} over {c['eval_episodes']} "
            "periodic-evaluation episodes. Re-measure with:",
            "",
            "```",
            measure_command(export_dir, 10, FINAL_SEED),
            "```",
            "",
        ]
    if c.get("note"):
        lines += ["## Note", "", c["note"], ""]
    lines += [
        "## Training",
        "",
        f"- train steps of this actor: {c['train_steps']} (env steps, action repeat 1)",
        f"- training wall time to that step: {c['wall_time_s']:.0f} s ({c['wall_time_s'] / 3600:.2f} h)"
        + (f", {c['threads']} CPU thread(s)" if c.get("threads") else ""),
        f"- seed: {c['seed']}",
    ]
    if c.get("train_command"):
        lines += [f"- command: `{c['train_command']}`"]
    hp = c.get("hyperparameters") or {}
    if hp:
        lines += ["- hyperparameters: " + ", ".join(f"{k}={v}" for k, v in hp.items())]
    lines += [""]
    snaps = c.get("snapshots") or []
    if snaps:
        lines += ["## Snapshots", "", "| step | file | eval mean return |", "| ---: | --- | ---: |"]
        lines += [
            f"| {s['step']} | `{s['file']}` | {'' if s['eval_mean_return'] is None else s['eval_mean_return']} |"
            for s in snaps
        ]
        lines += ["", 'Load one with `ExpertActor.from_dir(dir, weights="snapshots/actor-step<N>.safetensors")`.', ""]
    rows = read_csv(export_dir / "training_curve.csv")
    if rows:
        lines += [
            "## Training curve",
            "",
            f"Periodic evaluation ({c.get('periodic_eval_episodes', '?')} deterministic episodes, fixed seeds).",
            "",
            "| step | wall time (s) | mean return | std |",
            "| ---: | ---: | ---: | ---: |",
        ]
        lines += [
            f"| {r['step']} | {float(r['wall_time_s']):.0f} | {float(r['mean_return']):.1f} | "
            f"{float(r['std_return']):.1f} |"
            for r in rows
        ]
        lines += [""]
    lines += [
        "## Use",
        "",
        "```python",
        "from maskdp_zoo.experts import ExpertActor",
        f'expert = ExpertActor.from_dir("{export_dir}")',
        "action = expert.act(obs)  # obs: float32 [obs_dim] or [N, obs_dim]",
        "```",
        "",
    ]
    path = export_dir / "README.md"
    atomic_write_text(path, "\n".join(lines))
    return path


def measure_export(
    export_dir: str | Path, episodes: int = 10, seed: int = FINAL_SEED, expect_task: tuple[str, str] | None = None
) -> np.ndarray:
    """Evaluate an exported expert for `episodes` deterministic 1000-step episodes, record
    the result in its config.json (eval_*) and rewrite its model card."""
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
    returns = task_returns(expert.act, c["domain"], c["task"], episodes, seed)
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
