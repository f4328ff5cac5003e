"""`evaluate`: run any policy on a task's bundled suites by the paper's protocol.

Each suite entry is one episode; the env sets the budget (goal: T + 3, multigoal: offset + 5,
prompt: the horizon), so every method gets the same budget. Entries are dealt round-robin to
`num_envs` envs, each walking through its share, and the policy acts on the whole batch at
once, as on a Gymnasium vector env's observations (one array per key, one row per env).

Scores (per suite seed, then mean ± std over seeds):
- goal: mean over entries of the minimum L2 distance to the goal within the budget;
- multigoal: the same per goal index (goal 1..5) and averaged over goals;
- for an arm (Jaco) also `pinch_distance`, the same minimum for the hand's pinch site alone;
- prompt: mean return over the horizon, the expert's mean reference return, and their ratio.
"""

from __future__ import annotations

import inspect
import time
import warnings
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from tqdm.auto import tqdm

from maskdp_envs.suite import KINDS, resolve_suite, suite_name
from maskdp_envs.tasks import check_task
from maskdp_zoo.evaluation.stats import interval_summary
from maskdp_zoo.threads import runs_on_threads


class RandomPolicy:
    """Uniform random actions: the floor every method must beat."""

    def __init__(self, action_dim: int, seed: int = 0):
        self.action_dim, self.rng = action_dim, np.random.default_rng(seed)

    def act(self, obs):
        n = len(obs["observation"]) if np.ndim(obs["observation"]) == 2 else None
        shape = (n, self.action_dim) if n else (self.action_dim,)
        return self.rng.uniform(-1, 1, shape).astype(np.float32)


def _step_fn(policy: Any, kind: str, num_envs: int):
    """The harness's call per step, (observations, episode starts) -> actions. `predict` gets
    the starts (SB3's episode_start); a policy with `act`, or a callable, that has `reset` is
    reset where episodes start: `reset(env_ids)` if it takes them, else `reset()`, which only
    one env can use."""
    if hasattr(policy, "predict"):
        extra = {"kind": kind} if "kind" in inspect.signature(policy.predict).parameters else {}  # a zoo policy

        def predict(obs, starts):
            out = policy.predict(obs, episode_start=starts, deterministic=True, **extra)
            if not (isinstance(out, (tuple, list)) and len(out) == 2):
                got = f"a {type(out).__name__} of {len(out)}" if isinstance(out, (tuple, list)) else type(out).__name__
                raise ValueError(
                    f"{type(policy).__name__}.predict returned {got}; expected (actions, state), as SB3's predict"
                )
            return out[0]

        return predict
    if hasattr(policy, "act"):
        act = policy.act
    elif callable(policy):
        act = policy
    else:
        raise TypeError(f"policy must have predict() or act(), or be callable; got {type(policy).__name__}")
    reset = getattr(policy, "reset", None)
    if reset is None:
        return lambda obs, starts: act(obs)
    if _takes_env_ids(reset):

        def step(obs, starts):
            if starts.any():
                reset(np.flatnonzero(starts))
            return act(obs)

        return step
    if num_envs > 1:
        raise ValueError(
            f"{type(policy).__name__}.reset() takes no env ids, so it cannot start one env's episode among "
            f"{num_envs}; evaluate it with num_envs=1, or give it reset(env_ids) or predict(episode_start=...)"
        )

    def step_one(obs, starts):
        if starts[0]:
            reset()
        return act(obs)

    return step_one


def _takes_env_ids(reset) -> bool:
    """Whether `reset` takes env ids: a positional parameter (keyword-only ones and **kwargs
    are options, such as a seed, not ids)."""
    positional = (inspect.Parameter.POSITIONAL_ONLY, inspect.Parameter.POSITIONAL_OR_KEYWORD)
    return any(p.kind in positional or p.kind is inspect.Parameter.VAR_POSITIONAL for p in _parameters(reset))


