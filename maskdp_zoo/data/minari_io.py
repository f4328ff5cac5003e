"""Our ExoRL-format datasets to and from Minari, the maintained successor of D4RL's format.

Mapping, for an episode of L steps (ExoRL rows 0..L, row 0 the reset):

| Minari                  | ExoRL episode                                   |
|-------------------------|-------------------------------------------------|
| observations [L+1, D]   | observation                                     |
| actions [L, A]          | action[1:] (row 0 holds zeros: no action led to the reset) |
| rewards [L]             | reward[1:]                                      |
| terminations [L]        | discount[1:] == 0                               |
| truncations [L]         | the last step, when the episode did not terminate |
| infos["physics"] [L+1, P] | physics                                       |

The dataset's env spec is our registered task env (``maskdp/<domain>-<task>-v0``), so
Minari's ``recover_environment()`` gives it back. Everything stays local: datasets live under
`root` (default: Minari's own, ``$MINARI_DATASETS_PATH`` or ``~/.minari/datasets``) and
nothing is downloaded.
"""

from __future__ import annotations

import json
import os
import shutil
import tempfile
from contextlib import contextmanager
from pathlib import Path

import numpy as np


def _minari():
    try:
        import minari
    except ImportError:
        raise ImportError('Minari export needs the minari extra: pip install "maskdp-zoo[minari]"') from None
    return minari


def datasets_root(root=None) -> Path:
    """Where Minari keeps local datasets: `root`, else its own default."""
    return Path(root or os.environ.get("MINARI_DATASETS_PATH") or Path.home() / ".minari" / "datasets")


@contextmanager
def _root(root):
    """Point Minari at `root` for the duration (its functions read the variable at call time)."""
    if root is None:
        yield
        return
    before = os.environ.get("MINARI_DATASETS_PATH")
    os.environ["MINARI_DATASETS_PATH"] = str(root)
    try:
        yield
    finally:
        if before is None:
            os.environ.pop("MINARI_DATASETS_PATH", None)
        else:
            os.environ["MINARI_DATASETS_PATH"] = before


def to_minari(directory, dataset_id: str, root=None, env_id: str | None = None, description: str | None = None):
    """Write the episodes of one of our dataset directories as the Minari dataset `dataset_id`
    (``namespace/name-v<N>``, e.g. ``maskdp/walker-walk-exploratory-v0``); returns it.
    `env_id` defaults to the task env named by the directory's metadata. An id that already
    exists is refused. The dataset is written in a hidden folder of the root and moved into
    place whole, so an export stopped part way leaves no dataset under the id."""
    import gymnasium as gym

    import maskdp_zoo  # noqa: F401  (registers the envs)
    from maskdp_zoo.data.episodes import read_episodes, read_metadata

    minari = _minari()
    from minari.data_collector import EpisodeBuffer

    target = datasets_root(root) / dataset_id
    if target.exists():
        raise FileExistsError(
            f"a Minari dataset {dataset_id} already exists at {target}"
            f"{'' if (target / 'data' / 'metadata.json').exists() else ' (incomplete: an export stopped part way)'}; "
            "export under another version (-v<N>) or delete that folder"
        )
    meta = read_metadata(directory)
    if env_id is None:
        if not meta.get("domain") or not meta.get("task"):
            raise ValueError(f"{directory} has no metadata naming its domain and task; pass env_id=")
        env_id = f"maskdp/{meta['domain']}-{meta['task']}-v0"
    env = gym.make(env_id)
    buffers = []
    for i, ep in enumerate(read_episodes(directory)):
        terminated = np.asarray(ep["discount"], np.float32).reshape(-1)[1:] == 0
        truncated = np.zeros_like(terminated)
        if not terminated[-1]:
            truncated[-1] = True
        buffers.append(
            EpisodeBuffer(
                id=i,
                observations=np.asarray(ep["observation"], np.float32),
                actions=np.asarray(ep["action"], np.float32)[1:],
                rewards=np.asarray(ep["reward"], np.float32).reshape(-1)[1:],
                terminations=terminated,
                truncations=truncated,
                infos={"physics": np.asarray(ep["physics"], np.float64)},
            )
        )
    text = description or f"maskdp-zoo dataset {meta.get('domain')}-{meta.get('task')} ({meta.get('kind')})"
    # Written in a hidden staging root (Minari lists no hidden folders) and moved into place
    # whole, so a write stopped part way leaves no dataset under `dataset_id` behind.
    datasets_root(root).mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(prefix=STAGING_PREFIX, dir=datasets_root(root)))
    try:
        with _root(staging):
            _create(minari, dataset_id, buffers, env, meta, text)
        from minari.dataset.minari_dataset import parse_dataset_id
        from minari.namespace import create_namespace, list_local_namespaces

        with _root(root):  # the namespace's own record, as Minari makes it
            namespace = parse_dataset_id(dataset_id)[0]
            if namespace is not None and namespace not in list_local_namespaces():
                create_namespace(namespace)
        os.replace(staging / dataset_id, target)
    finally:
        shutil.rmtree(staging, ignore_errors=True)
    with _root(root):
        return minari.load_dataset(dataset_id)


