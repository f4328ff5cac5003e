"""Evaluation suites: the starts, goals and prompts that goal/multigoal/prompt envs replay.

A suite is one `.npz` file (loaded with `allow_pickle=False`) holding arrays plus a JSON
`meta` string. It is generated from held-out episodes by the protocol of the MaskDP paper
(see shared REFERENCE.md):

- ``goal``: start index uniform in [0, 900), goal T in [15, 20) steps later, budget T + 3;
- ``multigoal``: goals at offsets 12, 24, 36, 48, 60 after the start, budget offset + 5;
- ``prompt``: start index uniform in [100, 850), the C steps before it as the prompt, and the
  episode's own return over the next 20 / 40 / 60 steps as the reference. `maskdp-zoo suites`
  (which built the bundled suites) then makes the deterministic expert's return from the same
  start the reference, and keeps the episode's own as ``data_return``.

Jaco's episodes last 250 steps, so its starts are drawn from [0, 200) (goal), [0, 180)
(multigoal) and [20, 180) (prompt) instead (`START_RANGES`); offsets and horizons are the same.

Index conventions are ExoRL's: `observation[k]` and `physics[k]` are the state after k steps
(k = 0 is the reset), and `action[k]`, `reward[k]` belong to the step that led into state k.
Episodes are visited in a fresh random order on every pass, so every held-out episode is used.
"""

from __future__ import annotations

import json
import os
import zipfile
import zlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterable, Mapping

import numpy as np

from maskdp_envs import stack
from maskdp_envs.npz import write_npz
from maskdp_envs.tasks import task_spec

FORMAT_VERSION = 1
KINDS = ("goal", "multigoal", "prompt")
BUNDLED_DIR = Path(__file__).parent / "suites"

# The arrays each kind must hold, with their trailing shapes in terms of
# D (obs dim), P (physics dim), A (action dim), K (goals), C (prompt length), H (horizons).
_SCHEMA = {
    "goal": {
        "start_physics": "P",
        "start_obs": "D",
        "goal_obs": "D",
        "goal_physics": "P",
        "offset": "",
        "budget": "",
        "episode": "",
        "start_index": "",
    },
    "multigoal": {
        "start_physics": "P",
        "start_obs": "D",
        "goal_obs": "KD",
        "goal_physics": "KP",
        "offset": "K",
        "budget": "K",
        "episode": "",
        "start_index": "",
    },
    "prompt": {
        "start_physics": "P",
        "start_obs": "D",
        "prompt_obs": "CD",
        "prompt_action": "CA",
        "reference_return": "H",
        "episode": "",
        "start_index": "",
    },
}


_SIZE_NAMES = {"K": "the number of goals (K)", "C": "the prompt's length (C)", "H": "the number of horizons (H)"}


