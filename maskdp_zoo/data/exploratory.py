"""The ``exploratory`` datasets: low-return, task-free data for offline RL, made the way ExoRL
makes its datasets.

Two sources, collected once per domain in ``<root>/<domain>/exploratory-source/``:

- ``rnd``: an explorer, our TD3 learning from Random Network Distillation's intrinsic reward
  alone (no task reward), every one of its training episodes recorded (``run/`` holds its
  resumable state, ``export/`` the final explorer);
- ``random``: uniformly random actions.

Each task's dataset, ``<root>/<domain>-<task>/exploratory/``, holds the same episodes with
the rewards of that task relabelled from the stored physics states (`relabel_tasks`), so one
collection serves every task of the domain. Its metadata records each task's mean episode
return, overall and per source, and the committed expert's return beside it.

An uninterrupted build is deterministic: the explorer trains on one thread from a fixed seed,
and random episode e is reset with seed ``SEED + e``. An interrupted build resumes from the
explorer's last checkpoint; its episodes after that point then differ from an uninterrupted
build's (the replay buffer is refilled, not restored), and the metadata says so. A build
stopped before the explorer's first checkpoint, or after the explorer finished, replays an
uninterrupted one and stays deterministic.
"""

from __future__ import annotations

import json
import shutil
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from maskdp_envs.tasks import TASKS, check_task
from maskdp_zoo.data.episodes import FORMAT_VERSION, episode_paths, read_episode, write_episode, write_metadata
from maskdp_zoo.fileio import atomic_write_text

SEED = 3_000_000


@dataclass
class ExploratoryRecipe:
    """How much of each source, and the explorer's settings."""

    rnd_steps: int = 300_000
    """Env steps of the RND explorer (each one recorded)."""
    random_episodes: int = 200
    """1000-step episodes of uniform random actions."""
    update_every: int = 4
    """One TD3 update every this many explorer steps (ExoRL's explorers use 2; 4 halves the
    CPU cost of the collection)."""
    learning_starts: int = 5000
    """Explorer steps of uniform random actions before its first update."""
    episode_steps: int = 1000
    """Length of the explorer's episodes (the tasks' own 1000; shorter only in tests)."""

    def check(self) -> "ExploratoryRecipe":
        for name in ("rnd_steps", "update_every", "episode_steps"):
            if int(getattr(self, name)) < 1:
                raise ValueError(f"exploratory recipe: {name} must be >= 1; got {getattr(self, name)}")
        if int(self.learning_starts) < 0 or int(self.random_episodes) < 0:
            raise ValueError(f"exploratory recipe: learning_starts and random_episodes must be >= 0; got {self}")
        return self


def source_dir(domain: str, root=None) -> Path:
    from maskdp_zoo.data.recipes import data_root

    return data_root(root) / domain / "exploratory-source"


