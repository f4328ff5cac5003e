"""The policy interface every model shares: load/save, normalisation, acting, training hooks.

A policy is a torch module plus its config dataclass (lerobot style). Acting follows what
gym-loop libraries expect:

- `reset()` clears per-env memory (plans, histories);
- `act(observation)` takes one observation or a batch (vector envs) and returns actions;
- `predict(observation, state=None, episode_start=None, deterministic=True) -> (action, state)`
  is the SB3 signature; `episode_start` clears the memory of the envs that just reset.

Observations are what the goal, multigoal and prompt envs emit (Dicts), single or batched.
Training (`fit`) only needs `sample_batch` and `forward -> (loss, logs)` from a subclass.
"""

from __future__ import annotations

import json
import os
import shutil
import tempfile
import warnings
from pathlib import Path
from typing import Any, ClassVar

import numpy as np
import torch
from huggingface_hub import PyTorchModelHubMixin
from safetensors.torch import save_file
from torch import nn

from maskdp_zoo import hub
from maskdp_zoo.fileio import atomic_write, atomic_write_text
from maskdp_zoo.models.configs import ACTING_FIELDS, ModelConfig
from maskdp_zoo.policies.memory import EnvMemory
from maskdp_zoo.weights import load_state_strict, load_weights, non_finite

# The keys each env kind's observation must hold besides "observation", with their shapes per env:
# D = obs dim, A = action dim, K = goals, C = prompt steps (any size, the same across keys).
OBS_SCHEMA = {
    "task": {},
    "goal": {"desired_goal": ("D",), "time_left": (1,)},
    "multigoal": {"goals": ("K", "D"), "time_left": ("K",)},
    "prompt": {"prompt_observations": ("C", "D"), "prompt_actions": ("C", "A"), "time_left": (1,)},
}
OWN_KEYS = {"goal": "desired_goal", "multigoal": "goals", "prompt": "prompt_observations"}  # what marks each kind
FREE_SIZES = {"K": "goals", "C": "prompt steps"}
MAX_STD = 1e6  # states further than this many training standard deviations are refused
MAX_TIME_LEFT = 1000  # the longest step limit of any task (dm-control's 1000 steps; Jaco's is 250)
STATE_KEYS = ("observation", "desired_goal", "achieved_goal", "goals", "prompt_observations")  # bounded as states


def env_indices(env_ids) -> list[int]:
    """`reset`'s env_ids as env indices: ints >= 0, or a bool mask (its True entries)."""
    ids = np.atleast_1d(np.asarray(env_ids))
    if ids.dtype == bool:
        return np.flatnonzero(ids).tolist()
    if ids.ndim != 1 or (ids.size and (ids.dtype.kind not in "iu" or ids.min() < 0)):
        raise ValueError(f"env_ids must be env indices (ints >= 0) or a bool mask, one per env; got {env_ids!r}")
    return ids.tolist()


def spoken(items, last: str = "and") -> str:
    """("goal", "multigoal", "prompt") -> "goal, multigoal and prompt"."""
    items = list(items)
    return ", ".join(items[:-1]) + f" {last} " + items[-1] if len(items) > 1 else "".join(items)


def shape_text(shape) -> str:
    """A shape as Python writes a tuple, letters included: (24,), (K, 24)."""
    return "(" + ", ".join(map(str, shape)) + ("," if len(shape) == 1 else "") + ")"


