"""Training: `fit` (the loop every policy shares, single process or DDP) and its checkpoints."""

from maskdp_zoo.training.checkpoint import load_training_state, read_training_state, save_training_state
from maskdp_zoo.training.fit import fit

__all__ = ["fit", "save_training_state", "load_training_state", "read_training_state"]
