"""TD3 training speed: our expert trainer's env-steps/s against a CleanRL-style single-file TD3
loop written here from the algorithm, both measured in the same process, interleaved.

    python benchmarks/td3_speed.py [--tasks walker-walk quadruped-walk] [--chunks 6] [--chunk-steps 300]

Both do the same work per env step: one env step, one critic update on a batch of 256 from
the replay buffer, an actor update and Polyak target updates every second step, with 2x256
MLPs, 1-step targets (ours runs with n_step=1 here) and the same hyperparameters. The
reference is written the way CleanRL's td3_continuous_action.py is: two separate Q
networks with their own targets, tensors made from numpy each step, targets updated by a
Python loop over parameters, and an actor loss that backpropagates into the critic's
weights. After a warm-up (random steps, then a few updates), chunks alternate between the
two, so machine load hits both alike; the printed ratio is ours / reference env-steps/s.
Absolute rates on a shared machine are noise; read the ratio.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from maskdp_envs.base import DMControlEnv
from maskdp_zoo.experts.td3 import NStepReplay, TD3Agent, TD3Config

BATCH, GAMMA, TAU, POLICY_NOISE, NOISE_CLIP, POLICY_FREQ, EXPLORATION = 256, 0.99, 0.005, 0.2, 0.5, 2, 0.1


# ---------------------------------------------------------------- the CleanRL-style reference
class QNetwork(nn.Module):
    def __init__(self, obs_dim, act_dim):
        super().__init__()
        self.fc1, self.fc2, self.fc3 = nn.Linear(obs_dim + act_dim, 256), nn.Linear(256, 256), nn.Linear(256, 1)

    def forward(self, x, a):
        x = torch.cat([x, a], 1)
        return self.fc3(F.relu(self.fc2(F.relu(self.fc1(x)))))


class PolicyNet(nn.Module):
    def __init__(self, obs_dim, act_dim):
        super().__init__()
        self.fc1, self.fc2, self.fc_mu = nn.Linear(obs_dim, 256), nn.Linear(256, 256), nn.Linear(256, act_dim)

    def forward(self, x):
        return torch.tanh(self.fc_mu(F.relu(self.fc2(F.relu(self.fc1(x))))))


class Reference:
    """One env step plus one TD3 update per `step()`, CleanRL style."""

    def __init__(self, env, seed):
        D, A = env.observation_space.shape[0], env.action_space.shape[0]
        torch.manual_seed(seed)
        self.env, self.A = env, A
        self.actor, self.qf1, self.qf2 = PolicyNet(D, A), QNetwork(D, A), QNetwork(D, A)
        self.target_actor, self.qf1_target, self.qf2_target = PolicyNet(D, A), QNetwork(D, A), QNetwork(D, A)
        self.target_actor.load_state_dict(self.actor.state_dict())
        self.qf1_target.load_state_dict(self.qf1.state_dict())
        self.qf2_target.load_state_dict(self.qf2.state_dict())
        self.q_optimizer = torch.optim.Adam(list(self.qf1.parameters()) + list(self.qf2.parameters()), lr=3e-4)
        self.actor_optimizer = torch.optim.Adam(self.actor.parameters(), lr=3e-4)
        n = 200_000
        self.obs_buf, self.next_buf = np.zeros((n, D), np.float32), np.zeros((n, D), np.float32)
        self.act_buf, self.rew_buf, self.done_buf = np.zeros((n, A), np.float32), np.zeros(n, np.float32), np.zeros(n)
        self.size, self.global_step, self.rng = 0, 0, np.random.default_rng(seed)
        self.obs, _ = env.reset(seed=seed)

    def step(self, learn=True):
        if not learn:
            actions = self.rng.uniform(-1, 1, self.A).astype(np.float32)
        else:
            with torch.no_grad():
                actions = self.actor(torch.Tensor(self.obs).unsqueeze(0))[0]
                actions += torch.normal(0, EXPLORATION, size=actions.shape)
                actions = actions.numpy().clip(-1, 1)
        next_obs, reward, terminated, truncated, _ = self.env.step(actions)
        i = self.size % len(self.obs_buf)
        self.obs_buf[i], self.next_buf[i], self.act_buf[i] = self.obs, next_obs, actions
        self.rew_buf[i], self.done_buf[i] = reward, float(terminated)
        self.size += 1
        self.obs = self.env.reset()[0] if terminated or truncated else next_obs
        self.global_step += 1
        if learn:
            self.update()

    def update(self):
        idx = self.rng.integers(0, min(self.size, len(self.obs_buf)), BATCH)
        obs, next_obs = torch.tensor(self.obs_buf[idx]), torch.tensor(self.next_buf[idx])
        actions, rewards = torch.tensor(self.act_buf[idx]), torch.tensor(self.rew_buf[idx])
        dones = torch.tensor(self.done_buf[idx], dtype=torch.float32)
        with torch.no_grad():
            clipped_noise = (torch.randn_like(actions) * POLICY_NOISE).clamp(-NOISE_CLIP, NOISE_CLIP)
            next_state_actions = (self.target_actor(next_obs) + clipped_noise).clamp(-1, 1)
            qf1_next_target = self.qf1_target(next_obs, next_state_actions)
            qf2_next_target = self.qf2_target(next_obs, next_state_actions)
            min_qf_next_target = torch.min(qf1_next_target, qf2_next_target)
            next_q_value = rewards.flatten() + (1 - dones.flatten()) * GAMMA * min_qf_next_target.view(-1)
        qf1_a_values = self.qf1(obs, actions).view(-1)
        qf2_a_values = self.qf2(obs, actions).view(-1)
        qf_loss = F.mse_loss(qf1_a_values, next_q_value) + F.mse_loss(qf2_a_values, next_q_value)
        self.q_optimizer.zero_grad()
        qf_loss.backward()
        self.q_optimizer.step()
        if self.global_step % POLICY_FREQ == 0:
            actor_loss = -self.qf1(obs, self.actor(obs)).mean()
            self.actor_optimizer.zero_grad()
            actor_loss.backward()
            self.actor_optimizer.step()
            for net, target in (
                (self.actor, self.target_actor),
                (self.qf1, self.qf1_target),
                (self.qf2, self.qf2_target),
            ):
                for param, target_param in zip(net.parameters(), target.parameters()):
                    target_param.data.copy_(TAU * param.data + (1 - TAU) * target_param.data)


# ------------------------------------------------------------------------- ours, step by step
class Ours:
    """The same step with `maskdp_zoo.experts` (TD3Agent, NStepReplay), as its trainer does it."""

    def __init__(self, env, seed):
        D, A = env.observation_space.shape[0], env.action_space.shape[0]
        cfg = TD3Config(batch_size=BATCH, n_step=1, exploration_noise=EXPLORATION).check()
        self.env, self.A, self.cfg = env, A, cfg
        self.agent = TD3Agent(D, A, cfg, seed=seed)
        self.replay = NStepReplay(D, A, 200_000, 1, GAMMA)
        self.rng = np.random.default_rng(seed)
        self.obs, _ = env.reset(seed=seed)

    def step(self, learn=True):
        if not learn:
            action = self.rng.uniform(-1, 1, self.A).astype(np.float32)
        else:
            noise = self.rng.normal(0.0, self.cfg.exploration_noise, self.A).astype(np.float32)
            action = np.clip(self.agent.act(self.obs) + noise, -1.0, 1.0)
        next_obs, reward, terminated, truncated, _ = self.env.step(action)
        self.replay.add(self.obs, action, reward, next_obs, terminated, truncated)
        self.obs = next_obs
        if terminated or truncated:
            self.obs, _ = self.env.reset()
            self.replay.end_episode()
        if learn:
            self.agent.update(self.replay.sample(BATCH, self.agent.generator))


def rate(runner, steps: int) -> float:
    t0 = time.perf_counter()
    for _ in range(steps):
        runner.step()
    return steps / (time.perf_counter() - t0)


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--tasks", nargs="+", default=["walker-walk", "quadruped-walk"])
    p.add_argument("--chunks", type=int, default=6)
    p.add_argument("--chunk-steps", type=int, default=300)
    p.add_argument("--threads", type=int, default=1)
    args = p.parse_args()
    torch.set_num_threads(args.threads)
    out = []
    for task in args.tasks:
        domain, name = task.split("-", 1)
        ours, ref = Ours(DMControlEnv(domain, name), 0), Reference(DMControlEnv(domain, name), 0)
        for runner in (ours, ref):  # fill the buffer, then warm the kernels up
            for _ in range(1000):
                runner.step(learn=False)
            rate(runner, 50)
        rates = {"ours": [], "reference": []}
        for _ in range(args.chunks):
            rates["ours"].append(rate(ours, args.chunk_steps))
            rates["reference"].append(rate(ref, args.chunk_steps))
        o, r = float(np.median(rates["ours"])), float(np.median(rates["reference"]))
        out.append(
            {
                "task": task,
                "threads": args.threads,
                "chunks": args.chunks,
                "chunk_steps": args.chunk_steps,
                "ours_env_steps_per_s": round(o, 1),
                "reference_env_steps_per_s": round(r, 1),
                "ratio_ours_over_reference": round(o / r, 3),
            }
        )
        print(json.dumps(out[-1]), flush=True)


if __name__ == "__main__":
    main()
