"""Offline RL on a domain's ``exploratory`` data: one method, task and seed per run.

Methods (every one trained by `fit` at the same batch and steps):

- ``maskdp``: the transformer actor-critic with trunks from the bundled ``maskdp-<domain>``
  encoder, attention causal, trained by offline TD3;
- ``gpt``: the same from the bundled ``gpt-<domain>`` transformer; ``gpt-mixed`` from
  ``gpt-mixed-small-<domain>``, pretrained on the domain's ``mixed`` data like
  ``maskdp-mixed-small-<domain>``, the source of ``maskdp-mixed``/``maskdp-mixed-decoder``;
- ``scratch``: MaskDP's encoder architecture at random initialisation; ``scratch-decoder``:
  its encoder and decoder (the ``maskdp-decoder`` trunks' architecture) at random;
- ``mlp-td3``, ``mlp-td3+bc``, ``mlp-bc``: the 2x256 MLP agents a user would pick instead
  (offline TD3 is ExoRL's best on such data; TD3+BC; behaviour cloning).

A run trains in ``<run_root>/<domain>-<task>/<method>/seed-<seed>/`` (`fit`'s log, checkpoints,
snapshots: training state, removable once the run is finished). Its results go to the same
path under ``results_root``: ``returns.csv``, the return of each snapshot over `episodes`
episodes (seeds `EVAL_SEED` + j), and a copy of `fit`'s ``log.csv`` once every snapshot is
evaluated. ``<results_root>/<domain>-<task>/data.json`` records the data they were measured
on (`maskdp_zoo.zoo.data_record`). Rerunning resumes training exactly and evaluates what is
missing; a run whose results are complete is not touched.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

METHODS = (
    "maskdp",
    "gpt",
    "scratch",
    "mlp-td3",
    "mlp-td3+bc",
    "mlp-bc",
    "maskdp-bidir",
    "maskdp-actor",
    "maskdp-decoder",
    "maskdp-decoder-window",
    "maskdp-decoder-actor",
    "maskdp-decoder-trunk-lr3",
    "maskdp-decoder-trunk-lr0.3",
    "maskdp-mixed",
    "maskdp-mixed-decoder",
    "maskdp-decoder-history",
    "gpt-mixed",
    "scratch-decoder",
)
# maskdp-bidir: the MaskDP trunks keep bidirectional attention (a variant of the paper's causal switch);
# maskdp-actor: only the actor's trunk starts from MaskDP's encoder, the critic's at random;
# maskdp-decoder: the trunks are MaskDP's encoder and decoder (GPT's depth), the actor reading the
# action slot MaskDP inpaints; maskdp-decoder-window: so, with the decoder over the source's full
# context, the window's steps followed by mask tokens (the query shape it was pretrained on);
# maskdp-decoder-actor: the decoder trunk for the actor only, the critic's (same shape) at random;
# maskdp-decoder-trunk-lr<x>: the decoder trunks trained at x times the heads' learning rate;
# maskdp-mixed(-decoder): as maskdp(-decoder), from the MaskDP pretrained on the domain's mixed data;
# maskdp-decoder-history: the decoder trunk, its actor also reading the actions taken at the window's earlier steps;
# gpt-mixed: as gpt, from the GPT pretrained on the domain's mixed data (the baseline for maskdp-mixed*);
# scratch-decoder: the decoder trunks' architecture (encoder, decoder, mask-token action slot) at random
TRUNK_LR_SCALES = {"maskdp-decoder-trunk-lr3": 3.0, "maskdp-decoder-trunk-lr0.3": 0.3}
MIXED_SOURCE = "maskdp-mixed-small-{domain}"  # the MaskDP of docs/scaling.md, pretrained on `mixed` data
GPT_MIXED_SOURCE = "gpt-mixed-small-{domain}"  # the GPT of the same size, data, steps, batch and seed
TRANSFORMER_LR, MLP_LR = 1e-4, 3e-4
EVAL_SEED = 500_000  # evaluation episodes start from reset seeds no dataset recipe uses


@dataclass
class FinetuneRecipe:
    steps: int = 20_000
    batch_size: int = 64
    eval_every: int = 5_000
    episodes: int = 10
    context: int = 1  # the official code's window (attn_length 1); see docs/offline_rl.md

    def check(self) -> "FinetuneRecipe":
        for k, v in asdict(self).items():
            if int(v) < 1:
                raise ValueError(f"{k} must be >= 1; got {v}")
        return self


def check_method(method: str) -> None:
    if method not in METHODS:
        raise ValueError(f"unknown offline-RL method {method!r}; expected one of {list(METHODS)}")


def make_policy(method: str, domain: str, task: str, context: int = FinetuneRecipe.context, seed: int = 0):
    """The untrained policy of `method` (heads and scratch trunks initialised from `seed`)."""
    import torch

    from maskdp_zoo.models.configs import OfflineTD3Config
    from maskdp_zoo.policies.offline import OfflineTD3

    check_method(method)
    torch.manual_seed(seed)
    if method in ("maskdp", "gpt"):
        return OfflineTD3.from_source(f"{method}-{domain}", task, domain=domain, context=context)
    if method in ("maskdp-mixed", "gpt-mixed"):
        source = MIXED_SOURCE if method == "maskdp-mixed" else GPT_MIXED_SOURCE
        return OfflineTD3.from_source(source.format(domain=domain), task, domain=domain, context=context)
    if method == "maskdp-bidir":
        return OfflineTD3.from_source(
            f"maskdp-{domain}", task, domain=domain, context=context, attention="bidirectional"
        )
    if method == "maskdp-actor":
        return OfflineTD3.from_source(f"maskdp-{domain}", task, domain=domain, context=context, pretrained="actor")
    if method.startswith("maskdp") and "decoder" in method:
        source = MIXED_SOURCE.format(domain=domain) if method == "maskdp-mixed-decoder" else f"maskdp-{domain}"
        src = json.loads(_bundled(source).read_text())
        window = src["context"] if method == "maskdp-decoder-window" else 0
        return OfflineTD3.from_source(
            source,
            task,
            domain=domain,
            context=context,
            decoder_blocks=src["decoder_depth"],
            decoder_window=window,
            pretrained="actor" if method == "maskdp-decoder-actor" else "actor+critic",
            trunk_lr_scale=TRUNK_LR_SCALES.get(method, 1.0),
            actor_reads="states+actions" if method == "maskdp-decoder-history" else "states",
        )
    if method in ("scratch", "scratch-decoder"):
        src = json.loads(_bundled(f"maskdp-{domain}").read_text())
        return OfflineTD3.from_source(
            None,
            task,
            domain=domain,
            context=context,
            width=src["width"],
            heads=src["heads"],
            depth=src["encoder_depth"],
            decoder_blocks=src["decoder_depth"] if method == "scratch-decoder" else 0,
        )
    from maskdp_envs.tasks import task_spec

    spec = task_spec(domain, task)
    objective = method.removeprefix("mlp-")
    return OfflineTD3(
        OfflineTD3Config(
            domain=domain,
            task=task,
            obs_dim=spec.obs_dim,
            action_dim=spec.action_dim,
            network="mlp",
            context=1,
            width=256,
            objective=objective,
        )
    )


def _bundled(name: str) -> Path:
    """The config.json of the bundled model a method builds on (a clear error where that
    model is not bundled, e.g. the mixed-data MaskDP outside walker)."""
    from maskdp_zoo.hub import bundled_dir, bundled_names

    path = bundled_dir() / name / "config.json"
    if not path.is_file():
        raise ValueError(
            f"this method builds on the bundled {name}, which is not bundled; "
            f"bundled MaskDP models: {[n for n in bundled_names() if n.startswith('maskdp')]}"
        )
    return path


RECIPE_FILE = "recipe.json"


def defining(method: str, recipe: FinetuneRecipe) -> dict:
    """The recipe fields that change a run's returns (an MLP's window is always one step);
    steps and eval_every only lengthen or thin the curve."""
    return {
        "batch_size": recipe.batch_size,
        "episodes": recipe.episodes,
        "context": 1 if method.startswith("mlp") else recipe.context,
    }


def check_recipe(results_dir: Path, method: str, recipe: FinetuneRecipe) -> None:
    """Refuse to extend or reuse results measured with another recipe (the results directory
    records its recipe in recipe.json), so that one results root never mixes, say, windows."""
    from maskdp_zoo.fileio import read_json_record

    stored = read_json_record(Path(results_dir) / RECIPE_FILE, "the recipe its results were measured with")
    if not stored:
        return
    wanted = defining(method, recipe)
    differ = {k: (stored.get(k), v) for k, v in wanted.items() if stored.get(k) != v}
    if differ:
        what = ", ".join(f"{k} {a} there, {b} asked" for k, (a, b) in differ.items())
        raise ValueError(
            f"{results_dir} holds results of another recipe ({what}); pass the same recipe, or another "
            "results root (--results-root) and run root (--run-root)"
        )


def run_dir_of(run_root, domain: str, task: str, method: str, seed: int) -> Path:
    return Path(run_root) / f"{domain}-{task}" / method / f"seed-{seed}"


def load_data(domain: str, task: str, data_root=None):
    from maskdp_zoo.data import TrajectoryDataset, read_episodes, read_metadata
    from maskdp_zoo.data.recipes import dataset_dir

    path = dataset_dir(domain, task, "exploratory", data_root)
    if not (path / "metadata.json").exists():
        raise FileNotFoundError(
            f"no exploratory dataset at {path}; build it with "
            f"`maskdp-zoo collect --task {domain} --dataset exploratory`"
        )
    # labelled with its task: its rewards are that task's (relabelled), and OfflineTD3 refuses another's
    return TrajectoryDataset(read_episodes(path), task_names=[f"{domain}-{task}"]), read_metadata(path)


def finetune(
    method: str,
    domain: str,
    task: str,
    seed: int = 0,
    recipe: FinetuneRecipe | None = None,
    run_root="runs/offline",
    data_root=None,
    dataset=None,
    progress: bool = True,
    results_root="results/offline",
) -> dict:
    """Train (or finish) one run and evaluate its snapshots; returns {"curve": [(step, mean,
    std)], "run_dir", "policy"}. A run whose results already hold every evaluation is left
    alone, with or without its training state; "policy" is then its final/ weights, or None
    if those are gone."""
    from maskdp_zoo.data import read_metadata
    from maskdp_zoo.data.recipes import dataset_dir
    from maskdp_zoo.evaluation.returns import episode_returns
    from maskdp_zoo.fileio import append_csv, atomic_write_text, read_csv
    from maskdp_zoo.policies.offline import OfflineTD3
    from maskdp_zoo.zoo.data_record import record_data

    recipe = (recipe or FinetuneRecipe()).check()
    check_method(method)  # before any data is read
    run_dir = run_dir_of(run_root, domain, task, method, seed)
    csv = run_dir_of(results_root, domain, task, method, seed) / "returns.csv"
    check_recipe(csv.parent, method, recipe)
    snapshots = list(range(recipe.eval_every, recipe.steps + 1, recipe.eval_every))
    done = {int(r["step"]) for r in read_csv(csv)} if csv.exists() else set()
    if done >= {0, *snapshots}:  # finished and evaluated: neither data nor a new model is needed
        final = run_dir / "final"
        policy = OfflineTD3.from_pretrained(final) if final.is_dir() else None
        meta = read_metadata(dataset_dir(domain, task, "exploratory", data_root))
        return _result(csv, run_dir, policy, meta, recipe, seed)
    if dataset is None:
        dataset, meta = load_data(domain, task, data_root)
    else:
        meta = read_metadata(dataset_dir(domain, task, "exploratory", data_root))
    policy = make_policy(method, domain, task, recipe.context, seed)  # before anything is written
    if meta:  # the data these results are measured on, kept beside them (and never mixed)
        record_data(results_root, domain, task, meta)
    csv.parent.mkdir(parents=True, exist_ok=True)  # the data is there: this root now holds this recipe
    atomic_write_text(csv.parent / RECIPE_FILE, json.dumps(defining(method, recipe), indent=1) + "\n")
    policy.fit(
        dataset,
        steps=recipe.steps,
        batch_size=recipe.batch_size,
        lr=MLP_LR if method.startswith("mlp") else TRANSFORMER_LR,
        seed=seed,
        run_dir=run_dir,
        checkpoint_every=min(recipe.eval_every, 2_500),
        snapshot_at=snapshots,
        progress=progress,
    )
    for step in [0, *snapshots]:
        if step in done:
            continue
        snap = make_policy(method, domain, task, recipe.context, seed) if step == 0 else None
        if snap is None:
            snap = OfflineTD3.from_pretrained(run_dir / "snapshots" / f"step-{step:09d}")
        elif bool((snap.state_std == 1).all()):
            snap.set_normalization(dataset.state_stats())  # as fit does before its first step
        r = episode_returns(snap, domain, task, recipe.episodes, EVAL_SEED)
        append_csv(
            csv,
            {
                "step": step,
                "mean_return": round(float(r.mean()), 2),
                "std_return": round(float(r.std()), 2),
                "returns": " ".join(f"{x:.2f}" for x in r),
            },
        )
    atomic_write_text(csv.parent / "log.csv", (run_dir / "log.csv").read_text())  # the loss curve, kept with them
    return _result(csv, run_dir, policy, meta, recipe, seed)


def _result(csv, run_dir, policy, meta, recipe, seed) -> dict:
    from maskdp_zoo.fileio import read_csv

    rows = sorted(read_csv(csv), key=lambda r: int(r["step"]))
    return {
        "curve": [(int(r["step"]), float(r["mean_return"]), float(r["std_return"])) for r in rows],
        "returns": {int(r["step"]): [float(x) for x in r["returns"].split()] for r in rows},
        "run_dir": str(run_dir),
        "policy": policy,  # None when the run was already finished and evaluated
        "data_meta": meta,
        "recipe": asdict(recipe),
        "seed": seed,
    }


def export_actor(result: dict, out_dir, command: str, episodes: int = 10) -> dict:
    """Save a finished run's policy with a model card, in fp16 where that loses nothing
    measurable: the saved weights are evaluated on the episodes of the run's own curve (seeds
    `EVAL_SEED` + j), and if their mean return is more than one standard error of the fp32
    final return away from it, the weights are saved in fp32 instead (and measured again).
    The card states which, with both returns."""
    import torch

    from maskdp_envs import kernels, stack
    from maskdp_zoo.evaluation.returns import episode_returns
    from maskdp_zoo.policies.offline import OfflineTD3

    policy = result["policy"]
    if policy is None:
        raise ValueError(
            f"{result['run_dir']} has no final weights left to export (its results mark it finished); "
            "train it again with another --run-root and --results-root (finetune's run_root, results_root)"
        )
    cfg = policy.config
    final_step, fp32_mean, fp32_std = result["curve"][-1]
    tolerance = fp32_std / np.sqrt(len(result["returns"][final_step]))
    for dtype in (torch.float16, torch.float32):
        policy.save_dtype = dtype
        policy.save_pretrained(out_dir)
        saved = OfflineTD3.from_pretrained(out_dir)
        r = episode_returns(saved, cfg.domain, cfg.task, episodes, EVAL_SEED)
        if dtype == torch.float32 or abs(float(r.mean()) - fp32_mean) <= tolerance:
            break
        fp16_return = (float(r.mean()), float(r.std()))
    stored = "fp16" if dtype == torch.float16 else "fp32"
    why = (
        f"fp32, because fp16 weights returned {fp16_return[0]:.1f} ± {fp16_return[1]:.1f}, more than one "
        f"standard error ({tolerance:.1f}) from the fp32 run's {fp32_mean:.1f}"
        if stored == "fp32"
        else f"fp16, within one standard error ({tolerance:.1f}) of the fp32 run's {fp32_mean:.1f}"
    )
    meta = result["data_meta"]
    curve = "\n".join(f"| {s:,} | {m:.1f} ± {sd:.1f} |" for s, m, sd in result["curve"])
    method = result["run_dir"].split("/")[-2]
    card = f"""# {method} offline-RL actor for {cfg.domain}-{cfg.task}

