"""Where checkpoints come from: a local directory, a bundled name, or a Hub repo id.

Resolution order for `name_or_path`:
1. an existing local directory holding `config.json`;
2. a bundled name from `checkpoints/` (e.g. ``maskdp-walker``, ``td3-walker-walk``);
3. a Hub repo id ``org/name``, read from the local Hub cache, honouring offline mode
   (`HF_HUB_OFFLINE=1`); nothing is downloaded while offline.
"""
from __future__ import annotations

import json
import os
from pathlib import Path

CONFIG_NAME = "config.json"
WEIGHTS_NAME = "model.safetensors"


def bundled_dir() -> Path:
    """`$MASKDP_ZOO_CHECKPOINTS`, else the repository's `checkpoints/` folder."""
    env = os.environ.get("MASKDP_ZOO_CHECKPOINTS")
    return Path(env) if env else Path(__file__).resolve().parent.parent / "checkpoints"


def bundled_names() -> list[str]:
    root = bundled_dir()
    return sorted(p.parent.name for p in root.glob(f"*/{CONFIG_NAME}")) if root.is_dir() else []


def read_config(directory: str | os.PathLike) -> dict:
    path = Path(directory) / CONFIG_NAME
    try:
        return json.loads(path.read_text())
    except FileNotFoundError:
        raise FileNotFoundError(f"{directory} has no {CONFIG_NAME}: not a maskdp-zoo checkpoint") from None
    except json.JSONDecodeError as err:
        raise ValueError(f"{path} is not valid JSON ({err}); the checkpoint may be corrupt or truncated") from err


def _unknown(name: str, why: str) -> ValueError:
    names = bundled_names()
    return ValueError(f"unknown model {name!r}: {why}. Available bundled models: {', '.join(names) or 'none'}; "
                      "or pass a local checkpoint directory.")


def resolve(name_or_path: str | os.PathLike, cache_dir: str | None = None, revision: str | None = None) -> Path:
    """Return the local directory of a checkpoint, or raise a ValueError listing what is available."""
    candidate = Path(name_or_path)
    if candidate.is_dir():
        if not (candidate / CONFIG_NAME).exists():
            raise FileNotFoundError(f"{candidate} is a directory but has no {CONFIG_NAME}")
        return candidate
    name = str(name_or_path)
    bundled = bundled_dir() / name
    if (bundled / CONFIG_NAME).exists():
        return bundled
    if name.count("/") != 1 or name.startswith((".", "/")):
        raise _unknown(name, "it is not a local directory, a bundled name, or a Hub repo id 'org/name'")
    from huggingface_hub import constants, snapshot_download

    offline = constants.HF_HUB_OFFLINE
    try:
        return Path(snapshot_download(name, revision=revision, cache_dir=cache_dir, local_files_only=offline,
                                      allow_patterns=["*.json", "*.safetensors", "*.md"]))
    except Exception as err:  # network errors, missing repo, not in the offline cache
        mode = "offline (HF_HUB_OFFLINE=1) and not in the local Hub cache" if offline else f"the Hub lookup failed ({type(err).__name__})"
        raise _unknown(name, mode) from err


def list_models() -> list[dict]:
    """The bundled checkpoints: name, model_type, domain (and task for experts)."""
    rows = []
    for name in bundled_names():
        cfg = read_config(bundled_dir() / name)
        rows.append({"name": name, "model_type": cfg.get("model_type"), "domain": cfg.get("domain"),
                     "task": cfg.get("task", ""), "path": str(bundled_dir() / name)})
    return rows
