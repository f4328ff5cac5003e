"""The zoo's datasets, rebuilt deterministically from the committed TD3 experts.

- ``near-expert``: the frozen expert with Gaussian action noise N(0, 0.2) per dimension
  (the paper's training data);
- ``heldout``: the same policy and noise from other seeds; never trained on, suites come from it;
- ``mixed``: rollouts of the expert's training snapshots (with the same noise) and of a
  uniform random policy, in equal shares; the shares are recorded in the metadata;
- ``mixed-v2``: the same without expert-level data, as the paper's "mixed-v2": only the
  snapshots whose recorded return is below `NO_EXPERT_BELOW` of the expert's, plus random;
- ``exploratory``: task-free, low-return data for offline RL (an RND explorer plus random
  actions), relabelled for each task; see `maskdp_zoo.data.exploratory`.

Each lands in `<root>/<domain>-<task>/<recipe>/` (root: `$MASKDP_ZOO_DATA`, else
`~/.cache/maskdp-zoo/datasets`) with a `metadata.json`. Episode e of a recipe is reset with
seed `SEEDS[recipe] + e` and draws its noise from a generator seeded by (seed, e), so a rebuild
is byte-identical, and any prefix of episodes is the same whatever the count.
"""

from __future__ import annotations

import os
import warnings
from pathlib import Path

import gymnasium as gym

from maskdp_envs import stack
from maskdp_envs.tasks import check_task, task_spec
from maskdp_zoo.data.collect import collect
from maskdp_zoo.data.episodes import FORMAT_VERSION, METADATA_FILE, episode_paths, write_metadata
from maskdp_zoo.experts.targets import expert_status
from maskdp_zoo.fileio import sha256
from maskdp_zoo.hub import bundled_dir
from maskdp_zoo.threads import torch_threads

RECIPES = ("near-expert", "heldout", "mixed", "mixed-v2", "exploratory")
SEEDS = {"near-expert": 0, "heldout": 1_000_000, "mixed": 2_000_000, "mixed-v2": 2_500_000}
DEFAULT_EPISODES = {"near-expert": 200, "heldout": 20, "mixed": 200, "mixed-v2": 200}  # of 1000 steps


def default_episodes(recipe: str, domain: str, task: str) -> int:
    """`DEFAULT_EPISODES`, scaled so that a task with shorter episodes (Jaco: 250 steps) gets
    as many steps: 200 episodes of 1000 steps, or 800 of 250."""
    return DEFAULT_EPISODES[recipe] * 1000 // task_spec(domain, task).episode_steps


NO_EXPERT_BELOW = 0.5  # mixed-v2 keeps the snapshots that returned less than half the expert's return
ACTION_NOISE = 0.2


def data_root(root: str | os.PathLike | None = None) -> Path:
    if root is not None:
        return Path(root)
    env = os.environ.get("MASKDP_ZOO_DATA")
    return Path(env) if env else Path.home() / ".cache" / "maskdp-zoo" / "datasets"


def dataset_dir(domain: str, task: str, recipe: str, root=None) -> Path:
    check_task(domain, task)
    if recipe not in RECIPES:
        raise ValueError(f"unknown dataset recipe {recipe!r}; expected one of {RECIPES}")
    return data_root(root) / f"{domain}-{task}" / recipe


def expert_dir(domain: str, task: str) -> Path:
    path = bundled_dir() / f"td3-{domain}-{task}"
    if not (path / "config.json").exists():
        raise FileNotFoundError(
            f"no committed expert at {path}; train one with `maskdp-zoo train-expert --task {domain}-{task}`"
        )
    return path