@dataclass
class Suite:
    """A loaded suite: `arrays[key][i]` is entry i; `meta` says what it is and where it came from."""

    kind: str
    domain: str
    task: str
    arrays: dict[str, np.ndarray]
    meta: dict = field(default_factory=dict)

    def __len__(self) -> int:
        return len(self.arrays["start_obs"])

    def entry(self, index: int) -> dict[str, np.ndarray]:
        if not 0 <= int(index) < len(self):
            raise ValueError(
                f"suite index {index} out of range: this suite has {len(self)} entries (0..{len(self) - 1})"
            )
        return {k: v[int(index)] for k, v in self.arrays.items()}

    @property
    def horizons(self) -> tuple[int, ...]:
        return tuple(self.meta.get("horizons", ()))

    def validate(self) -> None:
        if self.kind not in KINDS:
            raise ValueError(f"suite kind {self.kind!r} unknown; expected one of {KINDS}")
        spec = task_spec(self.domain, self.task)
        dims = {"D": spec.obs_dim, "P": spec.physics_dim, "A": spec.action_dim}
        n = len(self.arrays.get("start_obs", ()))
        sizes: dict[str, tuple[str, int]] = {}  # K, C, H: the first array that fixed each
        for key, trailing in _SCHEMA[self.kind].items():
            if key not in self.arrays:
                raise ValueError(
                    f"{self.kind} suite for {spec.name} lacks array {key!r}; expected keys {sorted(_SCHEMA[self.kind])}"
                )
            arr = self.arrays[key]
            want_rank = 1 + len(trailing)
            if arr.ndim != want_rank or arr.shape[0] != n:
                raise ValueError(f"suite array {key!r} has shape {arr.shape}; expected {n} entries of rank {want_rank}")
            for axis, sym in enumerate(trailing, start=1):
                if sym in dims and arr.shape[axis] != dims[sym]:
                    raise ValueError(
                        f"suite array {key!r} has shape {arr.shape}; dimension {axis} should be "
                        f"{dims[sym]} ({sym}) for {spec.name}: is this a suite for another task?"
                    )
                if sym not in dims:
                    first, size = sizes.setdefault(sym, (key, arr.shape[axis]))
                    if arr.shape[axis] != size:
                        raise ValueError(
                            f"suite arrays {first!r} and {key!r} disagree on {_SIZE_NAMES[sym]}: "
                            f"{size} against {arr.shape[axis]}"
                        )
            if arr.dtype.kind not in "fiu":
                raise ValueError(f"suite array {key!r} has dtype {arr.dtype}; expected numbers")
            if arr.dtype.kind == "f" and not np.isfinite(arr).all():
                raise ValueError(
                    f"suite array {key!r} holds NaN or inf (entry {int(np.argwhere(~np.isfinite(arr))[0, 0])})"
                    "; a suite must be finite"
                )
        if n == 0:
            raise ValueError(f"{self.kind} suite for {spec.name} has no entries")
        getattr(self, f"_validate_{self.kind}")(spec)

    def _validate_goal(self, spec) -> None:
        """Budgets the env can play out: integer step counts in [1, the task's step limit]."""
        budget, limit = self.arrays["budget"], spec.episode_steps
        bad = np.flatnonzero(((budget < 1) | (budget > limit)).reshape(len(budget), -1).any(axis=1))
        if budget.dtype.kind not in "iu" or bad.size:
            where = f"entry {int(bad[0])} has {budget[bad[0]].tolist()}" if bad.size else f"dtype {budget.dtype}"
            raise ValueError(
                f"suite array 'budget' must hold integer step counts in [1, {limit}] ({spec.name}'s step limit); "
                f"{where}"
            )

    def _validate_multigoal(self, spec) -> None:
        if self.arrays["goal_obs"].shape[1] == 0:
            raise ValueError(
                f"multigoal suite for {spec.name} has no goals (goal_obs has shape {self.arrays['goal_obs'].shape})"
            )
        self._validate_goal(spec)
        budget = self.arrays["budget"]
        bad = np.flatnonzero((np.diff(budget, axis=1) <= 0).any(axis=1))
        if bad.size:
            raise ValueError(
                f"suite array 'budget' must hold strictly increasing deadlines per entry; entry {int(bad[0])} "
                f"has {budget[bad[0]].tolist()}"
            )

    def _validate_prompt(self, spec) -> None:
        prompt_obs, prompt_action = self.arrays["prompt_obs"], self.arrays["prompt_action"]
        if prompt_obs.shape[1] == 0:
            raise ValueError(f"prompt suite for {spec.name} has prompts of no steps (prompt_obs {prompt_obs.shape})")
        if np.any(np.abs(prompt_action) > 1):
            raise ValueError("suite array 'prompt_action' must lie in [-1, 1], the action space")
        horizons, columns = self.meta.get("horizons", []), self.arrays["reference_return"].shape[1]
        if (
            not isinstance(horizons, (list, tuple, np.ndarray))
            or len(horizons) != columns
            or not all(isinstance(h, (int, np.integer)) and not isinstance(h, bool) and h >= 1 for h in horizons)
        ):
            raise ValueError(
                f"suite meta 'horizons' must list {columns} step counts >= 1, one per column of "
                f"'reference_return'; got {horizons!r}"
            )

    def save(self, path: str | os.PathLike) -> Path:
        """Write atomically (temporary file in the same folder, then rename)."""
        self.validate()
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        meta = {
            "stack": stack.current(),
            **self.meta,
            "kind": self.kind,
            "domain": self.domain,
            "task": self.task,
            "format_version": FORMAT_VERSION,
        }
        text = json.dumps(meta, sort_keys=True, default=_json_value)
        return write_npz(path, {"meta": np.array(text), **self.arrays})


def _json_value(value):
    """numpy values in a suite's meta (horizons given as an array) as JSON's own."""
    if isinstance(value, (np.generic, np.ndarray)):
        return value.tolist()
    raise TypeError(f"suite meta value {value!r} ({type(value).__name__}) cannot be written as JSON")


def suite_name(domain: str, task: str, kind: str, seed: int = 0) -> str:
    return f"{domain}-{task}-{kind}-s{seed}"


def bundled_suites() -> list[str]:
    return sorted(p.stem for p in BUNDLED_DIR.glob("*.npz"))


