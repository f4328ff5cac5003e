"""How fast does each model learn the data's own policy? MaskDP against Goal-MLP at equal steps.

    python benchmarks/action_imitation.py [--data feedback|expert] [--steps 1000 3000]
        [--maskdp-config '{}'] [--lr 1e-3] [--batch-size 32] [--seed 0]
    python benchmarks/action_imitation.py --pretrained maskdp-walker   # score a bundled model

Data:
- ``feedback`` (default, no expert needed): walker-walk episodes of a fixed feedback policy
  a = tanh(K s) with N(0, 0.2) action noise, 8 train and 2 held-out episodes;
- ``expert``: the near-expert datasets of walker stand and walk (our committed TD3 experts,
  N(0, 0.2) noise), held-out windows from their held-out datasets; both are rebuilt into the
  dataset cache if missing.

On 256 held-out windows of 19 steps each model predicts the first action, and its error is
measured against the noise-free data policy at state 0 (tanh(K s_0), or the expert's own
action). Two queries:
- ``goal``: state 0 and the state 18 steps later known (what goal reaching asks). MaskDP
  inpaints it; Goal-MLP reads [s_0; s_18].
- ``all_states`` (MaskDP only): every state of the window known, no action. The action at
  step 0 then follows from s_0 alone (the policy) or from s_0 and s_1 (inverse dynamics), so
  a large error here means the action tokens do not read the state tokens beside them.

MaskDP is the zoo preset (2 encoder + 1 decoder layers) at width 64; Goal-MLP is 2 layers of
256. Each step budget continues the same run (fit resumes), so one call prints a learning curve.
Prints mean squared errors, the policy's variance (the error of a constant guess) and the
ratio MaskDP / Goal-MLP on the goal query.
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
import warnings

import numpy as np
import torch

from maskdp_zoo import GoalMLP, MaskDP, preset
from maskdp_zoo.data import TrajectoryDataset, collect
from maskdp_zoo.data.recipes import build_dataset, dataset_dir, expert_dir
from maskdp_zoo.experts.actor import ExpertActor

WALKER = dict(obs_dim=24, action_dim=6, domain="walker")
WINDOW, GOAL_STEP, N = 19, 18, 256


def feedback_data(tmp: str):
    K = np.random.default_rng(0).normal(size=(6, 24)) / np.sqrt(24) * 2
    policy = lambda o: np.tanh(K @ o)  # noqa: E731
    collect("maskdp/walker-walk-v0", policy, 8, 0.2, 0, f"{tmp}/train", progress=False)
    collect("maskdp/walker-walk-v0", policy, 2, 0.2, 100, f"{tmp}/held", progress=False)
    S, A = TrajectoryDataset.from_directories(f"{tmp}/held").sample(N, WINDOW, np.random.default_rng(5))
    return TrajectoryDataset.from_directories(f"{tmp}/train"), [("walk", S, A, np.tanh(S[:, 0] @ K.T))]


def expert_data():
    train_dirs, evals = [], []
    for task in ("stand", "walk"):
        for kind in ("near-expert", "heldout"):
            if not (dataset_dir("walker", task, kind) / "metadata.json").exists():
                build_dataset("walker", task, kind, progress=False)
        train_dirs.append(dataset_dir("walker", task, "near-expert"))
        held = TrajectoryDataset.from_directories([dataset_dir("walker", task, "heldout")])
        S, A = held.sample(N, WINDOW, np.random.default_rng(5))
        evals.append((task, S, A, ExpertActor.from_dir(expert_dir("walker", task)).act(S[:, 0])))
    return TrajectoryDataset.from_directories(train_dirs), evals


def maskdp_first_action(model: MaskDP, S, A, known_steps, pad_to: int | None = None) -> np.ndarray:
    """The inpainted action at step 0 with `known_steps` of the window known. `pad_to` lays
    the query over that many steps (the later ones masked), as `query_window="context"` does."""
    if pad_to is not None and pad_to > S.shape[1]:
        extra = pad_to - S.shape[1]
        S = np.concatenate([S, np.zeros((len(S), extra, S.shape[2]), S.dtype)], 1)
        A = np.concatenate([A, np.zeros((len(A), extra, A.shape[2]), A.dtype)], 1)
    known = np.zeros(S.shape[:2], bool)
    known[:, known_steps] = True
    _, actions = model.inpaint(S, np.zeros_like(A), known, np.zeros_like(known))
    return actions[:, 0]


def pretrained_report(name: str) -> dict:
    """A bundled MaskDP on the expert windows, with the query as long as the window (19 steps)
    and padded to the model's context."""
    model = MaskDP.from_pretrained(name)
    _, evals = expert_data()
    out = {}
    for task, S, A, target in evals:
        row = {}
        for layout, pad in (("window", None), ("context", model.config.context)):
            row[f"goal_{layout}"] = mse(maskdp_first_action(model, S, A, [0, GOAL_STEP], pad), target)
            row[f"all_states_{layout}"] = mse(maskdp_first_action(model, S, A, list(range(WINDOW)), pad), target)
        out[task] = row
    return out