def build_dataset(
    domain: str, task: str, recipe: str, episodes: int | None = None, root=None, progress: bool = True
) -> Path:
    """Rebuild one dataset; returns its directory. ``exploratory`` builds every task of the
    domain at once (one collection, relabelled per task)."""
    from maskdp_zoo.experts.actor import ExpertActor

    if recipe == "exploratory":
        from maskdp_zoo.data.exploratory import build_exploratory

        check_task(domain, task)
        if episodes is not None:
            raise ValueError("the exploratory recipe is sized by its explorer steps, not --episodes")
        build_exploratory(domain, root=root, progress=progress)
        return dataset_dir(domain, task, recipe, root)

    out = dataset_dir(domain, task, recipe, root)
    episodes = default_episodes(recipe, domain, task) if episodes is None else int(episodes)
    seed = SEEDS[recipe]
    src = expert_dir(domain, task)
    status = expert_status(ExpertActor.from_dir(src).config)
    if not status["meets_target"]:
        warnings.warn(
            f"{src.name} returns {status['return']} < its target {status['target']}: this {recipe} data "
            "is not yet the zoo's (the metadata records it)",
            stacklevel=2,
        )
    stack.check(stack.PINNED, "the zoo's datasets and bundled suites")
    # the old record goes first: a rebuild stopped part way leaves a folder that reads as unbuilt
    (out / METADATA_FILE).unlink(missing_ok=True)
    env = gym.make(f"maskdp/{domain}-{task}-v0")
    meta = {
        "format_version": FORMAT_VERSION,
        "domain": domain,
        "task": task,
        "kind": recipe,
        "episodes": episodes,
        "seed": seed,
        "seeding": "episode e: env reset seed = seed + e; noise generator = default_rng([seed, e])",
        "expert": {"name": src.name, **status},
    }
    with torch_threads(1):
        if recipe in ("near-expert", "heldout"):
            weights = src / "model.safetensors"
            written = collect(env, ExpertActor.from_dir(src), episodes, ACTION_NOISE, seed, out, progress=progress)
            meta.update(
                action_noise=ACTION_NOISE,
                sources=[
                    {"policy": str(weights.relative_to(src.parent)), "sha256": sha256(weights), "episodes": episodes}
                ],
            )
        else:
            recorded = ExpertActor.from_dir(src).config.get("snapshots", [])
            if recipe == "mixed-v2":
                recorded = without_expert_data(recorded, status["return"], src.name)
                meta["snapshot_returns"] = {s["file"]: s.get("eval_mean_return") for s in recorded}
            snapshots = [s["file"] for s in recorded]
            sources = [*snapshots, "random"]
            counts, written = {s: 0 for s in sources}, []
            for e in range(episodes):  # episode e comes from source e mod n
                name = sources[e % len(sources)]
                policy = "random" if name == "random" else ExpertActor.from_dir(src, weights=name)
                written += collect(
                    env, policy, 1, 0.0 if name == "random" else ACTION_NOISE, seed, out, start_index=e, progress=False
                )
                counts[name] += 1
            meta.update(
                action_noise={"snapshots": ACTION_NOISE, "random": 0.0},
                sources=[
                    {
                        "policy": "random" if s == "random" else f"{src.name}/{s}",
                        "sha256": None if s == "random" else sha256(src / s),
                        "episodes": counts[s],
                        "share": counts[s] / episodes,
                    }
                    for s in sources
                ],
            )
    for stale in set(episode_paths(out)) - set(written):  # an earlier build's episodes past this one's
        stale.unlink()
    write_metadata(out, meta)
    return out


def without_expert_data(snapshots: list[dict], expert_return, name: str) -> list[dict]:
    """The snapshots whose recorded return is below `NO_EXPERT_BELOW` of the expert's."""
    if expert_return is None or any(s.get("eval_mean_return") is None for s in snapshots):
        raise ValueError(f"{name} does not record the returns mixed-v2 needs to leave out expert-level snapshots")
    kept = [s for s in snapshots if s["eval_mean_return"] < NO_EXPERT_BELOW * expert_return]
    if not kept:
        raise ValueError(
            f"every snapshot of {name} returns at least {NO_EXPERT_BELOW:.0%} of the expert's {expert_return}; "
            "mixed-v2 would hold random episodes only"
        )
    return kept
