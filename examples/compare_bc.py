"""Compare a behaviour-cloning agent of your own against the bundled MaskDP, on the suites the
zoo is scored on.

    python examples/compare_bc.py [--task walker-walk] [--episodes 10] [--steps 2000] [--limit 20]

1. collect noisy expert episodes with the bundled TD3 expert (ExoRL format, into --data);
2. train a goal-conditioned BC MLP in plain torch: the action in state s_t, given s_t and a
   state 15-19 steps later as the goal (hindsight relabelling, the goal suite's spacing);
3. `evaluate` both on the task's goal suite, the same entries and budgets for each, and print
   the call (better / worse / overlap, by 95% IQM interval) and the benchmark's table.

The BC agent is a plain callable, obs -> actions: observations come batched, one row per env.
"""

from __future__ import annotations

import argparse
import tempfile

import numpy as np
import torch
from torch import nn

import maskdp_zoo
from maskdp_zoo.data import TrajectoryDataset, collect
from maskdp_zoo.evaluation import evaluate
from maskdp_zoo.evaluation.report import call, comparison
from maskdp_zoo.experts.actor import ExpertActor
from maskdp_zoo.hub import resolve


class GoalBC:
    """An MLP from (state, goal), each standardised by the data's statistics, to the action."""

    def __init__(self, data: TrajectoryDataset, hidden: int = 256):
        stats = data.state_stats()
        self.mean, self.std = torch.from_numpy(stats.mean), torch.from_numpy(stats.std)
        D, A = data.obs_dim, data.action_dim
        self.net = nn.Sequential(nn.Linear(2 * D, hidden), nn.ReLU(), nn.Linear(hidden, hidden), nn.ReLU())
        self.net.append(nn.Linear(hidden, A)).append(nn.Tanh())

    def forward(self, states: torch.Tensor, goals: torch.Tensor) -> torch.Tensor:
        return self.net(torch.cat([(states - self.mean) / self.std, (goals - self.mean) / self.std], -1))

    def fit(self, data: TrajectoryDataset, steps: int, batch: int, seed: int) -> float:
        rng, opt = np.random.default_rng(seed), torch.optim.Adam(self.net.parameters(), lr=1e-3)
        for _ in range(steps):
            states, actions = data.sample(batch, 20, rng)  # windows of 20: (s_t, a_t taken in s_t)
            k = rng.integers(15, 20, batch)  # the goal: the state k steps after the first
            goals = states[np.arange(batch), k]
            loss = self.forward(torch.from_numpy(states[:, 0]), torch.from_numpy(goals)) - torch.from_numpy(
                actions[:, 0]
            )
            loss = loss.pow(2).mean()
            opt.zero_grad()
            loss.backward()
            opt.step()
        return loss.item()

    @torch.inference_mode()
    def __call__(self, obs: dict) -> np.ndarray:
        states, goals = (torch.as_tensor(obs[k], dtype=torch.float32) for k in ("observation", "desired_goal"))
        return self.forward(states, goals).numpy()  # [num_envs, action_dim]


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--task", default="walker-walk")
    p.add_argument("--model", default=None, help="the zoo model to compare with (default: maskdp-<domain>)")
    p.add_argument("--episodes", type=int, default=10, help="expert episodes to collect (1000 steps each)")
    p.add_argument("--steps", type=int, default=2000, help="BC gradient steps (batch 256)")
    p.add_argument("--limit", type=int, default=20, help="suite entries per suite seed")
    p.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2], help="suite seeds")
    p.add_argument("--data", default=None, help="where the episodes go (default: a temporary folder)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--threads", type=int, default=1)
    args = p.parse_args()
    torch.set_num_threads(args.threads)
    torch.manual_seed(args.seed)
    domain = args.task.split("-")[0]

    data_dir = args.data or tempfile.mkdtemp(prefix="maskdp-bc-")
    expert = ExpertActor.from_dir(resolve(f"td3-{args.task}"))
    collect(f"maskdp/{args.task}-v0", expert, args.episodes, 0.2, args.seed, data_dir, progress=False)
    data = TrajectoryDataset.from_directories(data_dir)
    print(f"1. {args.episodes} expert episodes (action noise 0.2) of {args.task} in {data_dir}: {data.num_steps} steps")

    bc = GoalBC(data)
    loss = bc.fit(data, args.steps, 256, args.seed)
    print(f"2. goal-conditioned BC MLP, {args.steps} steps: last batch's action MSE {loss:.4f}")

    kw = dict(seeds=args.seeds, limit=args.limit, progress=False)
    name = args.model or f"maskdp-{domain}"
    mine = evaluate(bc, args.task, "goal", **kw)
    ours = evaluate(maskdp_zoo.from_pretrained(name), args.task, "goal", **kw)
    mine["method"], ours["method"] = "my BC", name
    print(f"3. {name} against my BC on the goal suite, seeds {args.seeds}, first {args.limit} entries:")
    verdict = call(ours, mine, lower_is_better=True)
    said = "tied with (the intervals overlap)" if verdict == "overlap" else f"{verdict} than"
    print(f"   {name} is {said} my BC, by 95% IQM intervals of the min distance (lower is better)")
    print(comparison([ours, mine]))


if __name__ == "__main__":
    main()
