"""Goal reaching at a small, equal budget: MaskDP against Goal-MLP, Goal-GPT and random,
on walker-walk data from a fixed state-feedback policy (no expert needed).

    python benchmarks/small_goal_reaching.py [--steps 3000] [--batch-size 32] [--lr 1e-3] [--seed 0]
        [--models MaskDP] [--maskdp-config '{"loss": "masked"}']

The data policy is a = tanh(K s) with N(0, 0.2) action noise (K fixed by the seed); 8
episodes train, 2 held-out episodes give 24 goal-suite entries (budget T + 3). Every model
gets the same steps and batch. It prints mean min-L2 distances (lower is better) and the
ratios of closed-loop MaskDP to random, to open loop and to the best baseline.

At this budget the outcome is not stable enough to be a test. `for s in 0 1 2 3 4; do python
benchmarks/small_goal_reaching.py --models MaskDP --seed $s; done` printed closed / random =
0.952, 1.057, 0.989, 0.822, 1.121 and closed / open = 1.134, 0.923, 1.216, 0.877, 0.983 (seeds
0-4): at 3000 steps on 8 episodes a tiny MaskDP is only sometimes better than a random policy,
so no margin holds across seeds, and the float details of a machine move it as much as a seed.
That MaskDP learns is tested by tests/test_fit.py (the loss falls); how well the zoo reaches
goals is measured by `maskdp-zoo benchmark`.
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time

import numpy as np
import torch

from maskdp_envs.suite import generate_goal_suite
from maskdp_zoo import GoalGPT, GoalMLP, MaskDP, preset
from maskdp_zoo.data import TrajectoryDataset, collect, read_episodes
from maskdp_zoo.evaluation import RandomPolicy, run_suite, score

WALKER = dict(obs_dim=24, action_dim=6, domain="walker")


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--steps", type=int, default=3000)
    p.add_argument("--batch-size", type=int, default=32)
    p.add_argument("--lr", type=float, default=1e-3)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument(
        "--models",
        nargs="+",
        default=["MaskDP", "Goal-MLP", "Goal-GPT"],
        choices=["MaskDP", "Goal-MLP", "Goal-GPT"],
        help="which models to train (default: all three)",
    )
    p.add_argument(
        "--maskdp-config", default="{}", help='JSON of MaskDP config fields to try, e.g. \'{"loss": "masked"}\''
    )
    args = p.parse_args()
    maskdp_fields = {"width": 64, "context": 24, "heads": 4, **json.loads(args.maskdp_config)}
    torch.set_num_threads(1)
    K = np.random.default_rng(args.seed).normal(size=(6, 24)) / np.sqrt(24) * 2
    data_policy = lambda obs: np.tanh(K @ obs)  # noqa: E731
    tmp = tempfile.mkdtemp()
    collect("maskdp/walker-walk-v0", data_policy, 8, 0.2, args.seed, f"{tmp}/train", progress=False)
    collect("maskdp/walker-walk-v0", data_policy, 2, 0.2, args.seed + 100, f"{tmp}/held", progress=False)
    suite = generate_goal_suite(read_episodes(f"{tmp}/held"), "walker", "walk", seed=0, n=24).save(f"{tmp}/goal.npz")
    ds = TrajectoryDataset.from_directories(f"{tmp}/train")

    def dist(policy):
        run = run_suite(policy, "walker", "walk", "goal", suite=suite, num_envs=8, progress=False)
        return round(score("goal", run["entries"])["distance"], 3)

    out = {
        "random": dist(RandomPolicy(6, seed=0)),
        "data policy (noise-free)": dist(lambda o: np.tanh(o["observation"] @ K.T)),
    }
    models = {
        "MaskDP": lambda: MaskDP(preset("maskdp", "tiny", **WALKER, **maskdp_fields)),
        "Goal-MLP": lambda: GoalMLP(preset("goal-mlp", "tiny", **WALKER, width=256, context=24)),
        "Goal-GPT": lambda: GoalGPT(preset("goal-gpt", "tiny", **WALKER, width=64, context=24, heads=4)),
    }
    seconds = {}
    for name, build in models.items():
        if name not in args.models:
            continue
        torch.manual_seed(args.seed)  # each model's init depends only on the seed, as in the test
        model = build()
        t0 = time.time()
        model.fit(ds, steps=args.steps, batch_size=args.batch_size, lr=args.lr, seed=args.seed, progress=False)
        seconds[name] = round(time.time() - t0, 1)
        if name == "MaskDP":
            out["MaskDP (closed)"] = dist(model)
            model.mode = "open-loop"
            out["MaskDP (open)"] = dist(model)
        else:
            out[name] = dist(model)
    ratios = (
        {
            "maskdp_closed_over_random": round(out["MaskDP (closed)"] / out["random"], 3),
            "maskdp_closed_over_open": round(out["MaskDP (closed)"] / out["MaskDP (open)"], 3),
        }
        if "MaskDP" in args.models
        else {}
    )
    baselines = [out[m] for m in ("Goal-MLP", "Goal-GPT") if m in out]
    if ratios and baselines:
        ratios["maskdp_closed_over_best_baseline"] = round(out["MaskDP (closed)"] / min(baselines), 3)
    print(
        json.dumps(
            {
                "distances": out,
                "train_seconds": seconds,
                "steps": args.steps,
                "batch_size": args.batch_size,
                "lr": args.lr,
                "seed": args.seed,
                "maskdp_config": maskdp_fields,
                **ratios,
            },
            indent=2,
        )
    )


if __name__ == "__main__":
    main()
