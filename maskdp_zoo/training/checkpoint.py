"""Training-state checkpoints, of `fit` and of the TD3 expert trainer alike: safetensors for
tensors, JSON for everything else. No pickle.

A checkpoint at step N in `run_dir` is two files (`save_state`):

- ``checkpoint-<N>.safetensors``: the tensors. For `fit`: model weights and buffers
  (``model.<name>``), the optimizer's per-parameter state (``optim.<param name>.exp_avg`` /
  ``exp_avg_sq`` / ``step``) and the torch RNG states as uint8 tensors (``rng.torch``,
  ``rng.cuda.<i>``). For TD3: its agent's networks, targets and Adam states;
- ``checkpoint-<N>.json``: the step, the name of the tensors file and its sha256, and the
  trainer's scalars (for `fit`: the numpy bit-generator state, the loss log, the training
  arguments).

``checkpoint.json`` is a copy of the newest one's JSON. Each file is written atomically (temp
file, fsync, rename, fsync of the folder), the tensors first and ``checkpoint.json`` last, so a
crash at any moment leaves the previous checkpoints whole. The newest `keep` checkpoints are
kept. Reading falls back from a missing, truncated or altered newest checkpoint to the newest
one that verifies, and warns naming what it skipped.
"""

from __future__ import annotations

import json
import re
import warnings
from pathlib import Path
from typing import Any

import numpy as np
import torch
from safetensors import safe_open
from safetensors.torch import save_file

from maskdp_zoo.fileio import atomic_write, sha256
from maskdp_zoo.weights import load_state_strict

STATE_NAME = "checkpoint.json"
_STEP_FILE = re.compile(r"checkpoint-(\d+)\.json$")


def _cpu(t: torch.Tensor) -> torch.Tensor:
    return t.detach().cpu().contiguous().clone()  # clone: safetensors refuses shared storage


def save_training_state(
    run_dir,
    step: int,
    model: torch.nn.Module,
    optimizer: torch.optim.Optimizer,
    rng: np.random.Generator,
    extra: dict[str, Any] | None = None,
    keep: int = 2,
) -> Path:
    """Write the full training state of `fit` at `step` (see `save_state`)."""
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
    groups = [{k: v for k, v in g.items() if k != "params"} for g in optimizer.state_dict()["param_groups"]]
    meta = {
        "numpy_rng": rng.bit_generator.state,
        "optimizer": type(optimizer).__name__,
        "param_groups": groups,
        "optim_scalars": scalars,
        **(extra or {}),
    }
    return save_state(run_dir, step, tensors, meta, keep)


def save_state(run_dir, step: int, tensors: dict[str, torch.Tensor], meta: dict[str, Any], keep: int = 2) -> Path:
    """Write one checkpoint, any trainer's: `tensors` to ``checkpoint-<step>.safetensors``, and
    `meta` (JSON-able) with the step, that file's name and its sha256 to
    ``checkpoint-<step>.json`` and ``checkpoint.json``; keep the newest `keep`. Returns the
    path of ``checkpoint.json``."""
    if keep < 1:
        raise ValueError(f"keep must be >= 1 checkpoint; got {keep}")
    run_dir = Path(run_dir)
    run_dir.mkdir(parents=True, exist_ok=True)
    tensors_name = f"checkpoint-{step:09d}.safetensors"
    atomic_write(run_dir / tensors_name, lambda p: save_file(tensors, p, metadata={"step": str(step)}))
    meta = {"step": step, "tensors": tensors_name, "tensors_sha256": sha256(run_dir / tensors_name), **meta}
    text = json.dumps(meta, indent=1, default=_json_default)
    atomic_write(run_dir / f"checkpoint-{step:09d}.json", lambda p: Path(p).write_text(text))
    atomic_write(run_dir / STATE_NAME, lambda p: Path(p).write_text(text))
    kept = sorted(checkpoint_steps(run_dir), reverse=True)[:keep]
    for old in [*run_dir.glob("checkpoint-*.safetensors"), *run_dir.glob("checkpoint-*.json")]:
        m = re.match(r"checkpoint-(\d+)\.", old.name)
        if m and int(m.group(1)) not in kept and old.name != tensors_name:
            old.unlink(missing_ok=True)
    return run_dir / STATE_NAME


def checkpoint_steps(run_dir) -> list[int]:
    """The steps that have a ``checkpoint-<step>.json`` in `run_dir`."""
    return sorted(int(m.group(1)) for p in Path(run_dir).glob("checkpoint-*.json") if (m := _STEP_FILE.match(p.name)))


def holds_a_run(run_dir) -> bool:
    """Whether `run_dir` holds training state or snapshots of a run."""
    run_dir = Path(run_dir)
    snapshots = run_dir / "snapshots"
    return (
        (run_dir / STATE_NAME).exists()
        or bool(checkpoint_steps(run_dir))
        or (snapshots.is_dir() and any(snapshots.iterdir()))
    )


def remove_stale_temporaries(run_dir) -> list[Path]:
    """Delete the temporary files a crash mid-write left in `run_dir` (``.<name>.<random>.tmp``)."""
    stale = [p for p in Path(run_dir).glob(".*.tmp") if p.is_file()]
    for p in stale:
        p.unlink(missing_ok=True)
    return stale