def _parameters(fn) -> list:
    return list(inspect.signature(fn).parameters.values())


def _needs_no_arguments(fn) -> bool:
    variadic = (inspect.Parameter.VAR_POSITIONAL, inspect.Parameter.VAR_KEYWORD)
    return all(p.default is not p.empty or p.kind in variadic for p in _parameters(fn))


def _checked_actions(out, num_envs: int, action_dim: int, policy) -> np.ndarray:
    """The policy's actions for one step as float32 [num_envs, action_dim], or a ValueError
    saying what came back and what the harness expects."""
    who = f"{type(policy).__name__}'s actions"
    expected = (
        f"expected one row per env, shape ({num_envs}, {action_dim}): the harness passes a batch of "
        f"{num_envs} observation(s), one row per env, even with num_envs=1"
    )
    if hasattr(out, "detach") and hasattr(out, "numpy"):  # a torch tensor, perhaps one that requires grad
        out = out.detach().cpu().numpy()
    if out is None or isinstance(out, tuple):
        got = "None" if out is None else f"a tuple of {len(out)}"
        hint = " (predict returns (actions, state); act and callables return the actions alone)"
        raise ValueError(f"{who}: got {got}; {expected}{hint if out is not None else ''}")
    try:
        raw = np.asarray(out)
    except (TypeError, ValueError) as err:
        raise ValueError(f"{who}: got a {type(out).__name__} that is not an array; {expected}") from err
    if raw.dtype.kind not in "fiu":
        raise ValueError(f"{who}: got dtype {raw.dtype}; they must be numbers (float or integer)")
    if raw.shape != (num_envs, action_dim):
        raise ValueError(f"{who}: got shape {raw.shape}; {expected}")
    return raw.astype(np.float32, copy=False)


def run_suite(
    policy,
    domain: str,
    task: str,
    kind: str,
    seed: int = 0,
    num_envs: int = 16,
    limit: int | None = None,
    horizon: int = 60,
    suite=None,
    progress: bool = True,
    start: int = 0,
    suite_dir=None,
) -> dict:
    """Roll `policy` out on every entry of one suite from entry `start` on (at most `limit` of
    them); returns raw per-entry results. The suite: `suite` (an object or a path), else the
    seed's suite by name, from `suite_dir` if given (as `maskdp-zoo suites --out` writes
    them), else bundled."""
    check_task(domain, task)
    check_run_arguments(kind, num_envs, limit, horizon, start)
    if suite is None:
        name = suite_name(domain, task, kind, seed)
        suite = name if suite_dir is None else _suite_file(suite_dir, name)
    suite = resolve_suite(suite, domain, task, kind)
    if not 0 <= int(start) < len(suite):
        raise ValueError(f"start must index an entry of the suite (0 to {len(suite) - 1}); got {start}")
    stop = len(suite) if limit is None else min(int(start) + limit, len(suite))
    entries = list(range(int(start), stop))
    num_envs = max(1, min(num_envs, len(entries)))
    orders = [entries[k::num_envs] for k in range(num_envs)]
    kwargs = {"suite": suite, **({"horizon": horizon} if kind == "prompt" else {})}
    env_id = f"maskdp/{domain}-{task}-{kind}-v0"
    envs = [gym.make(env_id, order=orders[k], **kwargs) for k in range(num_envs)]
    if hasattr(policy, "check_env"):
        policy.check_env(envs[0])
    step = _step_fn(policy, kind, num_envs)
    if getattr(policy, "reset", None) is not None and _needs_no_arguments(policy.reset):
        policy.reset()  # (one whose reset needs env ids gets every env's at the first step)
    action_dim = envs[0].action_space.shape[0]
    remaining = np.array([len(o) for o in orders])
    results: dict[int, dict] = {}
    latest = [env.reset(seed=seed + k)[0] for k, env in enumerate(envs)]  # each env's observation
    starts = np.ones(num_envs, bool)
    bar = tqdm(total=len(entries), desc=f"{env_id} s{seed}", unit="ep", disable=not progress, leave=False)
    t0 = time.time()
    while remaining.sum() > 0:
        obs = {key: np.stack([o[key] for o in latest]) for key in latest[0]}  # fresh arrays, rows = envs
        actions = _checked_actions(step(obs, starts), num_envs, action_dim, policy)
        starts = np.zeros(num_envs, bool)
        # A plain loop over the envs: a done env records its final info and resets at once
        # (no wasted step). Once its entries are all done it stands still at that reset,
        # its row a valid first observation whose actions are ignored.
        for k in np.flatnonzero(remaining > 0):
            o, _, terminated, truncated, info = envs[k].step(actions[k])
            if terminated or truncated:
                results[int(info["index"])] = _record(kind, info)
                remaining[k] -= 1
                bar.update(1)
                o, _ = envs[k].reset()
                starts[k] = True
            latest[k] = o
    bar.close()
    for env in envs:
        env.close()
    return {"entries": [results[i] for i in entries], "seconds": time.time() - t0, "num_envs": num_envs}