def load_suite(path: str | os.PathLike) -> Suite:
    """Read a suite file; raise a ValueError that names the file if it is not a valid suite."""
    path = Path(path)
    try:
        with np.load(path, allow_pickle=False) as z:
            data = {k: z[k] for k in z.files}
    except FileNotFoundError:
        raise
    except (zipfile.BadZipFile, ValueError, OSError, EOFError, zlib.error) as err:
        raise ValueError(f"{path} is not a readable suite file (truncated or corrupt .npz): {err}") from err
    if "meta" not in data:
        raise ValueError(f"{path} has no 'meta' entry: not a maskdp suite file")
    try:
        meta = json.loads(str(data.pop("meta")))
        kind, domain, task = meta.pop("kind"), meta.pop("domain"), meta.pop("task")
    except (ValueError, KeyError, TypeError, AttributeError) as err:
        raise ValueError(
            f"{path}: its 'meta' entry is not a suite's JSON metadata ({type(err).__name__}: {err})"
        ) from None
    if meta.get("format_version") != FORMAT_VERSION:
        raise ValueError(f"{path} has suite format {meta.get('format_version')}; expected {FORMAT_VERSION}")
    suite = Suite(kind, domain, task, data, meta)
    try:
        suite.validate()
    except ValueError as err:
        raise ValueError(f"{path}: {err}") from None
    stack.check(meta.get("stack"), f"suite {path.name}")
    return suite


def resolve_suite(suite: "str | os.PathLike | Suite | None", domain: str, task: str, kind: str) -> Suite:
    """A suite object, a path, a bundled name, or None for the bundled seed-0 suite of this task."""
    if isinstance(suite, Suite):
        loaded = suite
        try:
            loaded.validate()
        except ValueError as err:
            raise ValueError(f"suite object: {err}") from None
    else:
        name = suite_name(domain, task, kind) if suite is None else str(suite)
        candidate = Path(name)
        if not candidate.exists():
            candidate = BUNDLED_DIR / f"{name}.npz"
        if not candidate.exists():
            available = [s for s in bundled_suites() if s.startswith(f"{domain}-{task}-{kind}-s")]
            raise ValueError(
                f"no suite {name!r}: it is neither a file nor a bundled suite. Bundled {kind} suites of "
                f"{domain}-{task}: {available or 'none'}. Build more with `maskdp-zoo suites --task "
                f"{domain}-{task} --seeds ...`, then pass a file as suite=<path> (Python) or their folder "
                "as --suite-dir (maskdp-zoo eval)."
            )
        loaded = load_suite(candidate)
    if loaded.kind != kind or (loaded.domain, loaded.task) != (domain, task):
        raise ValueError(
            f"suite is a {loaded.kind} suite for {loaded.domain}-{loaded.task}; "
            f"expected a {kind} suite for {domain}-{task}"
        )
    return loaded


# ----------------------------------------------------------------------------- generation


