"""The model-size study (the paper's Sec. 4.4 and its appendix "Finetuning Results on Model
Scalability"): MaskDP and Goal-GPT, "small" (the zoo's 3 attention layers) and "large" (5),
pretrained on one domain's mixed data at one shared budget, then finetuned on its near-expert
data, scored zero-shot (step 0) and at every finetuning snapshot on the goal and multigoal
suites.

Stages, each resumable and skipped once done: for every arm `pretrain` (through
`train_zoo_model`, so every arm gets the zoo's recipe at `pretrain_steps`) and its zero-shot
score; then for every arm `finetune` (`policy.fit` from the pretrained weights with a fresh
optimiser and run directory; the card records the source) and the scores along it. `score`
appends one row per (arm, step, task, kind) to `<results>/scores.csv`. `summarise`
reads that file back. The paper's claims, as checks: MaskDP-large below MaskDP-small at step
0 and after finetuning, on both kinds; and MaskDP's gain from size above Goal-GPT's.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from maskdp_envs.tasks import TASKS
from maskdp_zoo.fileio import append_csv, atomic_write_text, read_csv

ARMS = (("maskdp", "zoo"), ("maskdp", "large"), ("goal-gpt", "zoo"), ("goal-gpt", "large"))
SCORE_COLUMNS = ["model", "scale", "step", "task", "kind", "distance", "entries"]


@dataclass
class ScalingRecipe:
    domain: str = "walker"
    pretrain_steps: int = 20_000
    finetune_steps: int = 10_000
    snapshot_at: tuple[int, ...] = (2_500, 5_000)  # and the last step
    batch_size: int = 64
    lr: float = 1e-3  # pretraining, the zoo's
    finetune_lr: float = 3e-4
    seed: int = 0
    kinds: tuple[str, ...] = ("goal", "multigoal")
    suite_seeds: tuple[int, ...] = (0,)
    limit: int | None = 100  # suite entries per task and seed
    episodes: int | None = None  # per dataset (None: the recipes' defaults); small for tests
    data_root: str | None = None
    work_root: str = "runs/scaling"  # training state (leaves the tree once finished)
    results_root: str = "results/scaling"
    bundle_root: str | None = None  # MaskDP's two pretrained models (default: checkpoints/)
    cache_root: str | None = None  # Goal-GPT's (default: ~/.cache/maskdp-zoo/scaling)
    config_fields: dict = field(default_factory=dict)  # e.g. smaller models for tests

    def results(self) -> Path:
        return Path(self.results_root) / self.domain

    def pretrained_dir(self, model: str, scale: str) -> Path:
        from maskdp_zoo.hub import bundled_dir
        from maskdp_zoo.zoo.train import zoo_name

        name = zoo_name(model, self.domain, "mixed", scale)
        if model == "maskdp":
            return Path(self.bundle_root) / name if self.bundle_root else bundled_dir() / name
        cache = Path(self.cache_root) if self.cache_root else Path.home() / ".cache" / "maskdp-zoo" / "scaling"
        return cache / name

    def finetune_dir(self, model: str, scale: str) -> Path:
        return Path(self.work_root) / self.domain / f"{model}-{scale}-finetune"


def pretrain(recipe: ScalingRecipe, model: str, scale: str, progress: bool = True) -> Path:
    from maskdp_zoo.zoo.train import train_zoo_model

    return train_zoo_model(
        model,
        recipe.domain,
        recipe.pretrain_steps,
        recipe.batch_size,
        recipe.lr,
        seed=recipe.seed,
        scale=scale,
        data_root=recipe.data_root,
        episodes=recipe.episodes,
        run_root=str(Path(recipe.work_root) / recipe.domain / "pretrain"),
        export_root=str(recipe.pretrained_dir(model, scale)),
        progress=progress,
        data="mixed",
        **recipe.config_fields,
    )


def finetune(recipe: ScalingRecipe, model: str, scale: str, progress: bool = True) -> dict[int, Path]:
    """Finetune the pretrained arm on the domain's near-expert data; returns {step: policy dir},
    step 0 being the pretrained model itself."""
    from maskdp_zoo import from_pretrained
    from maskdp_zoo.zoo.train import domain_dataset

    source = recipe.pretrained_dir(model, scale)
    run_dir = recipe.finetune_dir(model, scale)
    if not (run_dir / "final" / "config.json").exists():
        policy = from_pretrained(source)
        data = domain_dataset(recipe.domain, recipe.data_root, recipe.episodes, data="near-expert")
        policy.fit(
            data,
            steps=recipe.finetune_steps,
            batch_size=recipe.batch_size,
            lr=recipe.finetune_lr,
            seed=recipe.seed,
            run_dir=run_dir,
            progress=progress,
            snapshot_at=recipe.snapshot_at,
        )
    steps = {int(d.name.split("-")[1]): d for d in sorted((run_dir / "snapshots").glob("step-*"))}
    return {0: source, **steps, recipe.finetune_steps: run_dir / "final"}


def distance_cells(out: dict) -> dict:
    """An `evaluate` result's mean min-L2 distance and the entries it covers, as CSV cells."""
    return {
        "distance": round(float(out["summary"]["distance"]["mean"]), 5),
        "entries": sum(s["episodes"] for s in out["per_seed"].values()),
    }


