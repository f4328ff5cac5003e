"""Train one zoo model: a domain's multi-task near-expert data, one config scale, one budget.

Every model of a domain gets the same data (all its tasks' near-expert datasets), the same
number of steps and the same batch size, so the comparison is fair. Training resumes from
`runs/zoo/<name>/`; the result is exported (fp16 weights, config.json, model card) to
`checkpoints/<name>/`.
"""

from __future__ import annotations

import json
import platform
import time
from pathlib import Path

import torch

from maskdp_envs import kernels, stack
from maskdp_envs.tasks import TASKS, task_spec
from maskdp_zoo.data import TrajectoryDataset
from maskdp_zoo.data.recipes import build_dataset, dataset_dir
from maskdp_zoo.fileio import atomic_write_text, sha256
from maskdp_zoo.hub import bundled_dir
from maskdp_zoo.models.configs import ACTING_FIELDS, CONFIGS, ZOO_STEPS, preset  # noqa: F401 - ZOO_STEPS re-exported
from maskdp_zoo.policies import POLICY_CLASSES
from maskdp_zoo.zoo.cards import NOT_MEASURED, render_card

MODEL_TYPES = ("maskdp", "goal-mlp", "goal-gpt", "gpt")


PRETRAINING_DATA = ("near-expert", "mixed", "mixed-v2")
SIZES = {"zoo": "small", "large": "large"}  # the paper's names for 3 and 5 attention layers


def zoo_name(model_type: str, domain: str, data: str = "near-expert", scale: str = "zoo") -> str:
    """`maskdp-walker` for models of the zoo's near-expert data (any scale); models of other
    data carry it and their size in the name, e.g. `maskdp-mixed-large-walker`."""
    if data == "near-expert":
        return f"{model_type}-{domain}"
    return f"{model_type}-{data}-{SIZES.get(scale, scale)}-{domain}"


def domain_dataset(
    domain: str, root=None, episodes: int | None = None, build: bool = True, data: str = "near-expert"
) -> TrajectoryDataset:
    dirs = domain_data_dirs(domain, root, episodes, build, data)
    return TrajectoryDataset.from_directories(dirs, names=[f"{domain}-{t}" for t in TASKS[domain]])


def domain_data_dirs(
    domain: str, root=None, episodes: int | None = None, build: bool = True, data: str = "near-expert"
) -> list[Path]:
    """The domain's per-task dataset directories, each built first where missing (`build`)."""
    if data not in PRETRAINING_DATA:
        raise ValueError(f"pretraining data must be one of {PRETRAINING_DATA}; got {data!r}")
    dirs = []
    for task in TASKS[domain]:
        d = dataset_dir(domain, task, data, root)
        if not (d / "metadata.json").exists():
            if not build:
                raise FileNotFoundError(
                    f"{d} is missing; build it with `maskdp-zoo collect --task {domain}-{task} --dataset {data}`"
                )
            build_dataset(domain, task, data, episodes=episodes, root=root)
        dirs.append(d)
    return dirs


def data_identity(domain: str, root=None, data: str = "near-expert") -> dict[str, str]:
    """What a model was trained on, as its training.json records it: the sha256 of each task's
    dataset metadata.json, which names the expert and its return, the seeds, the episode count
    and the software stack. A dataset rebuilt on another expert changes it; a deterministic
    rebuild on the same one does not."""
    return {f"{domain}-{t}": sha256(dataset_dir(domain, t, data, root) / "metadata.json") for t in TASKS[domain]}


def train_zoo_model(
    model_type: str,
    domain: str,
    steps: int,
    batch_size: int,
    lr: float,
    seed: int = 0,
    scale: str = "zoo",
    data_root=None,
    episodes: int | None = None,
    run_root="runs/zoo",
    export_root=None,
    progress: bool = True,
    device=None,
    snapshot_at=(),
    data: str = "near-expert",
    **config_fields,
) -> Path:
    if model_type not in MODEL_TYPES:
        raise ValueError(f"unknown model type {model_type!r}; expected one of {MODEL_TYPES}")
    spec = task_spec(domain, TASKS[domain][0])
    name = zoo_name(model_type, domain, data, scale)
    dataset = domain_dataset(domain, data_root, episodes, data=data)
    cfg = preset(model_type, scale, obs_dim=spec.obs_dim, action_dim=spec.action_dim, domain=domain, **config_fields)
    out = Path(export_root) if export_root else bundled_dir() / name
    recipe = dict(steps=steps, batch_size=batch_size, lr=lr, seed=seed, scale=scale)
    trained_on = data_identity(domain, data_root, data)
    if already_exported(out, cfg.to_dict(), data=trained_on, **recipe):
        print(f"{name}: {out} already holds this config trained with this recipe on this data; kept (with its card)")
        return out
    run_dir = Path(run_root) / name
    check_recipe_of_run(run_dir, batch_size=batch_size, lr=lr, seed=seed)
    seeded_init = initial_weights_seeded(run_dir, seed)
    torch.manual_seed(seed)  # the initial weights too depend only on the seed (torch seeds itself randomly)
    policy = POLICY_CLASSES[model_type](cfg)
    t0 = time.time()
    result = policy.fit(
        dataset,
        steps=steps,
        batch_size=batch_size,
        lr=lr,
        seed=seed,
        run_dir=run_dir,
        progress=progress,
        device=device,
        snapshot_at=snapshot_at,
    )
    wall = time.time() - t0
    policy.to("cpu")  # exported weights live on the CPU, wherever they were trained
    policy.save_dtype = torch.float16
    final = result["history"][-1] if result["history"] else {}
    policy.model_card = model_card(
        name, policy, dataset, steps, batch_size, lr, seed, scale, final, wall, device, seeded_init, data
    )
    policy.save_pretrained(out)
    render_card(out)  # results measured on these very weights (an unchanged re-export) stay on the card
    atomic_write_text(
        out / "training.json",
        json.dumps(
            {
                "steps": steps,
                "batch_size": batch_size,
                "lr": lr,
                "seed": seed,
                "scale": scale,
                "wall_time_s_this_call": round(wall, 1),
                "wall_time_s_total": round(final.get("wall_time_s", wall), 1),
                "final_log": final,
                "machine": platform.machine(),
                "threads": torch.get_num_threads(),
                "device": str(device or "cpu"),
                "initial_weights_seeded": seeded_init,
                "episodes": len(dataset),
                "env_steps": dataset.num_steps,
                "tasks": dataset.task_names,
                "data": trained_on,
            },
            indent=2,
        )
        + "\n",
    )
    return out


