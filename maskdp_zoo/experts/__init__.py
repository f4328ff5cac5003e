"""TD3 experts for the MaskDP tasks: the algorithm (`td3`), the training loop (`train`)
and `ExpertActor`, which loads an exported expert and acts. Names are imported on first use."""

from maskdp_zoo.lazy import lazy_attributes

_LAZY = {
    "ExpertActor": "maskdp_zoo.experts.actor",
    "TD3Agent": "maskdp_zoo.experts.td3",
    "TD3Config": "maskdp_zoo.experts.config",
}


__getattr__ = lazy_attributes("maskdp_zoo.experts", _LAZY, globals())

__all__ = ["ExpertActor", "TD3Agent", "TD3Config"]
