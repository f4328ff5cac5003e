"""`OfflineTD3`: a policy finetuned for one task by offline RL on a fixed dataset of (relabelled)
rewards, the paper's "MaskDP for offline RL", plus the MLP agents people compare it with.

Training is TD3 (Fujimoto et al., 2018) run by the shared `fit` loop: each step draws a batch
of transitions with their state(-action) windows, regresses both critics onto the clipped
double-Q target with target-policy smoothing, and every `policy_delay` steps also moves the
actor up the first critic (with the critic's weights held fixed) and Polyak-averages both
target networks (`after_optimizer_step`). `objective="td3+bc"` adds TD3+BC's term,
lambda = bc_alpha / mean|Q| on -Q plus the squared error to the data's action;
`objective="bc"` trains the actor alone on that squared error.

Acting is in the plain task envs (`maskdp/<domain>-<task>-v0`): flat observations, one or a
batch; the policy keeps each env's last `context` states, cleared by `reset()` or
`predict(..., episode_start=...)`. Call `reset()` when an episode starts. In the goal,
multigoal and prompt envs it acts on their Dict observations' current state ("observation"),
as the TD3 experts do: it pursues its task, and reads no goal or prompt.
"""

from __future__ import annotations

import copy
from collections import deque

import numpy as np
import torch
import torch.nn.functional as F
from torch.func import functional_call

from maskdp_zoo.models import actor_critic
from maskdp_zoo.models.configs import OfflineTD3Config
from maskdp_zoo.policies.base import MAX_STD, OBS_SCHEMA, Policy, env_indices
from maskdp_zoo.task_observation import task_state


