"""Policies: MaskDP and the baselines behind one interface, and `from_pretrained` for any checkpoint."""

from __future__ import annotations

from maskdp_zoo import hub
from maskdp_zoo.policies.base import Policy
from maskdp_zoo.policies.baselines import GPT, GoalGPT, GoalMLP
from maskdp_zoo.policies.maskdp import MaskDP
from maskdp_zoo.policies.offline import OfflineTD3

POLICY_CLASSES: dict[str, type[Policy]] = {
    "maskdp": MaskDP,
    "goal-mlp": GoalMLP,
    "goal-gpt": GoalGPT,
    "gpt": GPT,
    "offline-td3": OfflineTD3,
}


def from_pretrained(name_or_path, **overrides):
    """Load any zoo checkpoint (TD3 experts included), picking the class from its config.json."""
    directory = hub.resolve(
        name_or_path, cache_dir=overrides.pop("cache_dir", None), revision=overrides.pop("revision", None)
    )
    config = hub.read_config(directory)
    if not isinstance(config, dict):
        raise ValueError(f"{directory}/config.json must be a JSON object of config fields; got {type(config).__name__}")
    model_type = config.get("model_type")
    if model_type == "td3-actor":
        from maskdp_zoo.experts.actor import ExpertActor

        if overrides:
            raise ValueError(f"TD3 experts take no overrides; got {sorted(overrides)}")
        return ExpertActor.from_dir(directory)
    if model_type not in POLICY_CLASSES:
        raise ValueError(
            f"{directory}/config.json has model_type {model_type!r}; known: {sorted(POLICY_CLASSES) + ['td3-actor']}"
        )
    return POLICY_CLASSES[model_type].from_pretrained(directory, **overrides)


__all__ = ["Policy", "MaskDP", "GoalMLP", "GoalGPT", "GPT", "OfflineTD3", "POLICY_CLASSES", "from_pretrained"]