def _json_default(x):
    if isinstance(x, (np.integer, np.floating)):
        return x.item()
    if isinstance(x, (tuple, np.ndarray)):
        return list(x)
    raise TypeError(f"cannot write {type(x).__name__} to a checkpoint's JSON")


def _read_checkpoint(run_dir: Path, json_path: Path) -> tuple[dict[str, torch.Tensor], dict[str, Any]]:
    """One checkpoint, verified: readable JSON, its tensors file present with the recorded
    sha256 (when recorded) and the same step. Raises ValueError saying what is wrong."""
    try:
        meta = json.loads(json_path.read_text())
        tensors_path = run_dir / meta.get("tensors", meta.get("tensors_file"))  # "tensors_file": older TD3 runs
        step = meta["step"]
    except (OSError, ValueError, KeyError, TypeError) as err:
        raise ValueError(f"{json_path.name} is unreadable or incomplete ({type(err).__name__}: {err})") from err
    if not tensors_path.is_file():
        raise ValueError(f"{json_path.name} names {tensors_path.name}, which is missing")
    if meta.get("tensors_sha256") and sha256(tensors_path) != meta["tensors_sha256"]:
        raise ValueError(
            f"{tensors_path.name} does not match the sha256 {json_path.name} records (truncated or altered)"
        )
    try:
        with safe_open(str(tensors_path), framework="pt") as f:
            if (f.metadata() or {}).get("step") != str(step):
                raise ValueError(f"{json_path.name} and {tensors_path.name} disagree about the step")
            tensors = {k: f.get_tensor(k) for k in f.keys()}
    except ValueError:
        raise
    except Exception as err:  # safetensors raises its own error types for a damaged header
        raise ValueError(f"{tensors_path.name} is not a readable safetensors file ({err})") from err
    return tensors, meta


def read_training_state(run_dir) -> tuple[dict[str, torch.Tensor], dict[str, Any]] | None:
    """The (tensors, meta) of the newest checkpoint in `run_dir` that verifies, or None if there is
    none. Skipping a damaged newer one warns, naming it; if every checkpoint is damaged this
    raises a ValueError listing each, rather than letting a run silently start over."""
    run_dir = Path(run_dir)
    candidates = [run_dir / STATE_NAME] if (run_dir / STATE_NAME).exists() else []
    candidates += [run_dir / f"checkpoint-{s:09d}.json" for s in sorted(checkpoint_steps(run_dir), reverse=True)]
    if not candidates and any(run_dir.glob("checkpoint-*.safetensors")):
        raise ValueError(f"{run_dir} holds checkpoint tensors but no checkpoint JSON; the run's state is incomplete")
    skipped = []
    for path in candidates:
        try:
            tensors, meta = _read_checkpoint(run_dir, path)
        except ValueError as err:
            skipped.append(str(err))
            continue
        if skipped:
            warnings.warn(
                f"{run_dir}: resuming from the checkpoint at step {meta['step']}; skipped: " + "; ".join(skipped),
                stacklevel=3,
            )
        return tensors, meta
    if skipped:
        raise ValueError(
            f"no readable checkpoint in {run_dir}: "
            + "; ".join(skipped)
            + ". Move the run aside to start over, or restore a checkpoint."
        )
    return None


def load_training_state(
    run_dir,
    model: torch.nn.Module,
    optimizer: torch.optim.Optimizer,
    rng: np.random.Generator,
    restore_torch_rng: bool = True,
    check=None,
) -> dict[str, Any] | None:
    """Restore model, optimizer, numpy rng (in place) and torch RNG from `run_dir`.

    Returns the checkpoint's JSON dict (step, loss log, ...) or None when there is no checkpoint.
    Everything that can refuse the checkpoint runs before anything is restored: its optimizer,
    its JSON's fields, and `check(meta)` (the caller's own test, e.g. of the data), so a refused
    resume leaves the caller's model, optimizer and rngs as they were."""
    found = read_training_state(run_dir)
    if found is None:
        return None
    tensors, meta = found
    if meta.get("optimizer") != type(optimizer).__name__:
        raise ValueError(
            f"checkpoint was trained with {meta.get('optimizer')}; this run uses {type(optimizer).__name__}"
        )
    lacking = [k for k in ("numpy_rng", "param_groups") if k not in meta] + [
        k for k in ("rng.torch",) if restore_torch_rng and k not in tensors
    ]
    if lacking:
        raise ValueError(f"the checkpoint at step {meta['step']} in {run_dir} lacks {lacking}; it cannot be resumed")
    if check is not None:
        check(meta)
    weights = {k[len("model.") :]: v for k, v in tensors.items() if k.startswith("model.")}
    load_state_strict(model, weights, source=f"checkpoint in {run_dir}")
    names = [n for n, _ in model.named_parameters()]
    index = {n: i for i, n in enumerate(names)}
    state: dict[int, dict[str, Any]] = {}
    for k, v in tensors.items():
        if k.startswith("optim."):
            name, key = k[len("optim.") :].rsplit(".", 1)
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