def _collect_rnd(domain: str, recipe: ExploratoryRecipe, src: Path, progress: bool, log) -> dict:
    from maskdp_zoo.data.record import EpisodeRecorder
    from maskdp_zoo.experts.runs import sessions
    from maskdp_zoo.experts.train import RunConfig, train

    task = TASKS[domain][0]  # the env the explorer runs in; its task reward is never used
    run = RunConfig(
        domain=domain,
        task=task,
        steps=recipe.rnd_steps,
        run_dir=str(src / "run"),
        export_dir=str(src / "export"),
        seed=SEED,
        threads=1,
        eval_every=max(recipe.rnd_steps // 5, 1),
        checkpoint_every=25_000,
        progress=progress,
        command=f"maskdp-zoo collect --task {domain} --dataset exploratory",
    )
    overrides = {
        "intrinsic": "rnd",
        "n_step": 1,
        "update_every": recipe.update_every,
        "episode_steps": recipe.episode_steps,
        "learning_starts": recipe.learning_starts,
        "eval_episodes": 2,
        "final_eval_episodes": 2,
    }
    result = train(run, overrides, log=log, handle_signals=True, recorder=EpisodeRecorder(src / "rnd"))
    if result.stopped == "signal":
        raise KeyboardInterrupt(f"exploratory collection stopped at explorer step {result.step}; rerun to resume")
    # A session that resumed part way refilled the replay buffer; one that found the explorer
    # done trained nothing, and one after a stop before the first checkpoint started afresh.
    resumed = any(0 < s["start_step"] < recipe.rnd_steps for s in sessions(run.run_dir))
    return {"task_env": task, "steps": result.step, "resumed": resumed, **overrides}


def collect_sources(domain: str, recipe: ExploratoryRecipe, root=None, progress: bool = True, log=print) -> Path:
    """Collect (or finish collecting) both sources of a domain; returns the source directory."""
    from maskdp_zoo.data.collect import collect

    src = source_dir(domain, root)
    done = src / "sources.json"
    if done.exists():
        saved = json.loads(done.read_text())
        if saved["recipe"] != asdict(recipe):
            raise ValueError(
                f"{src} was collected with recipe {saved['recipe']}, not {asdict(recipe)}; delete it to collect again"
            )
        return src
    src.mkdir(parents=True, exist_ok=True)
    explorer = _collect_rnd(domain, recipe, src, progress, log)
    if recipe.random_episodes:
        collect(
            f"maskdp/{domain}-{explorer['task_env']}-v0",
            "random",
            recipe.random_episodes,
            0.0,
            SEED,
            src / "random",
            progress=progress,
        )
    text = json.dumps({"recipe": asdict(recipe), "explorer": explorer}, indent=2) + "\n"
    atomic_write_text(done, text)
    return src


def build_exploratory(
    domain: str, root=None, recipe: ExploratoryRecipe | None = None, progress: bool = True, log=print
) -> list[Path]:
    """Collect the domain's sources if needed, then write every task's ``exploratory`` dataset
    with relabelled rewards; returns the task directories."""
    from tqdm.auto import tqdm

    from maskdp_envs import stack
    from maskdp_envs.relabel import relabel_tasks
    from maskdp_zoo.data.recipes import dataset_dir

    check_task(domain, TASKS[domain][0])
    recipe = (recipe or ExploratoryRecipe()).check()
    stack.check(stack.PINNED, "the zoo's datasets")
    src = collect_sources(domain, recipe, root, progress, log)
    tasks = list(TASKS[domain])
    outs = {t: dataset_dir(domain, t, "exploratory", root) for t in tasks}
    for out in outs.values():
        if out.exists():
            shutil.rmtree(out)
        out.mkdir(parents=True)
    returns: dict[str, dict[str, list[float]]] = {t: {"rnd": [], "random": []} for t in tasks}
    counts: dict[str, dict[str, int]] = {}
    paths = [("rnd", p) for p in episode_paths(src / "rnd")]
    if (src / "random").is_dir():
        paths += [("random", p) for p in episode_paths(src / "random")]
    for index, (source, path) in enumerate(tqdm(paths, desc=f"relabel {domain}", unit="ep", disable=not progress)):
        episode = read_episode(path)
        rewards = relabel_tasks(domain, tasks, episode["physics"])
        for t in tasks:
            write_episode(outs[t], index, {**episode, "reward": rewards[t]})
            returns[t][source].append(float(rewards[t].sum()))
        c = counts.setdefault(source, {"episodes": 0, "transitions": 0})
        c["episodes"] += 1
        c["transitions"] += len(episode["observation"]) - 1
    sources = json.loads((src / "sources.json").read_text())
    total = sum(c["transitions"] for c in counts.values())
    mean_return = {
        t: {
            "all": round(float(np.mean(r["rnd"] + r["random"])), 2),
            **{s: round(float(np.mean(v)), 2) for s, v in r.items() if v},
        }
        for t, r in returns.items()
    }
    for t in tasks:
        write_metadata(
            outs[t],
            {
                "format_version": FORMAT_VERSION,
                "domain": domain,
                "task": t,
                "kind": "exploratory",
                "transitions": total,
                "episodes": len(paths),
                "seed": SEED,
                "rewards": f"relabelled for {domain}-{t} from the stored physics states",
                "recipe": asdict(recipe),
                "explorer": sources["explorer"],
                "sources": [{"policy": s, **c, "share": round(c["transitions"] / total, 4)} for s, c in counts.items()],
                "mean_return": mean_return,
                "expert_return": expert_returns(domain, tasks),
                "deterministic": not sources["explorer"]["resumed"],
            },
        )
    return [outs[t] for t in tasks]


def expert_returns(domain: str, tasks: list[str]) -> dict[str, float | None]:
    """The committed experts' measured returns, the yardstick for "low-return"."""
    from maskdp_zoo.hub import bundled_dir

    out = {}
    for t in tasks:
        cfg = bundled_dir() / f"td3-{domain}-{t}" / "config.json"
        out[t] = json.loads(cfg.read_text()).get("eval_mean_return") if cfg.exists() else None
    return out