def check_run_arguments(kind, num_envs, limit, horizon, start) -> None:
    """Raise a ValueError naming the first argument of a suite run that is out of range."""
    if kind not in KINDS:
        raise ValueError(f"unknown suite kind {kind!r}: expected one of {list(KINDS)}")
    for name, value, low in (("num_envs", num_envs, 1), ("horizon", horizon, 1), ("start", start, 0)):
        if not _is_int(value) or value < low:
            raise ValueError(f"{name} must be an integer >= {low}; got {value!r}")
    if limit is not None and (not _is_int(limit) or limit < 1):
        raise ValueError(f"limit must be None (every entry) or an integer >= 1; got {limit!r}")


def _is_int(value) -> bool:
    return isinstance(value, (int, np.integer)) and not isinstance(value, bool)


def _suite_file(suite_dir, name: str) -> Path:
    path = Path(suite_dir) / f"{name}.npz"
    if not path.is_file():
        have = sorted(p.stem for p in Path(suite_dir).glob("*.npz")) if Path(suite_dir).is_dir() else None
        where = f"it holds {have or 'no suites'}" if have is not None else "it is not a directory"
        raise ValueError(f"no suite {name}.npz in suite_dir {str(suite_dir)!r}: {where}")
    return path


def run_sequential(policy, env: gym.Env, entries) -> list[dict]:
    """The reference path: one env, one suite entry at a time; returns each episode's final info
    (its "step" is the episode's length). `run_suite` must score exactly what this scores."""
    infos = []
    for i in entries:
        policy.reset()
        obs, info = env.reset(options={"index": int(i)})
        done = False
        while not done:
            obs, _, terminated, truncated, info = env.step(policy.act(obs))
            done = terminated or truncated
        infos.append(info)
    return infos


def _record(kind: str, info: dict) -> dict:
    """What the harness keeps of an episode's final `info`."""
    if kind == "goal":
        out = {"min_distance": float(info["min_distance"])}
        if "min_pinch_distance" in info:  # an arm (Jaco): where the hand got, too
            out["min_pinch_distance"] = float(info["min_pinch_distance"])
        return out
    if kind == "multigoal":
        out = {"min_distances": [float(x) for x in info["min_distances"]]}
        if "min_pinch_distances" in info:
            out["min_pinch_distances"] = [float(x) for x in info["min_pinch_distances"]]
        return out
    out = {"return": float(info["return"]), "horizon": int(info["horizon"])}
    if info.get("reference_return") is not None:
        out["reference_return"] = float(info["reference_return"])
    return out


