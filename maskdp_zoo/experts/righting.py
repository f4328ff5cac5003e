"""Compose an expert from two TD3 actors of one quadruped task: one trained from the task's own
starts, which walks or runs well once upright, and one trained from upside-down starts only
(`TD3Config.train_starts="upside-down"`), which rights the body. The composed expert acts with
the righting actor while the observed torso_upright is at or below a threshold, and with the
other one everywhere else: one policy on the task's own observation, measured on the task's
own random starts and reward.

    maskdp-zoo train-expert --compose-righting RIGHTING_DIR --from UPRIGHT_DIR \\
        --export-dir OUT --switch-at 0.0 --episodes 20
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np

from maskdp_zoo.experts.actor import CONFIG_FILE, RIGHTING_FILE, WEIGHTS_FILE, ExpertActor
from maskdp_zoo.experts.export import QUADRUPED_UPRIGHT, measure_export
from maskdp_zoo.fileio import atomic_write, atomic_write_text
from maskdp_zoo.hub import write_manifest


def compose_righting(
    upright_dir: str | Path,
    righting_dir: str | Path,
    out_dir: str | Path,
    at_or_below: float = 0.0,
    episodes: int = 20,
    seed: int = 0,
) -> np.ndarray:
    """Write the composed expert to `out_dir` (the upright expert's weights, snapshots and
    training curve, its config.json with a "righting" block, and righting.safetensors), measure
    it over `episodes` full episodes from reset seeds seed.. (by start orientation) and write its
    card. Returns the returns. Both experts must be for the same quadruped task."""
    up, right = ExpertActor.from_dir(upright_dir), ExpertActor.from_dir(righting_dir)
    if up.task != right.task or up.task is None or up.task[0] != "quadruped":
        raise ValueError(f"both experts must be for one quadruped task; got {up.task} and {right.task}")
    if up.config.get("righting") or right.config.get("righting"):
        raise ValueError("compose from two plain actors; one of these already carries a righting actor")
    if not -1.0 <= at_or_below <= 1.0:
        raise ValueError(f"--switch-at is a torso_upright value in [-1, 1]; got {at_or_below}")
    upright_dir, righting_dir, out = Path(upright_dir), Path(righting_dir), Path(out_dir)
    if out.resolve() in (upright_dir.resolve(), righting_dir.resolve()):
        raise ValueError(f"--export-dir {out} must differ from both source experts")
    out.mkdir(parents=True, exist_ok=True)
    for name in (WEIGHTS_FILE, "training_curve.csv"):
        if (upright_dir / name).exists():
            atomic_write(out / name, lambda tmp, name=name: Path(tmp).write_bytes((upright_dir / name).read_bytes()))
    atomic_write(out / RIGHTING_FILE, lambda tmp: Path(tmp).write_bytes((righting_dir / WEIGHTS_FILE).read_bytes()))
    if (upright_dir / "snapshots").is_dir():
        shutil.copytree(upright_dir / "snapshots", out / "snapshots", dirs_exist_ok=True)
    config = {k: v for k, v in up.config.items() if not k.startswith("eval_") and k != "selected"}
    rc = right.config
    config["righting"] = {
        "hidden_sizes": list(rc["hidden_sizes"]),
        "obs_index": QUADRUPED_UPRIGHT,
        "at_or_below": float(at_or_below),
        "train_steps": rc.get("train_steps"),
        "train_command": rc.get("train_command", ""),
        "seed": rc.get("seed"),
        "hyperparameters": rc.get("hyperparameters", {}),
    }
    config["note"] = (
        f"Two actors: `{RIGHTING_FILE}` (trained from upside-down starts only, "
        f"{rc.get('train_steps')} steps) acts while the observed torso_upright is at or below "
        f"{at_or_below:g}; `{WEIGHTS_FILE}` (trained from the task's own starts) acts everywhere else. "
        "The snapshots and the training curve are the latter's."
    )
    atomic_write_text(out / CONFIG_FILE, json.dumps(config, indent=2) + "\n")
    write_manifest(out)
    return measure_export(out, episodes, seed, expect_task=up.task)
