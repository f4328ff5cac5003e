"""TD3 (Fujimoto et al., 2018, "Addressing Function Approximation Error in Actor-Critic
Methods"), written to be read top to bottom.

What is here:

- `TD3Config` (in `experts/config.py`): every hyperparameter, with what it does;
- `mlp`, `Actor`, `TwinCritic`: the networks (2x256 ReLU MLPs by default);
- `NStepReplay`: a preallocated replay buffer that stores n-step transitions;
- `TD3Agent`: the networks, their targets and optimisers, and `update`, the TD3 step:
  clipped double-Q targets with target policy smoothing, a delayed actor update and
  Polyak-averaged target networks.

The training loop (env interaction, evaluation, checkpoints, export) is in
`maskdp_zoo.experts.train`.

Speed notes (one CPU thread, batch 256; measured, see the model cards): the two critics
are two separate MLPs, because one batched `bmm` over stacked weights measured slower
than two plain `addmm` chains with MKL; the actor loss uses Q1 only and runs with the
critic's parameters frozen, so its backward pass computes no critic weight gradients;
target updates are one fused `_foreach_lerp_` per network; both Adams are torch's fused
kernel.
"""

from __future__ import annotations

import copy

import numpy as np
import torch
from torch import nn
from torch.nn import functional as F

from maskdp_zoo.experts.config import TD3Config, config_field_docs  # noqa: F401 - re-exported

# ----------------------------------------------------------------------------- networks


def mlp(in_dim: int, hidden_sizes: tuple[int, ...], out_dim: int) -> nn.Sequential:
    """Linear-ReLU-...-Linear (PyTorch's default Linear initialisation)."""
    layers: list[nn.Module] = []
    for h in hidden_sizes:
        layers += [nn.Linear(in_dim, h), nn.ReLU()]
        in_dim = h
    layers.append(nn.Linear(in_dim, out_dim))
    return nn.Sequential(*layers)


class Actor(nn.Module):
    """Deterministic policy: a = tanh(MLP(obs)), in [-1, 1]^action_dim."""

    def __init__(self, obs_dim: int, action_dim: int, hidden_sizes: tuple[int, ...] = (256, 256)):
        super().__init__()
        self.obs_dim, self.action_dim, self.hidden_sizes = obs_dim, action_dim, tuple(hidden_sizes)
        self.net = mlp(obs_dim, self.hidden_sizes, action_dim)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        return torch.tanh(self.net(obs))