class OfflineTD3(Policy):
    config_class = OfflineTD3Config
    supported_kinds = tuple(OBS_SCHEMA)  # every kind: it acts on the current state alone

    def __init__(self, config: OfflineTD3Config):
        super().__init__(config)
        self.actor, self.critic = actor_critic.build(self.config)
        self.actor_target = copy.deepcopy(self.actor).requires_grad_(False)
        self.critic_target = None if self.critic is None else copy.deepcopy(self.critic).requires_grad_(False)
        self.register_buffer("num_updates", torch.zeros((), dtype=torch.int64))
        self._windows: dict[int, deque] = {}  # env -> its last `context` states
        self._taken: dict[int, deque] = {}  # env -> the actions it took after them
        self._actor_logs: dict[str, float] = {}
        self._flat = None

    # ------------------------------------------------------------------ construction
    @classmethod
    def from_source(cls, source, task: str, domain: str | None = None, **fields) -> "OfflineTD3":
        """A transformer actor-critic whose trunks (actor's and critic's alike) start from the
        encoder of a pretrained MaskDP (``"maskdp-walker"``, a path, ...) or the transformer of
        a pretrained GPT, with its width, heads, depth and state statistics; ``source=None``
        gives the same architecture at random (``domain`` then names the dims, and `fields`
        may set width/depth/heads). Heads are new. `fields`: other `OfflineTD3Config` fields;
        ``decoder_blocks=`` the MaskDP source's decoder depth also copies its decoder (and mask
        token) after the encoder, and ``decoder_window=`` the number of steps it decodes."""
        from maskdp_envs.tasks import task_spec
        from maskdp_zoo.policies import from_pretrained

        if source is None:
            if domain is None:
                raise ValueError("a scratch OfflineTD3 needs domain= (or a pretrained source)")
            spec = task_spec(domain, task)
            config = OfflineTD3Config(
                domain=domain, task=task, obs_dim=spec.obs_dim, action_dim=spec.action_dim, init="scratch", **fields
            )
            return cls(config)
        src = from_pretrained(source)
        kind = src.config.model_type if isinstance(src, Policy) else "TD3 expert"  # else an ExpertActor
        if kind not in ("maskdp", "gpt"):
            raise ValueError(f"offline RL finetunes a MaskDP or GPT checkpoint; {source} is a {kind}")
        fixed = sorted(set(fields) & {"width", "heads", "depth", "obs_dim", "action_dim", "domain", "init"})
        if fixed:
            raise ValueError(f"{fixed} come from the pretrained checkpoint {source}; they cannot be set")
        c = src.config
        if domain is not None and domain != c.domain:
            raise ValueError(f"{source} was pretrained on {c.domain}, not {domain}")
        task_spec(c.domain, task)  # a task of the source's domain
        context = fields.pop("context", OfflineTD3Config.context)
        if context > c.context:
            raise ValueError(f"context {context} exceeds the {c.context} steps {source} was pretrained on")
        if fields.get("decoder_window", 0) > c.context:
            raise ValueError(
                f"decoder_window {fields['decoder_window']} exceeds the {c.context} steps {source} was pretrained on"
            )
        decoder = fields.get("decoder_blocks", 0)
        if decoder and decoder != (c.decoder_depth if kind == "maskdp" else 0):
            raise ValueError(
                f"decoder_blocks {decoder}: only a MaskDP source's own decoder can follow its encoder "
                f"({source} is a {kind}" + (f" with {c.decoder_depth} decoder blocks)" if kind == "maskdp" else ")")
            )
        config = OfflineTD3Config(
            domain=c.domain,
            task=task,
            obs_dim=c.obs_dim,
            action_dim=c.action_dim,
            width=c.width,
            heads=c.heads,
            depth=c.encoder_depth if kind == "maskdp" else c.depth,
            init=kind,
            source=str(source),
            context=context,
            **fields,
        )
        policy = cls(config)
        net = src.model.encoder if kind == "maskdp" else src.model.transformer
        with_critic = policy.critic is not None and config.pretrained == "actor+critic"
        trunks = [policy.actor.trunk] + ([policy.critic.trunk] if with_critic else [])
        for trunk in trunks:
            trunk.state_embed.load_state_dict(src.model.state_embed.state_dict())
            trunk.action_embed.load_state_dict(src.model.action_embed.state_dict())
            trunk.transformer.load_state_dict(net.state_dict())
            if trunk.decoder is not None:
                for part in ("decoder", "decoder_state_proj", "decoder_action_proj"):
                    getattr(trunk, part).load_state_dict(getattr(src.model, part).state_dict())
                trunk.mask_token.data.copy_(src.model.mask_token)
        policy.state_mean.copy_(src.state_mean)
        policy.state_std.copy_(src.state_std)
        policy.sync_targets()
        return policy

    @torch.no_grad()
    def sync_targets(self) -> None:
        """Target networks := the current ones."""
        self.actor_target.load_state_dict(self.actor.state_dict())
        if self.critic is not None:
            self.critic_target.load_state_dict(self.critic.state_dict())

    # ------------------------------------------------------------------ training
    def parameter_groups(self, lr: float) -> list[dict]:
        """The optimiser's groups (`fit`'s `make_optimizer`): the trunks at lr x
        `trunk_lr_scale`, the heads at lr. One group when the scale is 1."""
        scale = self.config.trunk_lr_scale
        if scale == 1.0:
            return [{"params": list(self.parameters()), "lr": lr}]
        nets = [self.actor] + ([self.critic] if self.critic is not None else [])
        trunk = {id(p) for net in nets for p in net.trunk.parameters()}
        params = list(self.parameters())
        return [
            {"params": [p for p in params if id(p) in trunk], "lr": lr * scale},
            {"params": [p for p in params if id(p) not in trunk], "lr": lr},
        ]

    def sample_batch(self, dataset, batch_size: int, rng: np.random.Generator) -> dict[str, torch.Tensor]:
        """Transitions s_t -> s_t+1 drawn uniformly from all episodes, each with the window of
        its last `context` steps (fewer at an episode's start, right-padded): the current
        states and (state, action) pairs ending at t, the next window ending at t+1 (its last
        action is the target actor's), and the reward r_t+1."""
        states, actions, rewards, offsets, lengths = self._flat_data(dataset)
        T = self.config.context
        flat = rng.integers(0, lengths.sum(), size=batch_size)
        ends = np.cumsum(lengths)
        ep = np.searchsorted(ends, flat, side="right")
        t = flat - (ends - lengths)[ep]  # transition t -> t+1 of episode ep, 0 <= t < length
        steps = np.arange(T)
        out = {}
        for name, last, n_valid_actions in (("", t, 0), ("next_", t + 1, 1)):
            n = np.minimum(last + 1, T)
            rows = (offsets[ep] + last - n + 1)[:, None] + steps  # state rows of the window
            valid = steps < n[:, None]
            acts = valid & (steps < (n - n_valid_actions)[:, None])  # the next window's last action is the actor's
            rows = np.where(valid, rows, offsets[ep][:, None])
            out[f"{name}states"] = torch.from_numpy(states[rows] * valid[..., None])
            out[f"{name}actions"] = torch.from_numpy(actions[np.minimum(rows + 1, len(actions) - 1)] * acts[..., None])
            out[f"{name}lengths"] = torch.from_numpy(n)
        out["reward"] = torch.from_numpy(rewards[offsets[ep] + t + 1][:, None])
        return out

    def _flat_data(self, dataset):
        """The dataset's episodes as contiguous arrays (built once per dataset): states and
        actions [sum(L+1), .], rewards [sum(L+1)], each episode's first row and its length."""
        if self._flat is not None and self._flat[0] is dataset:
            return self._flat[1]
        if not hasattr(dataset, "rewards"):
            raise TypeError("OfflineTD3 trains on a TrajectoryDataset with rewards (dataset.rewards)")
        self._check_task_of(dataset)
        lengths = np.asarray(dataset.lengths, np.int64)
        offsets = np.concatenate([[0], np.cumsum(lengths + 1)[:-1]])
        data = (
            np.concatenate(dataset.states).astype(np.float32),
            np.concatenate(dataset.actions).astype(np.float32),
            np.concatenate(dataset.rewards).astype(np.float32),
            offsets,
            lengths,
        )
        self._flat = (dataset, data)
        return data

    def _check_task_of(self, dataset) -> None:
        """Refuse a dataset whose `task_names` name tasks (``"walker-walk"``, as
        `TrajectoryDataset.from_directories` labels a task's directory) other than this policy's
        own alone: its rewards are another task's. Labels that name no task are not checked."""
        from maskdp_envs.tasks import all_tasks

        own = f"{self.config.domain}-{self.config.task}"
        names = set(getattr(dataset, "task_names", ()))
        if self.config.task and names & {f"{d}-{t}" for d, t in all_tasks()} and names != {own}:
            raise ValueError(
                f"this OfflineTD3 learns {own} from the dataset's rewards, but the dataset's episodes are of "
                f"{sorted(names)} (its task_names), so their rewards are not {own}'s alone; train it on {own} "
                "data, or build it for the data's task (from_source(..., task=...))"
            )

    def forward(self, batch: dict[str, torch.Tensor]) -> tuple[torch.Tensor, dict[str, float]]:
        cfg = self.config
        s, a, n = self.normalize(batch["states"]), batch["actions"], batch["lengths"]
        last = F.one_hot(n - 1, s.shape[1]).bool()[..., None]  # [B, T, 1], the window's last pair
        data_action = a[torch.arange(len(a)), n - 1]
        if cfg.objective == "bc":
            bc = (self.actor(s, n, a) - data_action).pow(2).mean()
            return bc, {"loss": bc.item(), "bc_loss": bc.item()}

        # Critics: clipped double Q with target policy smoothing.
        with torch.no_grad():
            s2, n2 = self.normalize(batch["next_states"]), batch["next_lengths"]
            last2 = F.one_hot(n2 - 1, s2.shape[1]).bool()[..., None]
            noise = (torch.randn_like(data_action) * cfg.policy_noise).clamp(-cfg.noise_clip, cfg.noise_clip)
            next_action = (self.actor_target(s2, n2, batch["next_actions"]) + noise).clamp(-1.0, 1.0)
            a2 = torch.where(last2, next_action[:, None], batch["next_actions"])
            q1_t, q2_t = self.critic_target(s2, a2, n2)
            target = batch["reward"] + cfg.discount * torch.minimum(q1_t, q2_t)
        q1, q2 = self.critic(s, a, n)
        critic_loss = F.mse_loss(q1, target) + F.mse_loss(q2, target)
        loss = critic_loss
        if self.training:
            self.num_updates += 1

        # Delayed actor step: up Q1 of its own action, the critic's weights held fixed.
        if int(self.num_updates) % cfg.policy_delay == 0:
            pi = self.actor(s, n, a)
            frozen = {k: v.detach() for k, v in self.critic.named_parameters()}
            q = functional_call(self.critic, frozen, (s, torch.where(last, pi[:, None], a), n))[0]
            if cfg.objective == "td3+bc":
                lam = cfg.bc_alpha / q.abs().mean().detach().clamp(min=1e-6)
                bc = (pi - data_action).pow(2).mean()
                actor_loss = -lam * q.mean() + bc
                self._actor_logs = {"actor_loss": actor_loss.item(), "bc_loss": bc.item()}
            else:
                actor_loss = -q.mean()
                self._actor_logs = {"actor_loss": actor_loss.item()}
            loss = loss + actor_loss
        return loss, {"loss": loss.item(), "critic_loss": critic_loss.item(), "q": q1.mean().item(), **self._actor_logs}

    @torch.no_grad()
    def after_optimizer_step(self) -> None:
        """Polyak-average the target networks after each actor step (`fit` calls this)."""
        if self.critic is None or int(self.num_updates) % self.config.policy_delay:
            return
        tau = self.config.tau
        for target, net in ((self.actor_target, self.actor), (self.critic_target, self.critic)):
            torch._foreach_lerp_(list(target.parameters()), list(net.parameters()), tau)

    # ------------------------------------------------------------------ acting
    def reset(self, env_ids=None) -> None:
        super().reset(env_ids)
        if env_ids is None:
            self._windows.clear()
            self._taken.clear()
        else:
            for i in env_indices(env_ids):
                self._windows.pop(i, None)
                self._taken.pop(i, None)

    @torch.inference_mode()
    def act(self, observation, kind: str | None = None) -> np.ndarray:
        """Action(s) for one flat task observation [D] or a batch [N, D], or for the Dict
        observation of a goal, multigoal or prompt env (its "observation" entry, [D] or [N, D])."""
        return self._act_checked(*self._check_flat(observation, kind))

    def _act_checked(self, obs: np.ndarray, batched: bool) -> np.ndarray:
        T = self.config.context
        states = torch.zeros(len(obs), T, self.config.obs_dim)
        reads_actions = self.config.actor_reads == "states+actions"
        taken = torch.zeros(len(obs), T, self.config.action_dim) if reads_actions else None
        lengths = torch.zeros(len(obs), dtype=torch.int64)
        for i, o in enumerate(obs):
            window = self._windows.setdefault(i, deque(maxlen=T))
            window.append(o)
            lengths[i] = len(window)
            states[i, : len(window)] = torch.from_numpy(np.stack(window))
            if reads_actions and len(window) > 1:  # the actions taken after the window's earlier states
                taken[i, : len(window) - 1] = torch.from_numpy(np.stack(list(self._taken[i])[1 - len(window) :]))
        was_training = self.training
        self.eval()
        try:
            actions = self.actor(
                self.normalize(states) * (torch.arange(T)[None, :, None] < lengths[:, None, None]), lengths, taken
            )
        finally:
            self.train(was_training)
        actions = actions.numpy().astype(np.float32)
        if not np.isfinite(actions).all():
            bad = np.flatnonzero(~np.isfinite(actions).all(axis=1))
            self.reset(bad)
            raise FloatingPointError(f"the actor produced non-finite actions for env(s) {bad.tolist()}")
        if reads_actions:
            for i, action in enumerate(actions):
                self._taken.setdefault(i, deque(maxlen=T)).append(action)
        return actions if batched else actions[0]

    def predict(self, observation, state=None, episode_start=None, deterministic: bool = True, kind=None):
        """SB3-style (action, state); `episode_start` (one bool per env) clears those envs' windows."""
        obs, batched = self._check_flat(observation, kind)
        if episode_start is not None:
            raw = np.asarray(episode_start)
            if raw.dtype.kind not in "biu" or raw.size != len(obs) or raw.ndim > 1:
                raise ValueError(
                    f"episode_start must hold one bool per env ({len(obs)}); got {raw.dtype} of shape {raw.shape}"
                )
            self.reset(np.flatnonzero(np.atleast_1d(raw).astype(bool)))
        with torch.inference_mode():
            return self._act_checked(obs, batched), state

    def _check_flat(self, observation, kind: str | None = None) -> tuple[np.ndarray, bool]:
        """The states to act on as a checked [N, D] batch, and whether they came batched."""
        self._check_float32_cpu()
        if kind is not None:
            self._check_kind(kind)
        D = self.config.obs_dim
        obs, name = task_state(observation, "OfflineTD3")
        if kind not in (None, "task") and name == "observation":
            raise ValueError(
                f"got a flat observation, which plain task envs emit, with kind={kind!r}; a {kind} env's "
                "observations are Dicts (OfflineTD3 acts on their 'observation')"
            )
        if obs.ndim not in (1, 2) or obs.shape[-1] != D:
            raise ValueError(
                f"{name} has shape {obs.shape}; this offline-td3 checkpoint "
                f"({self.config.domain}-{self.config.task}) expects ({D},) or (N, {D})"
            )
        mean, _, limit = self._state_stats()
        if (np.abs(obs - mean) > limit).any():
            raise ValueError(f"{name} is more than {MAX_STD:.0e} standard deviations from the training data")
        batched = obs.ndim == 2
        return (obs if batched else obs[None]), batched
