"""The paper's comparison over the bundled zoo: single-goal, multi-goal and prompting.

Methods per kind (every one gets the same env budget):
- goal, multigoal: MaskDP closed loop, MaskDP open loop, Goal-MLP, Goal-GPT, random;
- prompt (20 / 40 / 60 steps): MaskDP closed loop, MaskDP open loop, GPT, against the
  expert's reference return.
Models missing from the zoo are skipped and listed in the result; a domain with no zoo model at
all is skipped whole (random included), so the command covers whatever the zoo holds.
"""

from __future__ import annotations

from maskdp_envs.suite import resolve_suite, suite_name
from maskdp_envs.tasks import TASKS, ZOO_DOMAINS, task_spec
from maskdp_zoo.evaluation import RandomPolicy, evaluate
from maskdp_zoo.hub import bundled_names
from maskdp_zoo.policies import from_pretrained
from maskdp_zoo.workers import run_tasks

GOAL_METHODS = (
    ("maskdp", "closed-loop"),
    ("maskdp", "open-loop"),
    ("goal-mlp", None),
    ("goal-gpt", None),
    ("random", None),
)
PROMPT_METHODS = (("maskdp", "closed-loop"), ("maskdp", "open-loop"), ("gpt", None))


def method_label(model_type: str, mode: str | None) -> str:
    names = {"maskdp": "MaskDP", "goal-mlp": "Goal-MLP", "goal-gpt": "Goal-GPT", "gpt": "GPT", "random": "random"}
    return names[model_type] + (f" ({mode.split('-')[0]})" if mode else "")


def _policy(model_type, mode, domain, seed):
    if model_type == "random":
        return RandomPolicy(task_spec(domain, TASKS[domain][0]).action_dim, seed=seed)
    return from_pretrained(f"{model_type}-{domain}", **({"mode": mode} if mode else {}))


def plan(domains, kinds, horizons, available) -> tuple[list[tuple], list[str]]:
    """The evaluations to run, (domain, kind, model_type, mode, task, horizon), and the zoo
    models they would need that are not bundled."""
    jobs, missing = [], []
    for domain in domains:
        needed = [m for k in kinds for m, _ in (PROMPT_METHODS if k == "prompt" else GOAL_METHODS) if m != "random"]
        if not any(f"{m}-{domain}" in available for m in needed):
            missing += [f"{m}-{domain}" for m in dict.fromkeys(needed)]  # only what the kinds asked for use
            continue
        for kind in kinds:
            for model_type, mode in PROMPT_METHODS if kind == "prompt" else GOAL_METHODS:
                if model_type != "random" and f"{model_type}-{domain}" not in available:
                    missing.append(f"{model_type}-{domain}")
                    continue
                for task in TASKS[domain]:
                    for h in horizons if kind == "prompt" else (None,):
                        jobs.append((domain, kind, model_type, mode, task, h))
    return jobs, sorted(set(missing))


def run_benchmark(
    domains=ZOO_DOMAINS,
    kinds=("goal", "multigoal", "prompt"),
    seeds=(0, 1, 2),
    limit=None,
    num_envs=16,
    horizons=(20, 40, 60),
    progress=True,
    log=print,
    jobs=1,
) -> dict:
    """Run every planned evaluation; with `progress`, one overall bar (episodes done of all
    planned, with its ETA), above each suite's own bar when `jobs` is 1. `jobs`: worker
    processes sharing the evaluations (`maskdp_zoo.workers`); the results are the same
    whatever their number, since each evaluation is the same rollouts wherever it runs."""
    from tqdm.auto import tqdm

    planned, missing = plan(domains, kinds, horizons, set(bundled_names()))
    for domain in dict.fromkeys(d for d in domains if not any(j[0] == d for j in planned)):
        log(f"{domain}: no zoo model bundled; skipped")

    def episodes(job) -> int:
        domain, kind, _, _, task, _ = job
        sizes = [len(resolve_suite(suite_name(domain, task, kind, s), domain, task, kind)) for s in seeds]
        return sum(n if limit is None else min(n, limit) for n in sizes)

    sizes = [episodes(j) for j in planned]
    settings = {"seeds": list(seeds), "limit": limit, "num_envs": num_envs, "progress": progress and jobs == 1}
    overall = tqdm(total=sum(sizes), desc="benchmark, all suites", unit="ep", disable=not progress, position=0)
    results = [None] * len(planned)
    tasks = [(group, settings) for group in _tasks(planned)]
    for i, r in run_tasks(_evaluations, tasks, jobs=jobs, group=_domain):
        results[i] = r
        overall.update(sizes[i])
        domain, kind, _, _, task, h = planned[i]
        summary = ", ".join(  # the table's precision; per-goal lists are in the JSON and markdown
            f"{k} {v['mean']:.2f}" for k, v in r["summary"].items() if not isinstance(v["mean"], list)
        )
        line = f"{domain}-{task} {kind}{'' if h is None else f' h={h}'} {r['method']}: {summary}"
        if progress:
            overall.write(line)
        else:
            log(line)
    overall.close()
    return {"results": results, "missing": missing, "seeds": list(seeds), "limit": limit}


def _policy_key(job) -> tuple:
    """Which loaded policy a planned evaluation uses: each model once; the random policy afresh
    for each kind of suite, its draws running on over that kind's tasks."""
    domain, kind, model_type, mode, _, _ = job
    return (model_type, mode, domain) + ((kind,) if model_type == "random" else ())


def _tasks(planned) -> list[list]:
    """The planned evaluations as tasks of (index, job), in plan order: each model's
    evaluations one by one, and the random policy's of one kind in one task, in order, so that
    its draws are those of one process running them all."""
    tasks, random_tasks = [], {}
    for i, job in enumerate(planned):
        key = _policy_key(job)
        if job[2] != "random":
            tasks.append([(i, job)])
        elif key in random_tasks:
            random_tasks[key].append((i, job))
        else:
            random_tasks[key] = [(i, job)]
            tasks.append(random_tasks[key])
    return tasks


def _domain(task) -> str:
    """A task's group for the workers: its domain (a process's first envs of a domain compile
    its simulators, and each model is loaded once per process)."""
    group, _ = task
    return group[0][1][0]


def _evaluations(task, cache: dict):
    """Run one task's evaluations in order, yielding (index, result) for each; `cache` keeps
    the loaded policies of this process."""
    group, settings = task
    for i, job in group:
        domain, kind, model_type, mode, task_name, h = job
        key = _policy_key(job)
        if key not in cache:
            cache[key] = _policy(model_type, mode, domain, seed=0)
        r = evaluate(cache[key], f"{domain}-{task_name}", kind, horizon=h or 60, **settings)
        r["method"] = method_label(model_type, mode)
        r["model"] = None if model_type == "random" else f"{model_type}-{domain}"
        yield i, r