def check_recipe_of_run(run_dir: Path, **recipe) -> None:
    """Refuse to continue a run begun with another batch size, learning rate or seed: the
    export's training.json and card record the recipe, and would claim one the weights were
    not (or not only) trained with."""
    state = run_dir / "checkpoint.json"
    if not state.exists():
        return
    try:
        trained = json.loads(state.read_text())["train_args"]
    except (OSError, ValueError, KeyError, TypeError):
        return  # an unreadable newest state: fit falls back to an older checkpoint or says what is wrong
    changed = {k: (trained.get(k), v) for k, v in recipe.items() if trained.get(k) != v}
    if changed:
        raise ValueError(
            f"{run_dir} was trained with another recipe (run, this call): {changed}; the export would record "
            "arguments its weights were not trained with. Use another --run-root, or the run's own arguments"
        )


def initial_weights_seeded(run_dir: Path, seed: int) -> bool:
    """Whether the run in `run_dir` drew its initial weights from `seed`. A fresh run records
    that in `init.json`; a run resumed without one began before `train-zoo` seeded torch, so its
    initial weights were not seeded."""
    marker = run_dir / "init.json"
    if not (run_dir / "checkpoint.json").exists():  # a fresh run: this call draws the initial weights
        run_dir.mkdir(parents=True, exist_ok=True)
        atomic_write_text(marker, json.dumps({"initial_weights_seed": seed}) + "\n")
        return True
    try:
        return json.loads(marker.read_text())["initial_weights_seed"] == seed
    except (OSError, ValueError, KeyError):
        return False


def already_exported(out: Path, config: dict, *, data: dict, **recipe) -> bool:
    """True when `out` holds a finished export of this config (acting fields aside, and
    fields added since with their defaults) and recipe, so that rerunning a queue does not
    rewrite a card whose results were measured since. `data` is `data_identity` of the data
    at hand: an export whose training.json records other data, or none, is trained again,
    since its data may have been rebuilt since (on a new expert, say)."""
    try:
        training = json.loads((out / "training.json").read_text())
        exported = json.loads((out / "config.json").read_text())
    except (OSError, ValueError):
        return False
    config = json.loads(json.dumps(config))
    defaults = CONFIGS[config["model_type"]].to_dict() if config.get("model_type") in CONFIGS else {}
    exported = {**json.loads(json.dumps(defaults)), **exported}
    same_config = all(exported.get(k) == v for k, v in config.items() if k not in ("acting",) + ACTING_FIELDS)
    same_recipe = all(training.get(k) == v for k, v in recipe.items())
    return same_config and same_recipe and training.get("data") == data


def model_card(
    name,
    policy,
    dataset,
    steps,
    batch_size,
    lr,
    seed,
    scale,
    final,
    wall,
    device=None,
    seeded_init=True,
    data="near-expert",
) -> str:
    cfg = policy.config
    return "\n".join(
        [
            f"# {name}",
            "",
            f"A maskdp-zoo `{cfg.model_type}` checkpoint for the dm-control **{cfg.domain}** domain "
            f"({'multi-task' if len(dataset.task_names) > 1 else dataset.task_names[0]}).",
            "",
            "## Training",
            "",
            f"- data: {data} episodes of {', '.join(dataset.task_names)} ({len(dataset)} episodes, "
            f"{dataset.num_steps:,} steps), rebuilt by "
            f"`maskdp-zoo collect --task {cfg.domain} --dataset {data}`",
            f"- config scale `{scale}`: width {cfg.width}, context {cfg.context}, "
            f"{policy.num_parameters():,} parameters",
            f"- {steps:,} steps, batch {batch_size}, Adam lr {lr}, seed {seed}; "
            f"final loss {final.get('loss', float('nan')):.4f}",
            f"- initial weights: drawn from seed {seed}, as are the batches"
            if seeded_init
            else "- initial weights: not seeded (this run began before `train-zoo` seeded torch); the batches "
            "follow the seed, so a retrain with the command below gives a comparable model, not these exact weights",
            f"- training wall time: {final.get('wall_time_s', wall) / 60:.1f} min of training steps in all, summed "
            f"over resumed calls ({wall / 60:.1f} min for the last call, data loading and checkpoints included), on "
            + (f"{torch.get_num_threads()} CPU thread(s)" if str(device or "cpu") == "cpu" else str(device)),
            f"- command: `maskdp-zoo train-zoo --domain {cfg.domain} --model {cfg.model_type} --steps {steps} "
            f"--batch-size {batch_size} --lr {lr} --seed {seed}"
            + ("" if data == "near-expert" else f" --data {data}")
            + ("" if scale == "zoo" else f" --scale {scale}")
            + "`",
            f"- software stack: {stack.describe(stack.current())}; CPU kernels: {kernels.describe()}",
            "",
            NOT_MEASURED,
        ]
    )
