"""The paper's comparison over the bundled zoo: single-goal, multi-goal and prompting.

Methods per kind (every one gets the same env budget):
- goal, multigoal: MaskDP closed loop, MaskDP open loop, Goal-MLP, Goal-GPT, random;
- prompt (20 / 40 / 60 steps): MaskDP closed loop, MaskDP open loop, GPT, against the
  expert's reference return.
Models missing from the zoo are skipped and listed in the result; a domain with no zoo model at
all is skipped whole (random included), so the command covers whatever the zoo holds.
"""

from __future__ import annotations

from maskdp_envs.tasks import TASKS, task_spec
from maskdp_zoo.evaluation import RandomPolicy, evaluate
from maskdp_zoo.hub import bundled_names
from maskdp_zoo.policies import from_pretrained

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


def run_benchmark(
    domains=tuple(TASKS),
    kinds=("goal", "multigoal", "prompt"),
    seeds=(0, 1, 2),
    limit=None,
    num_envs=16,
    horizons=(20, 40, 60),
    progress=True,
    log=print,
) -> dict:
    available = set(bundled_names())
    results, missing = [], []
    for domain in domains:
        if not any(f"{m}-{domain}" in available for m, _ in GOAL_METHODS + PROMPT_METHODS if m != "random"):
            missing += [f"{m}-{domain}" for m in ("maskdp", "goal-mlp", "goal-gpt", "gpt")]
            log(f"{domain}: no zoo model bundled; skipped")
            continue
        for kind in kinds:
            methods = PROMPT_METHODS if kind == "prompt" else GOAL_METHODS
            for model_type, mode in methods:
                if model_type != "random" and f"{model_type}-{domain}" not in available:
                    missing.append(f"{model_type}-{domain}")
                    continue
                policy = _policy(model_type, mode, domain, seed=0)
                for task in TASKS[domain]:
                    for h in horizons if kind == "prompt" else (None,):
                        r = evaluate(
                            policy,
                            f"{domain}-{task}",
                            kind,
                            seeds=seeds,
                            num_envs=num_envs,
                            limit=limit,
                            horizon=h or 60,
                            progress=progress,
                        )
                        r["method"] = method_label(model_type, mode)
                        r["model"] = None if model_type == "random" else f"{model_type}-{domain}"
                        results.append(r)
                        log(
                            f"{domain}-{task} {kind}{'' if h is None else f' h={h}'} {r['method']}: "
                            + ", ".join(
                                f"{k}={v['mean'] if not isinstance(v['mean'], list) else 'per-goal'}"
                                for k, v in r["summary"].items()
                            )
                        )
    return {"results": results, "missing": sorted(set(missing)), "seeds": list(seeds), "limit": limit}