def score(kind: str, entries: list[dict]) -> dict:
    """One seed's summary of `run_suite` entries."""
    if kind == "goal":
        out = {"distance": float(np.mean([e["min_distance"] for e in entries]))}
        if all("min_pinch_distance" in e for e in entries):
            out["pinch_distance"] = float(np.mean([e["min_pinch_distance"] for e in entries]))
        return out
    if kind == "multigoal":
        per_goal = np.mean([e["min_distances"] for e in entries], axis=0)
        out = {"distance": float(per_goal.mean()), "per_goal": [float(x) for x in per_goal]}
        if all("min_pinch_distances" in e for e in entries):
            out["pinch_distance"] = float(np.mean([e["min_pinch_distances"] for e in entries]))
        return out
    ret = float(np.mean([e["return"] for e in entries]))
    out = {"return": ret}
    refs = [e["reference_return"] for e in entries if "reference_return" in e]
    if len(refs) == len(entries):
        out["reference_return"] = float(np.mean(refs))
        out["ratio"] = ret / out["reference_return"] if out["reference_return"] > 0 else float("nan")
    return out


MIN_REFERENCE_PER_STEP = 1e-3
"""A prompt entry's return ratio is defined where the expert earned at least this much per step
of the horizon (dm-control's rewards lie in [0, 1]). Below it, as where the Jaco expert's one
failed episode never nears the target (references down to 1e-127), the ratio measures float
rounding, not skill; such entries are left out of the per-entry scores."""


def defined_ratio(entry: dict) -> bool:
    return entry["reference_return"] >= MIN_REFERENCE_PER_STEP * entry["horizon"]


def entry_scores(kind: str, entries: list[dict]) -> np.ndarray | None:
    """One score per entry, the table's metric: the min distance (goal), the mean of the goals'
    min distances (multigoal), or the return as a fraction of the reference (prompt, over the
    entries where the ratio is defined, `defined_ratio`; None where the suite holds no
    reference or no entry has a defined ratio)."""
    if kind == "goal":
        return np.array([e["min_distance"] for e in entries])
    if kind == "multigoal":
        return np.array([np.mean(e["min_distances"]) for e in entries])
    if not all("reference_return" in e for e in entries):
        return None
    scores = np.array([e["return"] / e["reference_return"] for e in entries if defined_ratio(e)])
    return scores if scores.size else None


@runs_on_threads
def evaluate(
    policy,
    task: str,
    kind: str,
    seeds=(0, 1, 2),
    num_envs: int = 16,
    limit: int | None = None,
    horizon: int = 60,
    progress: bool = True,
    start: int = 0,
    suite_dir=None,
) -> dict:
    """Evaluate `policy` on `task` ("walker-walk") for one kind of suite over several suite
    seeds. Returns per-seed scores and mean ± std, and IQM and mean with 95% intervals.
    `policy`: ours, anything with SB3's `predict` (returning (actions, state)), an object
    with `act(obs)`, or a callable obs -> actions. Observations come batched (a dict of
    arrays, one row per env, even with num_envs=1) and actions must be [num_envs,
    action_dim]; a `reset(env_ids)` is called where episodes start, a `reset()` without ids
    only with num_envs=1. For `report.markdown`, give the result a "method" name.
    `start` and `limit` pick a slice of each suite: entries start .. start + limit - 1.
    `suite_dir`: read the seeds' suites from there (`maskdp-zoo suites --out`), not the bundle.
    `threads`: torch CPU threads while it runs (default 1, see `maskdp_zoo.threads`), so the
    scores do not depend on the machine's core count. The same as `combine_seeds` of one
    `evaluate_seed` per seed, which is how `maskdp-zoo eval --jobs` shares the seeds out."""
    seeds = check_seeds(seeds)
    settings = dict(num_envs=num_envs, limit=limit, horizon=horizon, progress=progress, start=start)
    return combine_seeds([evaluate_seed(policy, task, kind, s, suite_dir=suite_dir, **settings) for s in seeds])


