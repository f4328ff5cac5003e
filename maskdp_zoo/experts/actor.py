"""`ExpertActor`: load an exported TD3 expert (model.safetensors + config.json) and act.

from maskdp_zoo.experts import ExpertActor
expert = ExpertActor.from_dir("checkpoints/td3-walker-walk")
action = expert.act(obs)                 # obs [obs_dim] -> [action_dim]; [N, obs_dim] -> [N, action_dim]
action, _ = expert.predict(obs)          # SB3-style

It acts in the plain task envs (`maskdp/<domain>-<task>-v0`, flat observations) and, as the
task policy (the reference of prompt evaluation), in the goal, multigoal and prompt envs: on
their Dict observations it reads the current state, the "observation" entry, and ignores the
goals and prompts.

An expert may carry a second actor for righting the body (config.json's "righting" block,
weights in righting.safetensors; `maskdp_zoo.experts.righting` composes one): it acts wherever
the observed orientation (`obs[obs_index]`, quadruped's torso_upright) is at or below
`at_or_below`, the first actor everywhere else.
"""

from __future__ import annotations

import copy
import json
import warnings
from pathlib import Path

import numpy as np
import torch

from maskdp_zoo.experts.td3 import Actor
from maskdp_zoo.hub import CONFIG_NAME, WEIGHTS_NAME
from maskdp_zoo.task_observation import task_state
from maskdp_zoo.weights import load_weights

MODEL_TYPE = "td3-actor"
# Actions are computed in float64 and rounded to this grid (about 1e-6), so that a rollout,
# and every dataset and suite built from one, is the same on any CPU: float32 matmul and tanh
# kernels differ in their last bits between instruction sets (AVX2, AVX-512) and BLAS builds,
# and MuJoCo amplifies a one-ulp action change into a different trajectory. The float64
# error (~1e-16) crosses a grid boundary about once in 1e10 actions.
ACTION_GRID = 2.0**-20
WEIGHTS_FILE, CONFIG_FILE = WEIGHTS_NAME, CONFIG_NAME
RIGHTING_FILE = "righting.safetensors"
RIGHTING_KEYS = ("hidden_sizes", "obs_index", "at_or_below")


def load_actor_weights(path: str | Path, obs_dim: int, action_dim: int, hidden_sizes) -> Actor:
    """Build an `Actor` of the given sizes and load a safetensors file of its weights (any
    float dtype; cast to float32). Raises ValueError naming the mismatch."""
    actor = Actor(int(obs_dim), int(action_dim), tuple(int(h) for h in hidden_sizes))
    what = f"(a td3 actor for obs_dim={obs_dim}, action_dim={action_dim}, hidden_sizes={list(hidden_sizes)})"
    try:
        load_weights(actor, path, what)
    except FileNotFoundError:
        raise FileNotFoundError(f"no actor weights at {path}") from None
    actor.eval().requires_grad_(False)
    return actor


def check_sizes(cfg_path, config: dict, what: str = "") -> None:
    """An expert config's sizes are JSON ints: obs_dim, action_dim (>= 1) and hidden_sizes, a
    list of them; and a known domain's config has that domain's sizes."""
    from maskdp_envs.tasks import check_domain_sizes

    def count(v) -> bool:
        return isinstance(v, int) and not isinstance(v, bool) and v >= 1

    for key in ("obs_dim", "action_dim"):
        if key in config and not count(config[key]):
            raise ValueError(f"{cfg_path}: {what}{key!r} must be an int >= 1; got {config[key]!r}")
    hidden = config["hidden_sizes"]
    if not isinstance(hidden, list) or not hidden or not all(count(h) for h in hidden):
        raise ValueError(f"{cfg_path}: {what}'hidden_sizes' must be a list of ints >= 1; got {hidden!r}")
    if "obs_dim" in config:
        check_domain_sizes(config.get("domain"), config["obs_dim"], config["action_dim"], str(cfg_path), "expert")


