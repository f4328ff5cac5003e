"""TD3 experts for the MaskDP tasks: the algorithm (`td3`), the training loop (`train`)
and `ExpertActor`, which loads an exported expert and acts. Names are imported on first use."""

import importlib

_LAZY = {
    "ExpertActor": "maskdp_zoo.experts.actor",
    "TD3Agent": "maskdp_zoo.experts.td3",
    "TD3Config": "maskdp_zoo.experts.config",
}


def __getattr__(name: str):
    if name in _LAZY:
        value = getattr(importlib.import_module(_LAZY[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'maskdp_zoo.experts' has no attribute {name!r}")


__all__ = ["ExpertActor", "TD3Agent", "TD3Config"]
