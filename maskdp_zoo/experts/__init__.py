"""TD3 experts for the MaskDP tasks: the algorithm (`td3`), the training loop (`train`)
and `ExpertActor`, which loads an exported expert and acts."""

from maskdp_zoo.experts.actor import ExpertActor
from maskdp_zoo.experts.td3 import TD3Agent, TD3Config

__all__ = ["ExpertActor", "TD3Agent", "TD3Config"]
