"""maskdp-zoo: MaskDP policies, Gymnasium goal/prompt envs over dm-control, and a model zoo.

    policy = maskdp_zoo.MaskDP.from_pretrained("maskdp-walker")
    action = policy.act(obs)            # obs from maskdp/<domain>-<task>-goal-v0 and friends
    maskdp_zoo.evaluate(policy, "walker-walk", "goal")   # the paper's protocol on a bundled suite

Importing this package registers the `maskdp/...` Gymnasium ids (via the `maskdp_envs` package).
"""

import maskdp_envs  # noqa: F401  (registers the environments)
from maskdp_zoo.lazy import lazy_attributes

# The public names, imported on first use (PEP 562), so that `maskdp-zoo --help`, a CLI usage
# error or `import maskdp_envs` alone do not pay for importing torch.
_LAZY = {
    "TrajectoryDataset": "maskdp_zoo.data",
    "collect": "maskdp_zoo.data",
    "read_episodes": "maskdp_zoo.data",
    "write_episode": "maskdp_zoo.data",
    "evaluate": "maskdp_zoo.evaluation",
    "list_models": "maskdp_zoo.hub",
    "ActingConfig": "maskdp_zoo.models.configs",
    "GoalGPTConfig": "maskdp_zoo.models.configs",
    "GoalMLPConfig": "maskdp_zoo.models.configs",
    "GPTConfig": "maskdp_zoo.models.configs",
    "MaskDPConfig": "maskdp_zoo.models.configs",
    "OfflineTD3Config": "maskdp_zoo.models.configs",
    "TrainConfig": "maskdp_zoo.models.configs",
    "preset": "maskdp_zoo.models.configs",
    "GPT": "maskdp_zoo.policies",
    "GoalGPT": "maskdp_zoo.policies",
    "GoalMLP": "maskdp_zoo.policies",
    "MaskDP": "maskdp_zoo.policies",
    "OfflineTD3": "maskdp_zoo.policies",
    "Policy": "maskdp_zoo.policies",
    "from_pretrained": "maskdp_zoo.policies",
    "fit": "maskdp_zoo.training",
}


__getattr__ = lazy_attributes("maskdp_zoo", _LAZY, globals())


def __dir__():
    return sorted(set(globals()) | set(_LAZY))


__version__ = "0.1.0"
__all__ = [
    "MaskDP",
    "GoalMLP",
    "GoalGPT",
    "GPT",
    "OfflineTD3",
    "Policy",
    "from_pretrained",
    "list_models",
    "preset",
    "ActingConfig",
    "MaskDPConfig",
    "GoalMLPConfig",
    "GoalGPTConfig",
    "GPTConfig",
    "OfflineTD3Config",
    "TrainConfig",
    "evaluate",
    "fit",
    "collect",
    "TrajectoryDataset",
    "read_episodes",
    "write_episode",
    "__version__",
]
