"""How fast does each model learn the data's own policy? MaskDP against Goal-MLP at equal steps.

    python benchmarks/action_imitation.py [--steps 1000 3000] [--maskdp-config '{}']

Walker-walk data from a fixed feedback policy a = tanh(K s) (+ N(0, 0.2) noise, 8 episodes).
On held-out windows, each model predicts the first action of a goal query (state 0 and the
state 18 steps later known); the error is measured against the noise-free policy tanh(K s_0).
MaskDP gets it by inpainting (a masked action token must read the state token beside it);
Goal-MLP reads [s_0; g] directly. Prints the mean squared error of each, the policy's variance
(the error of a constant guess) and the ratio MaskDP / Goal-MLP per step budget.
"""
from __future__ import annotations

import argparse
import json
import tempfile

import numpy as np
import torch

from maskdp_zoo import GoalMLP, MaskDP, preset
from maskdp_zoo.data import TrajectoryDataset, collect

WALKER = dict(obs_dim=24, action_dim=6, domain="walker")


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--steps", type=int, nargs="+", default=[1000, 3000])
    p.add_argument("--lr", type=float, default=1e-3)
    p.add_argument("--maskdp-config", default="{}")
    args = p.parse_args()
    torch.set_num_threads(1)
    K = np.random.default_rng(0).normal(size=(6, 24)) / np.sqrt(24) * 2
    tmp = tempfile.mkdtemp()
    collect("maskdp/walker-walk-v0", lambda o: np.tanh(K @ o), 8, 0.2, 0, f"{tmp}/train", progress=False)
    collect("maskdp/walker-walk-v0", lambda o: np.tanh(K @ o), 2, 0.2, 100, f"{tmp}/held", progress=False)
    train = TrajectoryDataset.from_directories(f"{tmp}/train")
    S, A = TrajectoryDataset.from_directories(f"{tmp}/held").sample(256, 19, np.random.default_rng(5))
    target = np.tanh(S[:, 0] @ K.T)
    known = np.zeros((256, 19), bool)
    known[:, [0, 18]] = True
    rows = []
    for steps in args.steps:
        torch.manual_seed(0)
        m = MaskDP(preset("maskdp", "tiny", **WALKER, **{"width": 64, "context": 24, "heads": 4,
                                                        **json.loads(args.maskdp_config)}))
        m.fit(train, steps=steps, batch_size=32, lr=args.lr, seed=0, progress=False)
        _, acts = m.inpaint(S, np.zeros_like(A), known, np.zeros_like(known))
        torch.manual_seed(0)
        g = GoalMLP(preset("goal-mlp", "tiny", **WALKER, width=256, context=24))
        g.fit(train, steps=steps, batch_size=32, lr=args.lr, seed=0, progress=False)
        with torch.no_grad():
            ga = g.model(g.normalize(torch.tensor(S[:, 0])), g.normalize(torch.tensor(S[:, 18]))).numpy()
        mse_m, mse_g = float(((acts[:, 0] - target) ** 2).mean()), float(((ga - target) ** 2).mean())
        rows.append({"steps": steps, "maskdp_mse": round(mse_m, 4), "goal_mlp_mse": round(mse_g, 4),
                     "policy_variance": round(float(target.var(0).mean()), 4),
                     "ratio_maskdp_over_goal_mlp": round(mse_m / mse_g, 2)})
    print(json.dumps({"lr": args.lr, "batch_size": 32, "maskdp_config": json.loads(args.maskdp_config),
                      "rows": rows}, indent=2))


if __name__ == "__main__":
    main()