def _episode_order(rng: np.random.Generator, n_episodes: int, n: int) -> np.ndarray:
    passes = -(-n // n_episodes)
    return np.concatenate([rng.permutation(n_episodes) for _ in range(passes)])[:n]


START_RANGES = {  # (kind, episode length) -> where starts are drawn; the paper's for 1000 steps
    ("goal", 1000): (0, 900),
    ("multigoal", 1000): (0, 900),
    ("prompt", 1000): (100, 850),
    ("goal", 250): (0, 200),
    ("multigoal", 250): (0, 180),
    ("prompt", 250): (20, 180),
}


def default_start_range(kind: str, domain: str, task: str) -> tuple[int, int]:
    return START_RANGES[(kind, task_spec(domain, task).episode_steps)]


def _check_episodes(episodes: list[Mapping[str, np.ndarray]], need_len: int) -> None:
    if not episodes:
        raise ValueError("no episodes given: a suite is generated from held-out episodes")
    for i, ep in enumerate(episodes):
        for key in ("observation", "physics"):
            if key not in ep:
                raise ValueError(f"episode {i} lacks {key!r}; expected ExoRL keys observation, action, reward, physics")
        if len(ep["observation"]) < need_len:
            raise ValueError(f"episode {i} has {len(ep['observation'])} states; this suite needs at least {need_len}")


def generate_goal_suite(
    episodes: Iterable[Mapping],
    domain: str,
    task: str,
    seed: int,
    n: int = 300,
    start_range=None,
    offset_range=(15, 20),
    slack: int = 3,
) -> Suite:
    episodes = list(episodes)
    start_range = start_range or default_start_range("goal", domain, task)
    _check_episodes(episodes, start_range[1] + offset_range[1])
    rng = np.random.default_rng(seed)
    eps = _episode_order(rng, len(episodes), n)
    starts = rng.integers(*start_range, size=n)
    offsets = rng.integers(*offset_range, size=n)
    obs = [episodes[e]["observation"] for e in eps]
    phys = [episodes[e]["physics"] for e in eps]
    arrays = {
        "start_physics": np.stack([p[s] for p, s in zip(phys, starts)]).astype(np.float64),
        "start_obs": np.stack([o[s] for o, s in zip(obs, starts)]).astype(np.float32),
        "goal_obs": np.stack([o[s + t] for o, s, t in zip(obs, starts, offsets)]).astype(np.float32),
        "goal_physics": np.stack([p[s + t] for p, s, t in zip(phys, starts, offsets)]).astype(np.float64),
        "offset": offsets.astype(np.int64),
        "budget": (offsets + slack).astype(np.int64),
        "episode": eps.astype(np.int64),
        "start_index": starts.astype(np.int64),
    }
    meta = {
        "seed": seed,
        "protocol": {"start_range": list(start_range), "offset_range": list(offset_range), "slack": slack},
    }
    return Suite("goal", domain, task, arrays, meta)


def generate_multigoal_suite(
    episodes: Iterable[Mapping],
    domain: str,
    task: str,
    seed: int,
    n: int = 100,
    start_range=None,
    offsets=(12, 24, 36, 48, 60),
    slack: int = 5,
) -> Suite:
    episodes = list(episodes)
    offsets = np.asarray(offsets, dtype=np.int64)
    start_range = start_range or default_start_range("multigoal", domain, task)
    _check_episodes(episodes, start_range[1] + int(offsets.max()))
    rng = np.random.default_rng(seed)
    eps = _episode_order(rng, len(episodes), n)
    starts = rng.integers(*start_range, size=n)
    obs = [episodes[e]["observation"] for e in eps]
    phys = [episodes[e]["physics"] for e in eps]
    arrays = {
        "start_physics": np.stack([p[s] for p, s in zip(phys, starts)]).astype(np.float64),
        "start_obs": np.stack([o[s] for o, s in zip(obs, starts)]).astype(np.float32),
        "goal_obs": np.stack([o[s + offsets] for o, s in zip(obs, starts)]).astype(np.float32),  # [N, K, D]
        "goal_physics": np.stack([p[s + offsets] for p, s in zip(phys, starts)]).astype(np.float64),
        "offset": np.tile(offsets, (n, 1)),
        "budget": np.tile(offsets + slack, (n, 1)),
        "episode": eps.astype(np.int64),
        "start_index": starts.astype(np.int64),
    }
    meta = {"seed": seed, "protocol": {"start_range": list(start_range), "offsets": offsets.tolist(), "slack": slack}}
    return Suite("multigoal", domain, task, arrays, meta)


def generate_prompt_suite(
    episodes: Iterable[Mapping],
    domain: str,
    task: str,
    seed: int,
    n: int = 100,
    context: int = 5,
    start_range=None,
    horizons=(20, 40, 60),
) -> Suite:
    """The prompt is the C states before the start, each paired with the action taken in it."""
    episodes = list(episodes)
    start_range = start_range or default_start_range("prompt", domain, task)
    _check_episodes(episodes, start_range[1] + max(horizons) + 1)
    if start_range[0] < context:
        raise ValueError(f"start_range {start_range} leaves no room for a prompt of {context} steps")
    for i, ep in enumerate(episodes):
        if "action" not in ep or "reward" not in ep:
            raise ValueError(f"episode {i} lacks 'action' or 'reward'; prompt suites need both")
    rng = np.random.default_rng(seed)
    eps = _episode_order(rng, len(episodes), n)
    starts = rng.integers(*start_range, size=n)
    rows = []
    for e, s in zip(eps, starts):
        ep = episodes[e]
        steps = np.arange(s - context, s)  # prompt states s-C .. s-1
        rows.append(
            (
                ep["physics"][s],
                ep["observation"][s],
                ep["observation"][steps],
                ep["action"][steps + 1],
                [float(np.sum(ep["reward"][s + 1 : s + 1 + h])) for h in horizons],
            )
        )
    cols = list(zip(*rows))
    arrays = {
        "start_physics": np.stack(cols[0]).astype(np.float64),
        "start_obs": np.stack(cols[1]).astype(np.float32),
        "prompt_obs": np.stack(cols[2]).astype(np.float32),
        "prompt_action": np.stack(cols[3]).astype(np.float32),
        "reference_return": np.asarray(cols[4], dtype=np.float64),
        "episode": eps.astype(np.int64),
        "start_index": starts.astype(np.int64),
    }
    meta = {
        "seed": seed,
        "horizons": list(horizons),
        "context": context,
        "reference": "return of the held-out episode over the same window",
        "protocol": {"start_range": list(start_range)},
    }
    return Suite("prompt", domain, task, arrays, meta)


GENERATORS = {"goal": generate_goal_suite, "multigoal": generate_multigoal_suite, "prompt": generate_prompt_suite}
