"""The model card of an exported TD3 expert, written from its config.json and training curve."""

from __future__ import annotations

import json
from pathlib import Path

from maskdp_envs import stack
from maskdp_envs.tasks import task_spec
from maskdp_zoo.experts.actor import CONFIG_FILE
from maskdp_zoo.experts.targets import TARGETS
from maskdp_zoo.fileio import atomic_write_text, read_csv

FINAL_SEED = 0  # seeds 0..episodes-1 of the final measurement (the card's command)


def measure_command(export_dir: str | Path, episodes: int, seed: int) -> str:
    return f"maskdp-zoo train-expert --evaluate-only --export-dir {export_dir} --episodes {episodes} --seed {seed}"


def write_model_card(export_dir: str | Path) -> Path:
    """(Re)write `<export_dir>/README.md` from its config.json and training_curve.csv."""
    export_dir = Path(export_dir)
    c = json.loads((export_dir / CONFIG_FILE).read_text())
    name = f"{c['domain']}-{c['task']}"
    final = c.get("eval_kind") == "final"
    steps = task_spec(c["domain"], c["task"]).episode_steps
    explorer = (c.get("hyperparameters") or {}).get("intrinsic") == "rnd"  # RND: no task reward, no target
    lines = [
        f"# {'RND explorer' if explorer else 'TD3 expert'} for `maskdp/{name}-v0`",
        "",
        f"A deterministic TD3 actor (MLP {' x '.join(map(str, c['hidden_sizes']))}, ReLU, tanh output) for the "
        f"dm-control task {name} (obs {c['obs_dim']} dims, action {c['action_dim']} dims in [-1, 1], "
        f"{steps}-step episodes, action repeat 1), trained with `maskdp_zoo.experts` (our own TD3 code)"
        + (
            " on RND's intrinsic reward alone, to explore: its task return is not what it was trained for."
            if explorer
            else "."
        ),
        "",
    ]
    lines += ["## Measured return", ""]
    if final:
        lines += [
            f"**{c['eval_mean_return']:.1f} ± {c['eval_std_return']:.1f}** (mean ± std of the undiscounted "
            f"return over {c['eval_episodes']} deterministic {steps}-step episodes, reset seeds "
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
        if c.get("eval_by_start"):
            parts = [
                f"{name.replace('_', ' ')} starts: "
                + ("none" if v["mean_return"] is None else f"{v['mean_return']:.1f} over {v['episodes']} episodes")
                for name, v in c["eval_by_start"].items()
            ]
            lines += ["By start orientation (torso_upright > 0 at reset, or not): " + "; ".join(parts) + ".", ""]
        target = None if explorer else TARGETS.get((c["domain"], c["task"]))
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
    r = c.get("righting")
    if r:
        lines += [
            f"- righting actor (`righting.safetensors`, acts while obs[{r['obs_index']}] <= {r['at_or_below']:g}): "
            f"{r.get('train_steps')} train steps, seed {r.get('seed')}"
            + (f", command `{r['train_command']}`" if r.get("train_command") else "")
        ]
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
        "",  # ruff's format (CI checks the cards' code blocks too)
        f'expert = ExpertActor.from_dir("{export_dir}")',
        "action = expert.act(obs)  # obs: float32 [obs_dim] or [N, obs_dim]",
        "```",
        "",
    ]
    path = export_dir / "README.md"
    atomic_write_text(path, "\n".join(lines))
    return path