class ExpertActor:
    """A deterministic TD3 actor as a policy over numpy observations (float32 actions in [-1, 1]):
    flat task observations, or the Dict observations of the maskdp goal, multigoal and prompt
    envs, of which it reads the current state ("observation") and ignores goals and prompts."""

    def __init__(self, actor: Actor, config: dict | None = None, righting: Actor | None = None):
        self.actor = actor.eval().requires_grad_(False)
        self._actor64 = copy.deepcopy(self.actor).double()  # exact copy of the float32 weights
        self.config = dict(config or {})
        self.obs_dim, self.action_dim = actor.obs_dim, actor.action_dim
        self._righting = None  # (float64 actor, observation index, threshold)
        if righting is not None:
            r = self.config.get("righting") or {}
            if any(k not in r for k in RIGHTING_KEYS) or not 0 <= int(r["obs_index"]) < self.obs_dim:
                raise ValueError(
                    f"a righting actor needs config['righting'] with {list(RIGHTING_KEYS)}, obs_index in "
                    f"[0, {self.obs_dim}); got {r}"
                )
            if (righting.obs_dim, righting.action_dim) != (self.obs_dim, self.action_dim):
                raise ValueError("the righting actor's sizes differ from the expert's")
            net = copy.deepcopy(righting.eval().requires_grad_(False)).double()
            self._righting = (net, int(r["obs_index"]), float(r["at_or_below"]))

    @classmethod
    def from_dir(cls, path: str | Path, weights: str = WEIGHTS_FILE) -> "ExpertActor":
        """Load `<path>/config.json` and `<path>/<weights>` (default model.safetensors; a
        snapshot such as "snapshots/actor-step100000.safetensors" works too, and acts alone,
        without the expert's righting actor)."""
        from maskdp_zoo.hub import MANIFEST_NAME, verify_manifest

        path = Path(path)
        cfg_path = path / CONFIG_FILE
        if not cfg_path.is_file():
            raise FileNotFoundError(f"{path} is not an exported expert: no {CONFIG_FILE}")
        if not verify_manifest(path):
            warnings.warn(
                f"{path} has no {MANIFEST_NAME}, so its files cannot be verified; "
                "maskdp_zoo.hub.write_manifest(dir) writes one",
                stacklevel=2,
            )
        try:
            config = json.loads(cfg_path.read_text())
        except json.JSONDecodeError as err:
            raise ValueError(f"{cfg_path} is not valid JSON: {err}") from err
        if not isinstance(config, dict):
            raise ValueError(f"{cfg_path} must be a JSON object; got {type(config).__name__}")
        if config.get("model_type") != MODEL_TYPE:
            raise ValueError(f"{cfg_path}: model_type is {config.get('model_type')!r}, expected {MODEL_TYPE!r}")
        for key in ("obs_dim", "action_dim", "hidden_sizes"):
            if key not in config:
                raise ValueError(f"{cfg_path} lacks {key!r}")
        check_sizes(cfg_path, config)
        actor = load_actor_weights(path / weights, config["obs_dim"], config["action_dim"], config["hidden_sizes"])
        righting = None  # a snapshot is the first actor's alone, as it was trained
        if config.get("righting") is not None and weights == WEIGHTS_FILE:
            r = config["righting"]
            if not isinstance(r, dict) or "hidden_sizes" not in r:
                raise ValueError(f"{cfg_path}: 'righting' must be an object with {list(RIGHTING_KEYS)}; got {r!r}")
            check_sizes(cfg_path, {"hidden_sizes": r["hidden_sizes"]}, "righting ")
            dims = config["obs_dim"], config["action_dim"]
            righting = load_actor_weights(path / RIGHTING_FILE, *dims, r["hidden_sizes"])
        return cls(actor, config, righting)

    @property
    def task(self) -> tuple[str, str] | None:
        if "domain" in self.config and "task" in self.config:
            return self.config["domain"], self.config["task"]
        return None

    def reset(self, env_ids=None) -> None:
        """The policy is memoryless: nothing to reset, for every env or the given ones (the
        zoo policies' signature)."""

    @torch.inference_mode()
    def act(self, obs) -> np.ndarray:
        """obs [obs_dim] -> action [action_dim], or [N, obs_dim] -> [N, action_dim] (float32, on the
        `ACTION_GRID`: the same bits on any CPU). A Dict observation acts on its "observation"."""
        x, name = task_state(obs, "a TD3 expert")
        if x.ndim not in (1, 2) or x.shape[-1] != self.obs_dim:
            raise ValueError(
                f"{name} has shape {x.shape}; expected ({self.obs_dim},) or (N, {self.obs_dim})"
                + (f" for {self.task[0]}-{self.task[1]}" if self.task else "")
            )
        single = x.ndim == 1
        x64 = torch.from_numpy((x[None] if single else x).astype(np.float64))
        out = self._actor64(x64).numpy()
        if self._righting is not None:
            net, index, at_or_below = self._righting
            rows = x64[:, index] <= at_or_below
            if bool(rows.any()):
                out[rows.numpy()] = net(x64[rows]).numpy()
        out = (np.round(out / ACTION_GRID) * ACTION_GRID).astype(np.float32)
        return out[0] if single else out

    __call__ = act

    def predict(self, obs, state=None, episode_start=None, deterministic: bool = True, kind=None):
        """SB3-style: returns (action, state); the policy is deterministic and stateless, so
        `episode_start` changes nothing and `kind` (the zoo policies' env kind) is not read:
        any maskdp env's "observation", or a flat one, is acted on."""
        return self.act(obs), state
