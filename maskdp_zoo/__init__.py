"""maskdp-zoo: MaskDP policies, Gymnasium goal/prompt envs over dm-control, and a model zoo.

    policy = maskdp_zoo.MaskDP.from_pretrained("maskdp-walker")
    action = policy.act(obs)            # obs from maskdp/<domain>-<task>-goal-v0 and friends
    maskdp_zoo.evaluate(policy, "walker-walk", "goal")   # the paper's protocol on a bundled suite

Importing this package registers the `maskdp/...` Gymnasium ids (via the `maskdp_envs` package).
"""

import maskdp_envs  # noqa: F401  (registers the environments)
from maskdp_zoo.data import TrajectoryDataset, collect, read_episodes, write_episode
from maskdp_zoo.evaluation import evaluate
from maskdp_zoo.hub import list_models
from maskdp_zoo.models.configs import (
    ActingConfig,
    GoalGPTConfig,
    GoalMLPConfig,
    GPTConfig,
    MaskDPConfig,
    TrainConfig,
    preset,
)
from maskdp_zoo.policies import GPT, GoalGPT, GoalMLP, MaskDP, Policy, from_pretrained
from maskdp_zoo.training import fit

__version__ = "0.1.0"
__all__ = [
    "MaskDP",
    "GoalMLP",
    "GoalGPT",
    "GPT",
    "Policy",
    "from_pretrained",
    "list_models",
    "preset",
    "ActingConfig",
    "MaskDPConfig",
    "GoalMLPConfig",
    "GoalGPTConfig",
    "GPTConfig",
    "TrainConfig",
    "evaluate",
    "fit",
    "collect",
    "TrajectoryDataset",
    "read_episodes",
    "write_episode",
    "__version__",
]