An `OfflineTD3` policy ({cfg.network}, {cfg.objective}; trunks from `{cfg.source or "random init"}`),
trained offline on the `{cfg.domain}-{cfg.task}` exploratory dataset
({meta.get("transitions")} transitions; its mean episode return for this task is
{meta.get("mean_return", {}).get(cfg.task, {}).get("all")}; the committed expert's is
{meta.get("expert_return", {}).get(cfg.task)}).

```python
policy = maskdp_zoo.from_pretrained("<this directory>")
obs, _ = env.reset(seed=0)
policy.reset()
action = policy.act(obs)
```

Offline TD3 for {final_step:,} gradient steps at batch {result["recipe"]["batch_size"]}, seed {result["seed"]}.
Return of these weights over {episodes} episodes (reset seeds {EVAL_SEED}+j):
**{r.mean():.1f} ± {r.std():.1f}**. Stored in {why}.

Learning curve (fp32, same episodes):

| gradient step | return |
|---|---|
{curve}

Trained with `{command}`; software: {json.dumps(stack.current())}; CPU kernels: {kernels.describe()}.
"""
    policy.model_card = card
    policy.save_pretrained(out_dir)  # the same weights, now with the card (and its manifest entry)
    return {"return_mean": float(r.mean()), "return_std": float(r.std()), "dtype": stored}