def mse(a, b) -> float:
    return round(float(((a - b) ** 2).mean()), 4)


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--data", choices=("feedback", "expert"), default="feedback")
    p.add_argument("--steps", type=int, nargs="+", default=[1000, 3000])
    p.add_argument("--lr", type=float, default=1e-3)
    p.add_argument("--batch-size", type=int, default=32)
    p.add_argument("--maskdp-config", default="{}", help="JSON of MaskDP config fields, e.g. '{\"width\": 128}'")
    p.add_argument(
        "--seed", type=int, default=0, help="initialisation and training seed (the evaluation windows stay fixed)"
    )
    p.add_argument(
        "--pretrained",
        default=None,
        metavar="NAME",
        help="instead of training, score a bundled walker MaskDP (e.g. maskdp-walker) on the expert "
        "windows, with 19-step queries and with queries padded to its context",
    )
    args = p.parse_args()
    torch.set_num_threads(1)
    if args.pretrained:
        print(json.dumps({"pretrained": args.pretrained, "rows": pretrained_report(args.pretrained)}, indent=2))
        return
    tmp = tempfile.mkdtemp()
    train, evals = feedback_data(tmp) if args.data == "feedback" else expert_data()
    maskdp_fields = {
        "width": 64,
        "context": 24 if args.data == "feedback" else 32,
        "heads": 4,
        **json.loads(args.maskdp_config),
    }
    torch.manual_seed(args.seed)
    maskdp = MaskDP(preset("maskdp", "zoo", **WALKER, **maskdp_fields))
    torch.manual_seed(args.seed)
    goal_mlp = GoalMLP(preset("goal-mlp", "tiny", **WALKER, width=256, context=maskdp_fields["context"]))
    rows, seconds = [], {"MaskDP": 0.0, "Goal-MLP": 0.0}
    for steps in sorted(args.steps):
        for name, model in (("MaskDP", maskdp), ("Goal-MLP", goal_mlp)):
            t0 = time.perf_counter()
            with warnings.catch_warnings():  # a longer budget resumes the same run: "changed arguments"
                warnings.simplefilter("ignore")
                model.fit(
                    train,
                    steps=steps,
                    batch_size=args.batch_size,
                    lr=args.lr,
                    seed=args.seed,
                    progress=False,
                    run_dir=f"{tmp}/runs/{name}",
                    checkpoint_every=10**9,
                )
            seconds[name] += time.perf_counter() - t0
        row = {"steps": steps}
        for task, S, A, target in evals:
            with torch.no_grad():
                g = goal_mlp.model(
                    goal_mlp.normalize(torch.tensor(S[:, 0])), goal_mlp.normalize(torch.tensor(S[:, GOAL_STEP]))
                ).numpy()
            m_goal = mse(maskdp_first_action(maskdp, S, A, [0, GOAL_STEP]), target)
            row[task] = {
                "maskdp_goal": m_goal,
                "goal_mlp_goal": mse(g, target),
                "maskdp_all_states": mse(maskdp_first_action(maskdp, S, A, list(range(WINDOW))), target),
                "policy_variance": round(float(target.var(0).mean()), 4),
                "ratio_maskdp_over_goal_mlp": round(m_goal / max(mse(g, target), 1e-8), 2),
            }
        rows.append(row)
    print(
        json.dumps(
            {
                "data": args.data,
                "lr": args.lr,
                "batch_size": args.batch_size,
                "seed": args.seed,
                "maskdp_config": maskdp_fields,
                "train_seconds": {k: round(v, 1) for k, v in seconds.items()},
                "rows": rows,
            },
            indent=2,
        )
    )


if __name__ == "__main__":
    main()
