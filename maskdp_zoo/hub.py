"""Where checkpoints come from: a local directory, a bundled name, or a Hub repo id.

Resolution order for `name_or_path`:
1. an existing local directory holding `config.json`;
2. a bundled name from `checkpoints/` (e.g. ``maskdp-walker``, ``td3-walker-walk``);
3. a Hub repo id ``org/name``, read from the local Hub cache, honouring offline mode
   (`HF_HUB_OFFLINE=1`); nothing is downloaded while offline.
"""

from __future__ import annotations

import dataclasses
import importlib.util
import json
import os
from pathlib import Path

CONFIG_NAME = "config.json"
WEIGHTS_NAME = "model.safetensors"
MANIFEST_NAME = "sha256.json"  # {relative path: sha256} of every file that decides how a checkpoint acts


def bundled_dir() -> Path:
    """`$MASKDP_ZOO_CHECKPOINTS`, else the zoo installed with the package (`maskdp_zoo.checkpoints`,
    which is the repository's `checkpoints/` folder in an editable install)."""
    env = os.environ.get("MASKDP_ZOO_CHECKPOINTS")
    if env:
        return Path(env)
    installed = Path(__file__).resolve().parent / "checkpoints"
    if installed.is_dir():
        return installed
    spec = importlib.util.find_spec("maskdp_zoo.checkpoints")
    if spec is not None and spec.submodule_search_locations:
        return Path(next(iter(spec.submodule_search_locations)))
    return Path(__file__).resolve().parent.parent / "checkpoints"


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
    return ValueError(
        f"unknown model {name!r}: {why}. Available bundled models: {', '.join(names) or 'none'}; "
        "or pass a local checkpoint directory."
    )


def resolve(name_or_path: str | os.PathLike, cache_dir: str | None = None, revision: str | None = None) -> Path:
    """Return the local directory of a checkpoint, or raise a ValueError listing what is available."""
    if not isinstance(name_or_path, (str, os.PathLike)):
        raise TypeError(f"a model is named by a str or a path; got {type(name_or_path).__name__}")
    if isinstance(name_or_path, str) and not name_or_path.strip():
        raise _unknown(name_or_path, "the name is empty")
    candidate = Path(name_or_path)
    if candidate.is_dir():
        if not (candidate / CONFIG_NAME).exists():
            raise FileNotFoundError(f"{candidate} is a directory but has no {CONFIG_NAME}")
        return candidate
    if candidate.is_file():
        raise ValueError(f"{candidate} is a file; pass the checkpoint's directory (the one holding {CONFIG_NAME})")
    name = str(name_or_path).replace(os.sep, "/")
    if (
        isinstance(name_or_path, os.PathLike)
        or name.startswith((".", "/", "~"))
        or name.endswith("/")
        or name.count("/") > 1
    ):
        # a path, not a name: never replaced by a bundled model that shares its last part
        raise _unknown(name, "there is no checkpoint directory at that path")
    if "/" not in name:  # a bundled name, or nothing
        if (bundled_dir() / name / CONFIG_NAME).exists():
            return bundled_dir() / name
        raise _unknown(name, "it is not a local directory, a bundled name, or a Hub repo id 'org/name'")
    from huggingface_hub import constants, snapshot_download

    offline = constants.HF_HUB_OFFLINE
    try:
        return Path(
            snapshot_download(
                name,
                revision=revision,
                cache_dir=cache_dir,
                local_files_only=offline,
                allow_patterns=["*.json", "*.safetensors", "*.md"],
            )
        )
    except Exception as err:  # network errors, missing repo, not in the offline cache
        mode = (
            "offline (HF_HUB_OFFLINE=1) and not in the local Hub cache"
            if offline
            else f"the Hub lookup failed ({type(err).__name__})"
        )
        raise _unknown(name, mode) from err


def list_models() -> list[dict]:
    """The bundled checkpoints: name, model_type, domain (and task for experts). A folder whose
    config.json cannot be read is listed too, with an "error" saying why (and no type), so one
    broken checkpoint does not hide the others."""
    rows = []
    for name in bundled_names():
        row = {"name": name, "model_type": None, "domain": None, "task": "", "path": str(bundled_dir() / name)}
        try:
            cfg = read_config(bundled_dir() / name)
            if not isinstance(cfg, dict):
                raise ValueError(f"{name}/{CONFIG_NAME} holds a JSON {type(cfg).__name__}; expected an object")
        except (OSError, ValueError) as err:
            row["error"] = str(err)
        else:
            row.update(model_type=cfg.get("model_type"), domain=cfg.get("domain"), task=cfg.get("task", ""))
        rows.append(row)
    return rows