STAGING_PREFIX = ".maskdp-export-"


def _create(minari, dataset_id: str, buffers, env, meta: dict, text: str):
    return minari.create_dataset_from_buffers(
        dataset_id,
        buffers,
        env=env.spec,
        algorithm_name=str(meta.get("kind", "maskdp-zoo")),
        author="maskdp-zoo",
        author_email="maskdp-zoo@users.noreply.github.com",
        code_permalink="https://github.com/maskdp-zoo/maskdp-zoo",
        eval_env=env.spec,
        description=text + "\n\nmaskdp-zoo metadata: " + json.dumps(meta, sort_keys=True),
        data_format="hdf5",
    )


def from_minari(dataset_id: str, root=None) -> list[dict[str, np.ndarray]]:
    """The episodes of a local Minari dataset in our ExoRL layout (see the table above);
    `physics` is included when the dataset's infos hold it. Flat Box observations only."""
    minari = _minari()
    with _root(root):
        local = minari.list_local_datasets()
        if dataset_id not in local:
            raise FileNotFoundError(
                f"no local Minari dataset {dataset_id!r} under {datasets_root(root)} "
                f"(found: {sorted(local) or 'none'}); nothing is downloaded"
            )
        try:  # h5py reports a damaged file as an OSError or KeyError, at load or at the first read
            dataset = minari.load_dataset(dataset_id)
            read = list(dataset.iterate_episodes())
        except (OSError, KeyError, ValueError) as e:
            raise ValueError(
                f"the local Minari dataset {dataset_id!r} under {datasets_root(root)} cannot be read "
                f"({type(e).__name__}: {e}); if an export of it was stopped part way, delete "
                f"{datasets_root(root) / dataset_id} and export it again"
            ) from e
    return [_ours(dataset_id, ep) for ep in read]


def _ours(dataset_id: str, ep) -> dict[str, np.ndarray]:
    """One Minari episode in our ExoRL layout."""
    obs = np.asarray(ep.observations)
    if obs.dtype == object or obs.ndim != 2:
        raise ValueError(f"{dataset_id} has non-flat observations; a TrajectoryDataset needs [L+1, D] arrays")
    L = len(ep.actions)
    actions = np.asarray(ep.actions, np.float32).reshape(L, -1)
    out = {
        "observation": obs.astype(np.float32),
        "action": np.concatenate([np.zeros((1, actions.shape[1]), np.float32), actions]),
        "reward": np.concatenate([[0.0], np.asarray(ep.rewards, np.float32)]).astype(np.float32)[:, None],
        "discount": np.concatenate([[1.0], 1.0 - np.asarray(ep.terminations, np.float32)]).astype(np.float32)[:, None],
    }
    if "physics" in ep.infos:
        out["physics"] = np.asarray(ep.infos["physics"], np.float64)
    return out
