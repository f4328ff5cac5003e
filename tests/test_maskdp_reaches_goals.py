"""A small MaskDP, trained here on collected walker data, reaches goals measurably better than
a random policy, and closed loop is no worse than open loop.

The data comes from a fixed state-feedback policy a = tanh(K s) with N(0, 0.2) action noise
(a stand-in for an expert that needs no training); goals come from held-out episodes of the
same policy. Seeds are fixed, so the numbers are the same on every run;
`python benchmarks/small_goal_reaching.py` prints them, beside the baselines'.
"""
from __future__ import annotations

import numpy as np
import pytest
import torch

from envs.suite import generate_goal_suite
from maskdp_zoo import MaskDP, preset
from maskdp_zoo.data import TrajectoryDataset, collect, read_episodes
from maskdp_zoo.evaluation import RandomPolicy, run_suite, score

K = np.random.default_rng(0).normal(size=(6, 24)) / np.sqrt(24) * 2


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    d = tmp_path_factory.mktemp("feedback")
    policy = lambda obs: np.tanh(K @ obs)  # noqa: E731
    collect("maskdp/walker-walk-v0", policy, 8, 0.2, 0, d / "train", progress=False)
    collect("maskdp/walker-walk-v0", policy, 2, 0.2, 100, d / "held", progress=False)
    suite = generate_goal_suite(read_episodes(d / "held"), "walker", "walk", seed=0, n=24).save(d / "goal.npz")
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        torch.manual_seed(0)
        model = MaskDP(preset("maskdp", "tiny", obs_dim=24, action_dim=6, domain="walker", width=64, context=24, heads=4))
        model.fit(TrajectoryDataset.from_directories(d / "train"), steps=3000, batch_size=32, lr=1e-3, seed=0,
                  progress=False, log_every=500)
    finally:
        torch.set_num_threads(threads)
    return model, suite


def distance(policy, suite):
    return score("goal", run_suite(policy, "walker", "walk", "goal", suite=suite, num_envs=8, progress=False)["entries"])["distance"]


def test_trained_maskdp_beats_random_and_closed_loop_is_no_worse(trained):
    model, suite = trained
    random = distance(RandomPolicy(6, seed=0), suite)
    model.mode = "closed-loop"
    closed = distance(model, suite)
    model.mode = "open-loop"
    opened = distance(model, suite)
    model.mode = "closed-loop"
    assert closed < 0.92 * random, (closed, random)
    assert closed <= 1.02 * opened, (closed, opened)