def score(recipe: ScalingRecipe, model: str, scale: str, along: dict[int, Path]) -> list[dict]:
    """Evaluate each policy of `along` on every task and kind not yet in scores.csv."""
    from maskdp_zoo import evaluate, from_pretrained

    path = recipe.results() / "scores.csv"
    done = {(r["model"], r["scale"], int(r["step"]), r["task"], r["kind"]) for r in read_csv(path)}
    rows = []
    for step, policy_dir in sorted(along.items()):
        policy = None
        for task in TASKS[recipe.domain]:
            for kind in recipe.kinds:
                name = f"{recipe.domain}-{task}"
                if (model, scale, step, name, kind) in done:
                    continue
                policy = policy or from_pretrained(policy_dir)
                out = evaluate(policy, name, kind, seeds=recipe.suite_seeds, limit=recipe.limit, progress=False)
                row = {"model": model, "scale": scale, "step": step, "task": name, "kind": kind, **distance_cells(out)}
                append_csv(path, row, SCORE_COLUMNS)
                rows.append(row)
    return rows


def run(recipe: ScalingRecipe, arms=ARMS, progress: bool = True) -> dict:
    """Every arm pretrained and scored zero-shot first (the first claim needs nothing more),
    then each finetuned and scored along its snapshots."""
    recipe.results().mkdir(parents=True, exist_ok=True)
    atomic_write_text(recipe.results() / "recipe.json", _recipe_json(recipe))
    for model, scale in arms:
        score(recipe, model, scale, {0: pretrain(recipe, model, scale, progress)})
    for model, scale in arms:
        score(recipe, model, scale, finetune(recipe, model, scale, progress))
    return summarise(recipe)


def _recipe_json(recipe: ScalingRecipe) -> str:
    import json

    return json.dumps(dataclasses.asdict(recipe), indent=2) + "\n"


def summarise(recipe: ScalingRecipe) -> dict:
    """{kind: {(model, scale): {step: mean distance over the domain's tasks}}}, where every task
    was scored, and the claims: {name: True / False / None (not measured)}."""
    rows = read_csv(recipe.results() / "scores.csv")
    n_tasks = len(TASKS[recipe.domain])
    table: dict = {}
    for kind in recipe.kinds:
        cells: dict = {}
        for r in rows:
            if r["kind"] == kind:
                cells.setdefault((r["model"], r["scale"]), {}).setdefault(int(r["step"]), []).append(
                    float(r["distance"])
                )
        table[kind] = {
            arm: {s: float(np.mean(v)) for s, v in sorted(steps.items()) if len(v) == n_tasks}
            for arm, steps in cells.items()
        }
    return {"table": table, "claims": claims(table)}


def claims(table: dict) -> dict:
    def at(kind, arm, step):
        curve = table.get(kind, {}).get(arm, {})
        if step == "zero-shot":
            return curve.get(0)
        finetuned = [s for s in curve if s > 0]  # not measured before any finetuning step
        return curve[max(finetuned)] if finetuned else None

    out = {}
    for kind in table:
        for step in ("zero-shot", "finetuned"):
            small, large = at(kind, ("maskdp", "zoo"), step), at(kind, ("maskdp", "large"), step)
            out[f"MaskDP large below small, {kind}, {step}"] = None if None in (small, large) else large < small
            g_small, g_large = at(kind, ("goal-gpt", "zoo"), step), at(kind, ("goal-gpt", "large"), step)
            measured = None not in (small, large, g_small, g_large)
            out[f"MaskDP gains more from size than Goal-GPT, {kind}, {step}"] = (
                (small - large) / small > (g_small - g_large) / g_small if measured else None
            )
    return out