class Policy(nn.Module, PyTorchModelHubMixin, library_name="maskdp-zoo", tags=["maskdp", "decision-making"]):
    """Base class of MaskDP, GoalMLP, GoalGPT and GPT."""

    config_class: ClassVar[type[ModelConfig]] = ModelConfig
    #: the env kinds (keys of `OBS_SCHEMA`) this policy acts in
    supported_kinds: ClassVar[tuple[str, ...]] = ()
    #: the acting fields (`ACTING_FIELDS`) this policy reads; only these can be set at load
    acting_fields: ClassVar[tuple[str, ...]] = ()

    def __init__(self, config):
        super().__init__()
        if isinstance(config, dict):
            config = self.config_class.from_dict(config)
        if not isinstance(config, self.config_class):
            raise TypeError(f"{type(self).__name__} needs a {self.config_class.__name__}; got {type(config).__name__}")
        if config.obs_dim < 1 or config.action_dim < 1:
            raise ValueError(f"config needs obs_dim and action_dim (got {config.obs_dim}, {config.action_dim})")
        self.config = config
        self.register_buffer("state_mean", torch.zeros(config.obs_dim))
        self.register_buffer("state_std", torch.ones(config.obs_dim))
        self.save_dtype = torch.float32
        self.model_card = ""
        self.pretrained_from: str | None = None  # where from_pretrained loaded the weights, if it did
        self._memory: dict[int, EnvMemory] = {}

    # ------------------------------------------------------------------ normalisation
    def set_normalization(self, stats) -> None:
        """Store per-dimension state statistics (a `Stats`) in the checkpoint."""
        self.state_mean.copy_(torch.as_tensor(stats.mean, dtype=torch.float32))
        self.state_std.copy_(torch.as_tensor(stats.std, dtype=torch.float32))

    def normalize(self, states: torch.Tensor) -> torch.Tensor:
        return (states - self.state_mean) / self.state_std

    def unnormalize(self, states: torch.Tensor) -> torch.Tensor:
        return states * self.state_std + self.state_mean

    # ------------------------------------------------------------------ training hooks
    def sample_batch(self, dataset, batch_size: int, rng: np.random.Generator) -> dict[str, torch.Tensor]:
        """A training batch; every tensor's first dimension is the batch (so `fit` can shard it)."""
        raise NotImplementedError

    def forward(self, batch: dict[str, torch.Tensor]) -> tuple[torch.Tensor, dict[str, float]]:
        raise NotImplementedError

    def fit(self, dataset, **kwargs):
        """Train on `dataset` (a TrajectoryDataset); see `maskdp_zoo.training.fit` for arguments."""
        from maskdp_zoo.training.fit import fit

        return fit(self, dataset, **kwargs)

    # ------------------------------------------------------------------ acting
    def reset(self, env_ids=None) -> None:
        """Forget plans and histories: of every env, of the given env indices, or of the envs a
        bool array marks (one bool per env, as `terminated | truncated`)."""
        if env_ids is None:
            self._memory.clear()
        else:
            for i in env_indices(env_ids):
                self._memory.pop(i, None)

    def _check_obs(self, observation, kind: str | None = None) -> tuple[dict[str, np.ndarray], bool, str]:
        """Validate an env observation; return it as a batch dict, whether it was batched, and the
        env kind it comes from (`kind` where the caller gives it, else `kind_of`).

        Every key the policy reads is checked (see `OBS_SCHEMA`): present, numeric, the right
        shape for this checkpoint, one batch size across keys, finite, `time_left >= 0`, prompt
        actions inside [-1, 1], and states within `MAX_STD` standard deviations of the training
        data (beyond that the network's float32 arithmetic overflows). Keys the kind does not
        read (a goal env's `achieved_goal`, a wrapper's own entries) are left out of the batch
        dict, unchecked."""
        if not isinstance(observation, dict):
            raise ValueError(
                f"{type(self).__name__} acts on the Dict observations of the maskdp "
                f"{spoken(self.supported_kinds)} envs; got {type(observation).__name__}"
            )
        if "observation" not in observation:
            raise ValueError(f"observation dict lacks 'observation'; keys: {sorted(observation)}")
        kind = self.kind_of(observation) if kind is None else self._check_kind(kind)
        obs = {}
        for k in ("observation", *OBS_SCHEMA[kind]):  # the keys this kind reads; others are ignored
            if k not in observation:
                raise ValueError(f"a {kind} observation needs {k!r}; got keys {sorted(observation)}")
            v = observation[k]
            try:
                obs[k] = np.asarray(v, dtype=np.float32)
            except (TypeError, ValueError) as err:
                raise ValueError(f"observation[{k!r}] is not a numeric array: {err}") from None
        D = self.config.obs_dim
        batched = obs["observation"].ndim == 2
        if obs["observation"].shape[-1:] != (D,) or obs["observation"].ndim not in (1, 2):
            raise ValueError(
                f"observation has shape {obs['observation'].shape}; this {self.config.model_type} "
                f"checkpoint ({self.config.domain or 'unknown domain'}) expects ({D},) or (N, {D})"
            )
        if not batched:
            obs = {k: v[None] for k, v in obs.items()}
        n = len(obs["observation"])
        if n == 0:
            raise ValueError(f"observation is an empty batch, shape (0, {D}); act needs at least one env's")
        sizes = {"D": D, "A": self.config.action_dim}
        fixed_by = {}  # K and C: any size, set by the first key that has them (named here)
        for key, trailing in OBS_SCHEMA[kind].items():
            v = obs[key]
            want = tuple(sizes.get(t, t) for t in trailing)
            if not (
                v.ndim == 1 + len(want)
                and v.shape[0] == n
                and all(w in FREE_SIZES or v.shape[1 + i] == w for i, w in enumerate(want))
            ):
                notes = [f"{w} {FREE_SIZES[w]}" for w in want if w in FREE_SIZES]
                notes += [f"{FREE_SIZES[t]} as in {fixed_by[t]!r}" for t in trailing if t in fixed_by]
                notes += [f"one row per env, the batch size {n} of 'observation'"] if batched else []
                raise ValueError(
                    f"observation[{key!r}] has shape {v.shape if batched else v.shape[1:]}; expected "
                    f"{shape_text((n, *want) if batched else want)}"
                    + (f" ({'; '.join(notes)})" if notes else "")
                    + f" for this {self.config.domain or self.config.model_type} checkpoint"
                )
            for i, t in enumerate(trailing):
                if t in FREE_SIZES and t not in fixed_by:
                    sizes[t], fixed_by[t] = v.shape[1 + i], key
        mean, _, limit = self._state_stats()
        for k, v in obs.items():  # one pass per key: |state - mean| <= limit is False on NaN too
            ok = (np.abs(v - mean) <= limit).all() if k in STATE_KEYS else np.isfinite(v).all()
            if not ok:
                self._refuse_values(k, v)
        if "time_left" in obs and not ((obs["time_left"] >= 0).all() and (obs["time_left"] <= MAX_TIME_LEFT).all()):
            raise ValueError(
                f"observation['time_left'] counts steps in [0, {MAX_TIME_LEFT}] (no task runs longer); got "
                f"{obs['time_left'].min():g} to {obs['time_left'].max():g}"
            )
        if "prompt_actions" in obs and (np.abs(obs["prompt_actions"]) > 1 + 1e-6).any():
            raise ValueError("observation['prompt_actions'] lies outside the action space [-1, 1]")
        return obs, batched, kind

    @staticmethod
    def _refuse_values(key: str, v: np.ndarray):
        if not np.isfinite(v).all():
            raise ValueError(f"observation[{key!r}] contains NaN or inf")
        raise ValueError(
            f"observation[{key!r}] is more than {MAX_STD:.0e} standard deviations from the training "
            f"data (largest |value| {np.abs(v).max():.3g}); this model is not defined there"
        )

    def _state_stats(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The state statistics as numpy, (mean, std, MAX_STD * std), computed again only when the
        buffers change (loading, `set_normalization`, a cast): acting reads them every call."""
        key = tuple((t.data_ptr(), t._version, t.dtype) for t in (self.state_mean, self.state_std))
        cached = self.__dict__.get("_stats")  # not a module attribute: kept out of state_dict
        if cached is None or cached[0] != key:
            mean, std = (t.detach().cpu().numpy().copy() for t in (self.state_mean, self.state_std))
            cached = self.__dict__["_stats"] = (key, (mean, std, MAX_STD * std))
        return cached[1]

    def normalized(self, states: np.ndarray) -> torch.Tensor:
        """`normalize` for acting: numpy states in, the standardised tensor out. The same float32
        subtraction and division as `normalize`, so the same bits, in fewer and cheaper calls."""
        mean, std, _ = self._state_stats()
        return torch.from_numpy((np.asarray(states, np.float32) - mean) / std)

    def kind_of(self, obs: dict[str, np.ndarray]) -> str:
        """The env kind an observation comes from, where the caller does not say: the kind whose
        own key it holds ('goals': multigoal, 'prompt_observations': prompt, 'desired_goal'
        without 'goals': goal, none of them: a plain task env). An observation holding the own
        keys of two kinds is refused; pass `kind=` to `act` or `predict` to say which."""
        own = {kind: key in obs for kind, key in OWN_KEYS.items()}
        own["goal"] = own["goal"] and not own["multigoal"]  # a multigoal observation shows its desired_goal too
        found = [k for k, present in own.items() if present]
        if len(found) > 1:
            raise ValueError(
                f"this observation (keys {sorted(obs)}) holds the keys of {found} envs; pass kind= to say which"
            )
        if not found and "task" not in self.supported_kinds:
            wanted = [f"{OWN_KEYS[k]!r} (a {k} env's)" for k in self.supported_kinds]
            raise ValueError(
                f"the observation lacks {spoken(wanted, 'or')}; got keys {sorted(obs)}. "
                f"{type(self).__name__} acts in {spoken(self.supported_kinds)} envs"
            )
        return self._check_kind(found[0] if found else "task")

    def _check_kind(self, kind: str) -> str:
        if kind not in OBS_SCHEMA:
            raise ValueError(f"unknown env kind {kind!r}; expected one of {list(OBS_SCHEMA)}")
        if kind not in self.supported_kinds:
            raise ValueError(f"{type(self).__name__} acts in {list(self.supported_kinds)} envs, not in a {kind} env")
        return kind

    def pursued_goal(self, time_left: np.ndarray) -> int:
        """Multi-goal: the index of the goal to pursue now, from one env's `time_left` [K].

        Goal k is due `multigoal_slack` steps before its deadline. The policy pursues the first
        goal that is not yet due, and once every goal is due, the first whose deadline has not
        passed (the last one is chased to its deadline). With slack 0 this is the env's
        `desired_goal`."""
        tl = np.asarray(time_left)
        ahead = np.flatnonzero(tl - self.config.acting.multigoal_slack >= 1)
        open_ = np.flatnonzero(tl >= 1)
        return int(ahead[0] if ahead.size else open_[0] if open_.size else len(tl) - 1)

    def _memory_of(self, i: int, time_left: float | None) -> EnvMemory:
        """Env i's memory. An env the caller marks as starting an episode (`predict`'s
        `episode_start`, or `reset(env_ids)`) always starts afresh. Besides, a step continues an
        episode only if its time budget is exactly one less than at the env's previous call: any
        other budget (a new episode of any length, a skipped step) starts a new episode. This
        holds under both autoreset conventions (SB3's, where `episode_start` marks the reset
        observation, and Gymnasium's next-step autoreset, where the step after `done` is a
        no-op whose observation is the old episode's last)."""
        mem = self._memory.get(i)
        if mem is not None and time_left is not None and mem.time_left is not None and time_left != mem.time_left - 1:
            mem = None
        if mem is None:
            mem = self._memory[i] = EnvMemory()
        if time_left is not None:
            mem.time_left = time_left
        return mem

    def _check_float32_cpu(self) -> None:
        """Acting runs on the CPU in float32 (its input checks and every measured result assume
        it); refuse a policy moved to another dtype or device, saying how to move it back. The
        first parameter is looked up once: casts and moves change its data in place."""
        p = self.__dict__.get("_first_parameter")  # not a module attribute, so not registered
        if p is None:
            p = self.__dict__["_first_parameter"] = next(self.parameters())
        if p.dtype != torch.float32 or p.device.type != "cpu":
            rounded = torch.finfo(p.dtype).bits < 32  # float16, bfloat16: the cast lost the weights' last bits
            raise RuntimeError(
                f"{type(self).__name__} acts on the CPU in float32; its parameters are {p.dtype} on {p.device}. "
                "Call policy.float().cpu() before acting"
                + (f", or reload it ({p.dtype} rounded the weights)" if rounded else "")
            )

    @torch.inference_mode()
    def act(self, observation, kind: str | None = None) -> np.ndarray:
        """Action(s) for one observation [A] or a batch [N, A], float32 in [-1, 1]. `kind`
        ("goal", "multigoal", "prompt") names the env the observation comes from; without it,
        the observation's keys tell (see `kind_of`)."""
        self._check_float32_cpu()
        obs, batched, kind = self._check_obs(observation, kind)
        was_training = self.training
        if was_training:  # switching modes walks every submodule: only when needed
            self.eval()
        try:
            actions = np.asarray(self._act_batch(obs, kind), dtype=np.float32)
        finally:
            if was_training:
                self.train()
        if not np.isfinite(actions).all():  # never hand out, or remember, a NaN plan
            bad = np.flatnonzero(~np.isfinite(actions).all(axis=1))
            self.reset(bad)
            raise FloatingPointError(
                f"the model produced non-finite actions for env(s) {bad.tolist()}; their memory was cleared"
            )
        return actions if batched else actions[0]

    def _act_batch(self, obs: dict[str, np.ndarray], kind: str) -> np.ndarray:
        raise NotImplementedError

    def predict(self, observation, state=None, episode_start=None, deterministic: bool = True, kind=None):
        """SB3-style: returns (action, state). `episode_start` (one bool per env: [N] for a batch,
        a bool or [1] for one observation) says which envs began an episode and clears their
        memory (see `_memory_of` for the rest). `kind` as in `act`."""
        if episode_start is None:
            return self.act(observation, kind), state
        states = observation.get("observation") if isinstance(observation, dict) else None
        n = len(states) if np.ndim(states) == 2 else None
        raw = np.asarray(episode_start)
        if (
            raw.dtype.kind not in "biu"
            or raw.ndim > 1
            or (n is not None and raw.shape != (n,))
            or (n is None and raw.size != 1)
        ):
            raise ValueError(
                f"episode_start must hold one bool per env ({'shape (' + str(n) + ',)' if n else 'one value'}"
                f" for this observation); got {raw.dtype} of shape {raw.shape}"
            )
        self.reset(np.flatnonzero(np.atleast_1d(raw).astype(bool)))
        return self.act(observation, kind), state

    def check_env(self, env) -> None:
        """Raise a clear error if `env` (a maskdp env, possibly wrapped or vectorised) doesn't fit this
        checkpoint: its observation size, its domain, and its kind (goal, multigoal, prompt or task)."""
        inner = env.envs[0] if hasattr(env, "envs") else env  # a SyncVectorEnv's first sub-env
        spec = getattr(getattr(inner, "unwrapped", inner), "spec_info", None)
        space = getattr(env, "single_observation_space", None) or env.observation_space
        obs_space = space["observation"] if hasattr(space, "spaces") and "observation" in space.spaces else space
        if obs_space.shape[-1] != self.config.obs_dim:
            raise ValueError(
                f"env observations have {obs_space.shape[-1]} dims; this checkpoint was trained on "
                f"{self.config.domain} with {self.config.obs_dim}"
            )
        if spec is not None and self.config.domain and spec.domain != self.config.domain:
            raise ValueError(f"checkpoint is for domain {self.config.domain!r}; env is {spec.name}")
        if hasattr(space, "spaces"):  # a Dict env: its keys say its kind, which this policy must act in
            self.kind_of(dict.fromkeys(space.spaces))
        elif "task" not in self.supported_kinds:
            raise ValueError(
                f"{type(self).__name__} acts in {spoken(self.supported_kinds)} envs, whose observations are "
                "Dicts; this env's are flat (a plain task env)"
            )

    # ------------------------------------------------------------------ checkpoints
    def save_pretrained(self, save_directory, *, push_to_hub: bool = False, repo_id: str | None = None, **kwargs):
        """Hugging Face's `save_pretrained`, safe to call over a good checkpoint: every file is
        written into a staging folder inside `save_directory` first, and only once all of them
        are there are they renamed into place (the manifest last), so a save that fails on the
        way (a full disk, a config that JSON cannot hold, non-finite weights) leaves the folder
        as it was. Other files in the folder (a card's results, `training.json`) are kept."""
        target = Path(save_directory)
        created = not target.exists()
        target.mkdir(parents=True, exist_ok=True)
        staging = Path(tempfile.mkdtemp(prefix=".saving-", dir=target))
        try:
            super().save_pretrained(staging, **kwargs)
            for name in sorted(os.listdir(staging)):
                if name != hub.MANIFEST_NAME:
                    os.replace(staging / name, target / name)
            hub.write_manifest(target)
        except BaseException:
            if created:
                shutil.rmtree(target, ignore_errors=True)
            raise
        finally:
            shutil.rmtree(staging, ignore_errors=True)
        if push_to_hub:
            return self.push_to_hub(repo_id=repo_id or target.name, **kwargs)
        return None

    def _save_pretrained(self, save_directory: Path) -> None:
        """config.json + model.safetensors (+ the model card README.md), each written atomically.
        Weights that are not finite (or that the save dtype cannot hold) are refused."""
        save_directory = Path(save_directory)
        tensors = {
            k: v.detach().to(self.save_dtype if v.is_floating_point() else v.dtype).contiguous().cpu()
            for k, v in self.state_dict().items()
        }
        bad = non_finite(tensors)
        if bad:
            raise ValueError(
                f"refusing to save {type(self).__name__}: tensors {bad[:5]}{' ...' if len(bad) > 5 else ''} hold "
                f"NaN or inf{' in ' + str(self.save_dtype) if self.save_dtype != torch.float32 else ''}; "
                "a checkpoint's weights must be finite"
            )
        atomic_write(save_directory / hub.WEIGHTS_NAME, lambda p: save_file(tensors, p, metadata={"format": "pt"}))
        config = self.config.to_dict()
        atomic_write_text(save_directory / hub.CONFIG_NAME, json.dumps(config, indent=2, sort_keys=True) + "\n")
        hub.write_manifest(save_directory)
        card = self.model_card or f"# {config['model_type']} ({config['domain']})\n\nA maskdp-zoo checkpoint.\n"
        atomic_write_text(save_directory / "README.md", card)

    @classmethod
    def from_pretrained(cls, pretrained_model_name_or_path, **overrides):
        """Load a checkpoint by local path, bundled name or Hub repo id; `overrides` set acting
        fields such as `mode="open-loop"` or `goal_slack=2` (architecture fields are refused, and
        so are acting fields the model does not read: see `acting_fields`).

        The files are checked against the checkpoint's sha256 manifest, and its config.json must
        hold every field of its config class with the right types (an older checkpoint is
        upgraded once with `maskdp_zoo.hub.upgrade_checkpoint(dir)`)."""
        directory = hub.resolve(
            pretrained_model_name_or_path,
            cache_dir=overrides.pop("cache_dir", None),
            revision=overrides.pop("revision", None),
        )
        if not hub.verify_manifest(directory):
            warnings.warn(
                f"{directory} has no {hub.MANIFEST_NAME}, so its files cannot be verified; "
                "maskdp_zoo.hub.upgrade_checkpoint(dir) writes one",
                stacklevel=2,
            )
        config = hub.read_config(directory)
        if not isinstance(config, dict):
            raise ValueError(
                f"{directory}/{hub.CONFIG_NAME} must be a JSON object of config fields; got {type(config).__name__}"
            )
        return super().from_pretrained(directory, **overrides)

    @classmethod
    def _from_pretrained(
        cls,
        *,
        model_id,
        revision=None,
        cache_dir=None,
        force_download=False,
        local_files_only=False,
        token=None,
        config=None,
        map_location="cpu",
        **overrides,
    ):
        if config is None:
            config = hub.read_config(model_id)
        try:
            config = cls.config_class.from_dict(config, require_all=True)
        except ValueError as err:
            raise ValueError(f"{model_id}/{hub.CONFIG_NAME}: {err}") from None
        fixed = sorted(set(overrides) & set(cls.config_class.__dataclass_fields__))
        if fixed:
            raise ValueError(
                f"{fixed} are architecture or training fields, fixed by the trained weights; only "
                f"acting fields can be set at load: {list(ACTING_FIELDS)}"
            )
        unknown = sorted(set(overrides) - set(ACTING_FIELDS))
        if unknown:
            raise ValueError(
                f"unknown override(s) {unknown} for {cls.__name__}; the fields that can be set at "
                f"load are the acting fields {list(ACTING_FIELDS)}"
            )
        unused = sorted(set(overrides) - set(cls.acting_fields))
        if unused:
            raise ValueError(
                f"{cls.__name__} does not use the acting field(s) {unused}, so setting them would change "
                "nothing; "
                + (f"the acting fields it takes: {list(cls.acting_fields)}" if cls.acting_fields else "it takes none")
            )
        policy = cls(config.replace_acting(**overrides))
        try:
            load_weights(policy, Path(model_id) / hub.WEIGHTS_NAME, f"({cls.__name__}, {policy.config.model_type})")
        except FileNotFoundError:
            raise FileNotFoundError(f"{model_id} has no {hub.WEIGHTS_NAME}") from None
        card = Path(model_id) / "README.md"
        policy.model_card = card.read_text() if card.exists() else ""
        policy.pretrained_from = str(model_id)
        return policy.eval()

    def load_strict(self, state: dict[str, torch.Tensor], source: str = "state dict") -> None:
        """Load weights; missing, unexpected or mis-shaped tensors are a clear error."""
        load_state_strict(self, state, source)

    def num_parameters(self) -> int:
        return sum(p.numel() for p in self.parameters())

    def extra_repr(self) -> str:
        return f"{self.config.model_type} {self.config.domain}: {self.num_parameters():,} parameters"


def to_tensor(x: Any) -> torch.Tensor:
    return torch.as_tensor(np.asarray(x, dtype=np.float32))