def manifest_files(directory: str | os.PathLike) -> list[str]:
    """The files a checkpoint's manifest covers: config.json and every .safetensors file
    (weights, an expert's snapshots) outside nested checkpoints (an expert's `latest/` has its
    own manifest), as paths relative to `directory`. Model cards and result
    files are documentation and are left out."""
    directory = Path(directory)
    files = [CONFIG_NAME] if (directory / CONFIG_NAME).exists() else []

    def own(path: Path) -> bool:  # not inside a nested checkpoint (a folder with its own config.json)
        return not any(
            (directory / parent / CONFIG_NAME).exists()
            for parent in path.relative_to(directory).parents
            if parent != Path(".")
        )

    return files + sorted(str(p.relative_to(directory)) for p in directory.rglob("*.safetensors") if own(p))


def write_manifest(directory: str | os.PathLike) -> Path:
    """Record the sha256 of each of `manifest_files(directory)` in `<directory>/sha256.json`."""
    from maskdp_zoo.fileio import atomic_write_text, sha256

    directory = Path(directory)
    sums = {name: sha256(directory / name) for name in manifest_files(directory)}
    return atomic_write_text(directory / MANIFEST_NAME, json.dumps(sums, indent=2, sort_keys=True) + "\n")


def verify_manifest(directory: str | os.PathLike) -> bool:
    """Check every file `<directory>/sha256.json` lists against its recorded sha256. Returns False
    when there is no manifest (nothing to check against); raises a ValueError naming the file on
    any mismatch, missing file or unreadable manifest."""
    from maskdp_zoo.fileio import sha256

    directory = Path(directory)
    path = directory / MANIFEST_NAME
    if not path.exists():
        return False
    try:
        sums = json.loads(path.read_text())
        if not isinstance(sums, dict):
            raise ValueError("not a JSON object")
    except ValueError as err:
        raise ValueError(f"{path} is not a readable manifest ({err}); the checkpoint may be corrupt") from err
    for name, want in sorted(sums.items()):
        file = directory / name
        if not file.is_file():
            raise ValueError(f"{directory}: {name} is listed in {MANIFEST_NAME} but missing")
        if sha256(file) != want:
            raise ValueError(
                f"{file} does not match the sha256 recorded in {MANIFEST_NAME}: the file is "
                "corrupt or truncated, or was changed after saving. Re-download or re-export the "
                "checkpoint."
            )
    return True


def upgrade_checkpoint(directory: str | os.PathLike) -> dict:
    """The explicit upgrade path for a checkpoint saved by an older maskdp-zoo, whose config.json
    is flat: its acting fields move under "acting", and fields this version dropped are removed
    where they hold the one value it implements (`REMOVED_FIELDS`). Then the sha256 manifest is
    (re)written. Returns what changed, {field: (old, new)}. Refuses a config that would then not
    load (a dropped field with another value, a missing field), leaving the directory as it was."""
    from maskdp_zoo.fileio import atomic_write_text
    from maskdp_zoo.models.configs import ACTING_FIELDS, CONFIG_CLASSES, REMOVED_FIELDS, ActingConfig

    directory = Path(directory)
    config = read_config(directory)
    cls = CONFIG_CLASSES.get(config.get("model_type")) if isinstance(config, dict) else None
    changes = {}
    if cls is not None:
        config = dict(config)
        unsupported = {k: config[k] for k in REMOVED_FIELDS if k in config and config[k] != REMOVED_FIELDS[k]}
        if unsupported:
            raise ValueError(
                f"{directory}: trained with {unsupported}, which this version no longer implements "
                f"(it supports only {[f'{k}={REMOVED_FIELDS[k]!r}' for k in unsupported]}); cannot upgrade"
            )
        for k in [k for k in REMOVED_FIELDS if k in config]:
            changes[k] = (config.pop(k), None)
        flat = {k: config.pop(k) for k in ACTING_FIELDS if k in config}
        if flat:
            config["acting"] = {**config.get("acting", {}), **flat}
            changes.update({k: (v, f"acting.{k}") for k, v in flat.items()})
            if config["model_type"] != "maskdp":  # the baselines read multigoal_slack only; the
                # fields their configs never had are recorded at their defaults
                unread = {k: v for k, v in dataclasses.asdict(ActingConfig()).items() if k not in config["acting"]}
                config["acting"].update(unread)
                changes.update({k: (None, f"acting.{k}") for k in unread})
        if changes:
            try:
                cls.from_dict(config, require_all=True)  # the upgraded config must load
            except ValueError as err:
                raise ValueError(f"{directory}: cannot upgrade: {err}") from None
            atomic_write_text(directory / CONFIG_NAME, json.dumps(config, indent=2, sort_keys=True) + "\n")
    write_manifest(directory)
    return changes
