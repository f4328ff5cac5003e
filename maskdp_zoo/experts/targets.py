"""The return each TD3 expert must reach (undiscounted full-episode return of the deterministic
policy: 1000 steps, Jaco 250) before its data is the zoo's near-expert data. Jaco's is 80% of
the most an episode can earn (reward <= 1 in each of its 250 steps)."""

from __future__ import annotations

TARGETS = {
    ("walker", "stand"): 900,
    ("walker", "walk"): 850,
    ("walker", "run"): 500,
    ("cheetah", "run"): 500,
    ("cheetah", "run_backward"): 400,
    ("quadruped", "walk"): 600,
    ("quadruped", "run"): 400,
    ("jaco", "reach"): 200,
}


def expert_status(config: dict) -> dict:
    """{"return", "target", "meets_target"} from an exported expert's config.json."""
    target = TARGETS.get((config.get("domain"), config.get("task")))
    ret = config.get("eval_mean_return")
    return {
        "return": ret,
        "eval_kind": config.get("eval_kind"),
        "train_steps": config.get("train_steps"),
        "target": target,
        "meets_target": ret is not None and target is not None and ret >= target,
    }
