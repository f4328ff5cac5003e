"""The one strict way weights come into a module: a safetensors file (never pickle), every
tensor present, none extra, each of the module's shape and finite; dtypes are cast to the module's."""

from __future__ import annotations

import os
from pathlib import Path

import torch
from torch import nn


def load_weights(module: nn.Module, path: str | os.PathLike, what: str = "") -> None:
    """Load `path` into `module` strictly. A missing file is FileNotFoundError; an unreadable
    one, or one of another layout, a ValueError that names the file and what differs."""
    from safetensors import SafetensorError
    from safetensors.torch import load_file

    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"no weights at {path}")
    try:
        state = load_file(str(path))
    except (SafetensorError, OSError, ValueError) as err:
        raise ValueError(f"{path} is not a readable safetensors file (corrupt or truncated): {err}") from err
    load_state_strict(module, state, source=f"{path}{' ' + what if what else ''}")


def non_finite(state: dict[str, torch.Tensor]) -> list[str]:
    """The names of the floating-point tensors of `state` that hold NaN or inf."""
    return [k for k, v in state.items() if v.is_floating_point() and not bool(torch.isfinite(v).all())]


def load_state_strict(module: nn.Module, state: dict[str, torch.Tensor], source: str = "state dict") -> None:
    """Load a state dict; missing, unexpected, mis-shaped or non-finite tensors are a ValueError."""
    own = module.state_dict()
    missing = sorted(set(own) - set(state))
    unexpected = sorted(set(state) - set(own))
    if missing or unexpected:
        raise ValueError(
            f"{source} does not match this model's layout: "
            f"missing weights {missing[:8]}{' ...' if len(missing) > 8 else ''}, "
            f"unexpected weights {unexpected[:8]}{' ...' if len(unexpected) > 8 else ''}"
        )
    wrong = [f"{k}: {tuple(state[k].shape)} vs {tuple(v.shape)}" for k, v in own.items() if state[k].shape != v.shape]
    if wrong:
        raise ValueError(f"{source} has tensors of the wrong shape for this config (file vs model): {wrong[:5]}")
    bad = non_finite(state)
    if bad:
        more = " ..." if len(bad) > 5 else ""
        raise ValueError(f"{source} holds NaN or inf in {bad[:5]}{more}; weights must be finite")
    module.load_state_dict({k: v.to(own[k].dtype) for k, v in state.items()}, strict=True)