class TwinCritic(nn.Module):
    """Two independent Q(obs, action) MLPs."""

    def __init__(self, obs_dim: int, action_dim: int, hidden_sizes: tuple[int, ...] = (256, 256)):
        super().__init__()
        self.q1 = mlp(obs_dim + action_dim, tuple(hidden_sizes), 1)
        self.q2 = mlp(obs_dim + action_dim, tuple(hidden_sizes), 1)

    def forward(self, obs: torch.Tensor, action: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        x = torch.cat([obs, action], dim=-1)
        return self.q1(x), self.q2(x)

    def q1_value(self, obs: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        return self.q1(torch.cat([obs, action], dim=-1))


# ------------------------------------------------------------------------ replay buffer


class NStepReplay:
    """Preallocated ring buffer of n-step transitions (obs, action, R, discount, next_obs).

    `add` takes one environment step at a time and keeps the last n steps of the current
    episode; each stored transition is

        obs_t, action_t, R = sum_{k<m} gamma^k r_{t+k}, discount = gamma^m (0 if the episode
        terminated inside those m steps), next_obs = obs_{t+m}

    with m = n, or fewer at the end of an episode. A truncated episode (time limit) is not
    terminal: its last transitions bootstrap from the final observation. The arrays are
    numpy, shared with torch tensors, so a batch is one index per array.
    """

    def __init__(self, obs_dim: int, action_dim: int, capacity: int, n_step: int, discount: float):
        self.capacity, self.n_step, self.gamma = int(capacity), int(n_step), float(discount)
        self.obs = np.zeros((self.capacity, obs_dim), np.float32)
        self.next_obs = np.zeros((self.capacity, obs_dim), np.float32)
        self.action = np.zeros((self.capacity, action_dim), np.float32)
        self.reward = np.zeros((self.capacity, 1), np.float32)
        self.discount = np.zeros((self.capacity, 1), np.float32)
        self._torch = [torch.from_numpy(a) for a in (self.obs, self.action, self.reward, self.discount, self.next_obs)]
        self.size = 0
        self._next = 0
        self._pending: list[tuple[np.ndarray, np.ndarray, float]] = []  # last steps of the episode

    def __len__(self) -> int:
        return self.size

    def _store(self, obs, action, ret, disc, next_obs) -> None:
        i = self._next
        self.obs[i], self.action[i], self.reward[i, 0], self.discount[i, 0], self.next_obs[i] = (
            obs,
            action,
            ret,
            disc,
            next_obs,
        )
        self._next = (i + 1) % self.capacity
        self.size = min(self.size + 1, self.capacity)

    def _emit_first(self, next_obs, terminated: bool) -> None:
        ret = 0.0
        for k, (_, _, r) in enumerate(self._pending):
            ret += self.gamma**k * r
        disc = 0.0 if terminated else self.gamma ** len(self._pending)
        obs, action, _ = self._pending.pop(0)
        self._store(obs, action, ret, disc, next_obs)

    def add(self, obs, action, reward: float, next_obs, terminated: bool, truncated: bool) -> None:
        self._pending.append((obs, action, float(reward)))
        if terminated or truncated:
            while self._pending:
                self._emit_first(next_obs, terminated)
        elif len(self._pending) == self.n_step:
            self._emit_first(next_obs, False)

    def end_episode(self) -> None:
        """Drop the unfinished steps of an episode cut short from outside (not stored)."""
        self._pending.clear()

    def sample(self, batch_size: int, generator: torch.Generator) -> list[torch.Tensor]:
        idx = torch.randint(0, self.size, (batch_size,), generator=generator)
        return [t[idx] for t in self._torch]


# -------------------------------------------------------------------------------- agent


class TD3Agent:
    """Actor, twin critics, their target copies, two Adam optimisers and the TD3 update."""

    def __init__(self, obs_dim: int, action_dim: int, config: TD3Config, seed: int = 0):
        self.cfg = config.check()
        self.obs_dim, self.action_dim = int(obs_dim), int(action_dim)
        torch.manual_seed(seed)  # network initialisation
        self.actor = Actor(obs_dim, action_dim, config.hidden_sizes)
        self.critic = TwinCritic(obs_dim, action_dim, config.hidden_sizes)
        self.actor_target = copy.deepcopy(self.actor).requires_grad_(False)
        self.critic_target = copy.deepcopy(self.critic).requires_grad_(False)
        # fused: one kernel per step for all tensors (measured 10-15% off the update on CPU)
        self.actor_optim = torch.optim.Adam(self.actor.parameters(), lr=config.actor_lr, fused=True)
        self.critic_optim = torch.optim.Adam(self.critic.parameters(), lr=config.critic_lr, fused=True)
        self.generator = torch.Generator().manual_seed(seed)  # batch indices and target noise
        self.num_updates = 0
        self._pairs = [
            (list(self.actor_target.parameters()), list(self.actor.parameters())),
            (list(self.critic_target.parameters()), list(self.critic.parameters())),
        ]
        self._critic_params = list(self.critic.parameters())

    # -- acting
    @torch.inference_mode()
    def act(self, obs: np.ndarray) -> np.ndarray:
        """Deterministic action for one observation [obs_dim] (float32 numpy)."""
        return self.actor(torch.from_numpy(np.asarray(obs, np.float32)).unsqueeze(0))[0].numpy()

    # -- learning
    def update(self, batch: list[torch.Tensor]) -> dict[str, float] | None:
        """One critic step; every `policy_delay`-th call also an actor step and the target
        updates. Returns losses on actor steps (as tensors' floats), else None."""
        cfg = self.cfg
        obs, action, ret, disc, next_obs = batch

        # Critic target: clipped double Q with target policy smoothing, n-step return.
        with torch.no_grad():
            noise = (torch.randn(action.shape, generator=self.generator) * cfg.policy_noise).clamp_(
                -cfg.noise_clip, cfg.noise_clip
            )
            next_action = (self.actor_target(next_obs) + noise).clamp_(-1.0, 1.0)
            q1_t, q2_t = self.critic_target(next_obs, next_action)
            target = ret + disc * torch.minimum(q1_t, q2_t)

        q1, q2 = self.critic(obs, action)
        critic_loss = F.mse_loss(q1, target) + F.mse_loss(q2, target)
        self.critic_optim.zero_grad(set_to_none=True)
        critic_loss.backward()
        self.critic_optim.step()
        self.num_updates += 1

        if self.num_updates % cfg.policy_delay:
            return None

        # Delayed actor step: maximise Q1(s, pi(s)); critic weights frozen (no grads for them).
        for p in self._critic_params:
            p.requires_grad_(False)
        actor_loss = -self.critic.q1_value(obs, self.actor(obs)).mean()
        self.actor_optim.zero_grad(set_to_none=True)
        actor_loss.backward()
        self.actor_optim.step()
        for p in self._critic_params:
            p.requires_grad_(True)

        # Polyak averaging of both target networks.
        with torch.no_grad():
            for target_params, params in self._pairs:
                torch._foreach_lerp_(target_params, params, cfg.tau)
        return {"critic_loss": critic_loss.detach(), "actor_loss": actor_loss.detach(), "q": q1.detach().mean()}

    # -- checkpoint helpers: flat {name: tensor} dicts (safetensors) + JSON-able scalars
    def modules(self) -> dict[str, nn.Module]:
        return {
            "actor": self.actor,
            "critic": self.critic,
            "actor_target": self.actor_target,
            "critic_target": self.critic_target,
        }

    def optimizers(self) -> dict[str, torch.optim.Optimizer]:
        return {"actor_optim": self.actor_optim, "critic_optim": self.critic_optim}

    def state_tensors(self) -> dict[str, torch.Tensor]:
        out: dict[str, torch.Tensor] = {}
        for name, module in self.modules().items():
            for k, v in module.state_dict().items():
                out[f"{name}.{k}"] = v.detach().clone().contiguous()
        for name, opt in self.optimizers().items():
            for idx, st in opt.state_dict()["state"].items():
                for k, v in st.items():
                    out[f"{name}.state.{idx}.{k}"] = torch.as_tensor(v).detach().clone().contiguous()
        out["rng.torch_generator"] = self.generator.get_state()
        return out

    def state_scalars(self) -> dict:
        return {
            "num_updates": self.num_updates,
            "optim_param_groups": {
                name: [{k: v for k, v in g.items() if k != "params"} for g in opt.state_dict()["param_groups"]]
                for name, opt in self.optimizers().items()
            },
        }

    def load_state(self, tensors: dict[str, torch.Tensor], scalars: dict) -> None:
        """Inverse of `state_tensors`/`state_scalars`; raises ValueError on any mismatch."""
        for name, module in self.modules().items():
            expected = module.state_dict()
            sd = {}
            for k, v in expected.items():
                key = f"{name}.{k}"
                if key not in tensors:
                    raise ValueError(f"checkpoint has no tensor {key!r}")
                if tuple(tensors[key].shape) != tuple(v.shape):
                    raise ValueError(
                        f"checkpoint tensor {key!r} has shape {tuple(tensors[key].shape)}; "
                        f"this agent expects {tuple(v.shape)} (obs_dim={self.obs_dim}, "
                        f"action_dim={self.action_dim}, hidden={list(self.cfg.hidden_sizes)})"
                    )
                sd[k] = tensors[key]
            module.load_state_dict(sd)
        for name, opt in self.optimizers().items():
            current = opt.state_dict()
            state: dict[int, dict] = {}
            prefix = f"{name}.state."
            for key, v in tensors.items():
                if key.startswith(prefix):
                    idx, k = key[len(prefix) :].split(".", 1)
                    state.setdefault(int(idx), {})[k] = v
            groups = scalars["optim_param_groups"][name]
            if len(groups) != len(current["param_groups"]):
                raise ValueError(
                    f"checkpoint optimiser {name} has {len(groups)} param groups; expected "
                    f"{len(current['param_groups'])}"
                )
            param_groups = [{**g, "params": cg["params"]} for g, cg in zip(groups, current["param_groups"])]
            opt.load_state_dict({"state": state, "param_groups": param_groups})
        if "rng.torch_generator" in tensors:
            self.generator.set_state(tensors["rng.torch_generator"])
        self.num_updates = int(scalars["num_updates"])


__all__ = ["TD3Config", "mlp", "Actor", "TwinCritic", "NStepReplay", "TD3Agent", "config_field_docs"]
