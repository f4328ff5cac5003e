"""Random Network Distillation (Burda et al., 2019, "Exploration by Random Network Distillation"):
an intrinsic reward for exploring without a task.

A fixed, randomly initialised network embeds each observation; a predictor network learns to
reproduce that embedding on the states it is trained on. Its error stays large on states
seldom seen, so it rewards visiting them. As in ExoRL's RND agent, observations are
standardised by running statistics (and clipped to ±5), and the reward is the prediction
error divided by the running standard deviation of that error.
"""

from __future__ import annotations

import torch
from torch import nn

from maskdp_zoo.experts.td3 import mlp


class RunningMeanStd(nn.Module):
    """Mean and variance of everything seen so far, merged batch by batch (Chan et al.)."""

    def __init__(self, shape: tuple[int, ...]):
        super().__init__()
        self.register_buffer("mean", torch.zeros(shape, dtype=torch.float64))
        self.register_buffer("var", torch.ones(shape, dtype=torch.float64))
        self.register_buffer("count", torch.tensor(1e-4, dtype=torch.float64))

    def update(self, x: torch.Tensor) -> None:
        x = x.detach().to(torch.float64).reshape(-1, *self.mean.shape)
        n, mean, var = x.shape[0], x.mean(0), x.var(0, unbiased=False)
        total = self.count + n
        delta = mean - self.mean
        self.var.copy_((self.var * self.count + var * n + delta**2 * self.count * n / total) / total)
        self.mean.add_(delta * n / total)
        self.count.copy_(total)


class RND(nn.Module):
    """The target and predictor networks, their statistics and the predictor's optimiser."""

    def __init__(self, obs_dim: int, hidden: int = 256, embedding: int = 64, lr: float = 1e-4, seed: int = 0):
        super().__init__()
        torch.manual_seed(seed + 7919)  # not the agent's seed: the actor's first layer has this shape too
        self.target = mlp(obs_dim, (hidden, hidden), embedding).requires_grad_(False)
        self.predictor = mlp(obs_dim, (hidden, hidden), embedding)
        self.obs_stats = RunningMeanStd((obs_dim,))
        self.error_stats = RunningMeanStd(())
        self.optim = torch.optim.Adam(self.predictor.parameters(), lr=lr)

    def reward(self, next_obs: torch.Tensor) -> torch.Tensor:
        """The intrinsic reward [B, 1] of arriving in `next_obs` [B, obs_dim], and one predictor
        step on that batch (statistics updated first, as ExoRL does)."""
        self.obs_stats.update(next_obs)
        std = (self.obs_stats.var + 1e-8).sqrt().float()
        x = ((next_obs - self.obs_stats.mean.float()) / std).clamp(-5.0, 5.0)
        error = (self.predictor(x) - self.target(x)).pow(2).mean(-1, keepdim=True)  # [B, 1]
        self.optim.zero_grad(set_to_none=True)
        error.mean().backward()
        self.optim.step()
        error = error.detach()
        self.error_stats.update(error)
        return error / ((self.error_stats.var + 1e-8).sqrt().float())

    def state_tensors(self) -> dict[str, torch.Tensor]:
        out = {f"rnd.{k}": v.detach().clone().contiguous() for k, v in self.state_dict().items()}
        for idx, st in self.optim.state_dict()["state"].items():
            for k, v in st.items():
                out[f"rnd_optim.state.{idx}.{k}"] = torch.as_tensor(v).detach().clone().contiguous()
        return out

    def load_state_tensors(self, tensors: dict[str, torch.Tensor]) -> None:
        own = {k[len("rnd.") :]: v for k, v in tensors.items() if k.startswith("rnd.")}
        if set(own) != set(self.state_dict()):
            raise ValueError("checkpoint's RND tensors do not match this RND (another size, or not an RND run)")
        self.load_state_dict(own)
        state: dict[int, dict] = {}
        for key, v in tensors.items():
            if key.startswith("rnd_optim.state."):
                idx, k = key[len("rnd_optim.state.") :].split(".", 1)
                state.setdefault(int(idx), {})[k] = v
        groups = self.optim.state_dict()["param_groups"]
        self.optim.load_state_dict({"state": state, "param_groups": groups})
