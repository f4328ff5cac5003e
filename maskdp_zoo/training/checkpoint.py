"""Training-state checkpoints: safetensors for tensors, JSON for everything else. No pickle.

A checkpoint in `run_dir` is two files:

- ``checkpoint-<step>.safetensors``: model weights and buffers (``model.<name>``), the
  optimizer's per-parameter state (``optim.<param name>.exp_avg`` / ``exp_avg_sq`` / ``step``)
  and the torch RNG states as uint8 tensors (``rng.torch``, ``rng.cuda.<i>``);
- ``checkpoint.json``: the step, the numpy bit-generator state, the loss log, the training
  arguments and the name of the tensors file.

The tensors file is written first and ``checkpoint.json`` last, each to a temp file then
`os.replace`d, so a crash at any moment leaves ``checkpoint.json`` naming a complete pair.
Older tensors files are deleted after the pointer moves on.
"""
from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import torch
from safetensors import safe_open
from safetensors.torch import save_file

from maskdp_zoo.fileio import atomic_write

STATE_NAME = "checkpoint.json"


def _cpu(t: torch.Tensor) -> torch.Tensor:
    return t.detach().cpu().contiguous().clone()  # clone: safetensors refuses shared storage


def save_training_state(run_dir, step: int, model: torch.nn.Module, optimizer: torch.optim.Optimizer,
                        rng: np.random.Generator, extra: dict[str, Any] | None = None) -> Path:
    """Write the full training state at `step`; returns the path of ``checkpoint.json``."""
    run_dir = Path(run_dir)
    run_dir.mkdir(parents=True, exist_ok=True)
    tensors = {f"model.{k}": _cpu(v) for k, v in model.state_dict().items()}
    names = {id(p): n for n, p in model.named_parameters()}
    scalars: dict[str, dict[str, Any]] = {}
    for p, state in optimizer.state.items():
        for key, value in state.items():
            if torch.is_tensor(value):
                tensors[f"optim.{names[id(p)]}.{key}"] = _cpu(value)
            else:
                scalars.setdefault(names[id(p)], {})[key] = value
    tensors["rng.torch"] = torch.get_rng_state()
    if torch.cuda.is_available() and torch.cuda.is_initialized():
        for i, s in enumerate(torch.cuda.get_rng_state_all()):
            tensors[f"rng.cuda.{i}"] = s
    tensors_name = f"checkpoint-{step:09d}.safetensors"
    atomic_write(run_dir / tensors_name, lambda p: save_file(tensors, p, metadata={"step": str(step)}))
    groups = [{k: v for k, v in g.items() if k != "params"} for g in optimizer.state_dict()["param_groups"]]
    meta = {"step": step, "tensors": tensors_name, "numpy_rng": rng.bit_generator.state,
            "optimizer": type(optimizer).__name__, "param_groups": groups, "optim_scalars": scalars,
            **(extra or {})}
    text = json.dumps(meta, indent=1, default=_json_default)
    atomic_write(run_dir / STATE_NAME, lambda p: Path(p).write_text(text))
    for old in run_dir.glob("checkpoint-*.safetensors"):
        if old.name != tensors_name:
            old.unlink(missing_ok=True)
    return run_dir / STATE_NAME


def _json_default(x):
    if isinstance(x, (np.integer, np.floating)):
        return x.item()
    if isinstance(x, (tuple, np.ndarray)):
        return list(x)
    raise TypeError(f"cannot write {type(x).__name__} to a checkpoint's JSON")


def read_training_state(run_dir) -> tuple[dict[str, torch.Tensor], dict[str, Any]] | None:
    """The (tensors, meta) of the last checkpoint in `run_dir`, or None if there is none."""
    path = Path(run_dir) / STATE_NAME
    if not path.exists():
        return None
    meta = json.loads(path.read_text())
    with safe_open(str(Path(run_dir) / meta["tensors"]), framework="pt") as f:
        if (f.metadata() or {}).get("step") != str(meta["step"]):
            raise ValueError(f"{path} and {meta['tensors']} disagree about the step; the checkpoint is corrupt")
        tensors = {k: f.get_tensor(k) for k in f.keys()}
    return tensors, meta


def load_training_state(run_dir, model: torch.nn.Module, optimizer: torch.optim.Optimizer,
                        rng: np.random.Generator, restore_torch_rng: bool = True) -> dict[str, Any] | None:
    """Restore model, optimizer, numpy rng (in place) and torch RNG from `run_dir`.

    Returns the checkpoint's JSON dict (step, loss log, ...) or None when there is no checkpoint."""
    found = read_training_state(run_dir)
    if found is None:
        return None
    tensors, meta = found
    own = model.state_dict()
    weights = {k[len("model."):]: v for k, v in tensors.items() if k.startswith("model.")}
    if set(weights) != set(own):
        raise ValueError(f"checkpoint in {run_dir} does not match this model: missing "
                         f"{sorted(set(own) - set(weights))[:5]}, unexpected {sorted(set(weights) - set(own))[:5]}")
    model.load_state_dict(weights, strict=True)
    if meta.get("optimizer") != type(optimizer).__name__:
        raise ValueError(f"checkpoint was trained with {meta.get('optimizer')}; this run uses {type(optimizer).__name__}")
    names = [n for n, _ in model.named_parameters()]
    index = {n: i for i, n in enumerate(names)}
    state: dict[int, dict[str, Any]] = {}
    for k, v in tensors.items():
        if k.startswith("optim."):
            name, key = k[len("optim."):].rsplit(".", 1)
            state.setdefault(index[name], {})[key] = v
    for name, values in meta.get("optim_scalars", {}).items():
        state.setdefault(index[name], {}).update(values)
    sd = optimizer.state_dict()  # keeps this run's hyperparameters; params are numbered as in named_parameters
    if len(sd["param_groups"]) != 1 or sd["param_groups"][0]["params"] != list(range(len(names))):
        raise ValueError("load_training_state expects one param group holding model.parameters() in order")
    optimizer.load_state_dict({"state": state, "param_groups": sd["param_groups"]})
    rng.bit_generator.state = meta["numpy_rng"]
    if restore_torch_rng:
        torch.set_rng_state(tensors["rng.torch"])
        cuda = sorted((int(k.rsplit(".", 1)[1]), v) for k, v in tensors.items() if k.startswith("rng.cuda."))
        if cuda and torch.cuda.is_available():
            torch.cuda.set_rng_state_all([v for _, v in cuda][: torch.cuda.device_count()])
    return meta