def check_seeds(seeds) -> list:
    seeds = list(seeds) if not isinstance(seeds, (int, np.integer)) else [seeds]
    if not seeds or not all(_is_int(s) and s >= 0 for s in seeds):
        raise ValueError(f"seeds must be one or more integers >= 0 (suite seeds); got {seeds!r}")
    if len(set(seeds)) != len(seeds):
        raise ValueError(
            f"seeds must be distinct suite seeds (a repeated one would count its episodes twice); got {seeds}"
        )
    return sorted(int(s) for s in seeds)  # the order they are given in does not move an interval


def evaluate_seed(
    policy, task, kind, seed, num_envs=16, limit=None, horizon=60, progress=True, start=0, suite_dir=None
) -> dict:
    """One suite seed of `evaluate`: its scores, and every entry's (the same dict as
    `evaluate` with `seeds=[seed]`, plus the unrounded entry scores `combine_seeds` reads)."""
    domain, _, task_name = str(task).partition("-")  # run_suite checks the task and the other arguments
    (seed,) = check_seeds([seed])
    run = run_suite(
        policy,
        domain,
        task_name,
        kind,
        seed=seed,
        num_envs=num_envs,
        limit=limit,
        horizon=horizon,
        progress=progress,
        start=start,
        suite_dir=suite_dir,
    )
    scores = entry_scores(kind, run["entries"])
    prompt_ratios = kind == "prompt" and all("reference_return" in e for e in run["entries"])
    if kind == "prompt" and not prompt_ratios:
        warnings.warn(
            f"the {task} prompt suite (seed {seed}) holds no expert reference at horizon {horizon}, so the return "
            "ratio is not scored; the bundled suites have references at 20, 40 and 60 steps",
            stacklevel=2,
        )
    return {
        "task": task,
        "kind": kind,
        "horizon": horizon if kind == "prompt" else None,
        "seeds": [int(seed)],
        "limit": limit,
        "start": int(start),
        "num_envs": int(num_envs),
        "per_seed": {
            int(seed): {
                **score(kind, run["entries"]),
                "episodes": len(run["entries"]),
                **(
                    {"undefined_ratio_entries": sum(not defined_ratio(e) for e in run["entries"])}
                    if prompt_ratios
                    else {}
                ),
                "seconds": round(run["seconds"], 2),
            }
        },
        "scores": None if scores is None else [float(x) for x in scores],
    }


def combine_seeds(runs: list[dict]) -> dict:
    """`evaluate_seed` results of one evaluation over several seeds, in seed order, as
    `evaluate` returns them: mean ± std over the seeds, and the IQM and mean over every
    (seed, entry) score with 95% stratified-bootstrap intervals."""
    runs = sorted(runs, key=lambda r: r["seeds"][0])
    first = runs[0]
    fields = ("task", "kind", "horizon", "limit", "start", "num_envs")
    if any(tuple(r.get(k) for k in fields) != tuple(first.get(k) for k in fields) for r in runs):
        raise ValueError(
            "combine_seeds takes the seeds of one evaluation (one task, kind, horizon, slice and num_envs)"
        )
    seeds = check_seeds([r["seeds"][0] for r in runs])
    per_seed = {s: r["per_seed"][s] for s, r in zip(seeds, runs)}
    keys = [k for k, v in per_seed[seeds[0]].items() if isinstance(v, (float, list)) and k != "seconds"]
    summary = {}
    for k in keys:
        vals = np.array([per_seed[s][k] for s in seeds], dtype=float)
        summary[k] = {"mean": vals.mean(0).tolist(), "std": vals.std(0).tolist()}
    scored = all(r["scores"] is not None for r in runs)
    strata = [np.asarray(r["scores"]) for r in runs] if scored else []
    return {
        **{k: first[k] for k in ("task", "kind", "horizon")},
        "seeds": seeds,
        "limit": first["limit"],
        "start": first["start"],
        "num_envs": first.get("num_envs"),
        "per_seed": per_seed,
        "summary": summary,
        "intervals": interval_summary(strata) if scored else None,
        "entry_scores": {str(s): [round(x, 5) for x in r["scores"]] for s, r in zip(seeds, runs)} if scored else None,
    }
