"""`fit`, `evaluate` and `episode_returns` run on a fixed number of torch threads (default 1),
whatever the caller set, and put the caller's count back: their numbers do not depend on the
machine's core count."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from maskdp_zoo import MaskDP, preset
from maskdp_zoo.evaluation import evaluate
from maskdp_zoo.evaluation.returns import episode_returns
from maskdp_zoo.threads import default_threads, set_default_threads, torch_threads


@pytest.fixture
def two_threads():
    """The caller runs torch on two threads."""
    with torch_threads(2):
        yield


class Noting(MaskDP):
    """A real MaskDP that notes the thread count each training step runs on."""

    seen: list[int] = []

    def forward(self, batch):
        self.seen.append(torch.get_num_threads())
        return super().forward(batch)


def noting_random(seen, action_dim=6):
    """A random policy over flat or goal observations that notes the thread count it acts on."""
    rng = np.random.default_rng(0)

    def act(obs):
        seen.append(torch.get_num_threads())
        n = len(obs["observation"]) if isinstance(obs, dict) else len(obs)
        return rng.uniform(-1, 1, (n, action_dim)).astype(np.float32)

    return act


class Acting:
    def __init__(self, fn):
        self.act = fn


def test_fit_trains_on_one_thread_by_default_and_restores_the_callers(two_threads, dataset):
    torch.manual_seed(0)
    policy = Noting(preset("maskdp", "tiny", obs_dim=24, action_dim=6, domain="walker"))
    Noting.seen = []
    policy.fit(dataset, steps=3, batch_size=8, progress=False)
    assert Noting.seen == [1, 1, 1] and torch.get_num_threads() == 2
    Noting.seen = []
    policy.fit(dataset, steps=4, batch_size=8, progress=False, threads=2, resume=False)
    assert set(Noting.seen) == {2}


def test_evaluation_runs_on_one_thread_by_default(two_threads):
    seen = []
    episode_returns(Acting(noting_random(seen)), "walker", "walk", episodes=2, seed=0, max_steps=3)
    assert set(seen) == {1} and torch.get_num_threads() == 2
    seen.clear()
    evaluate(noting_random(seen), "walker-walk", "goal", seeds=(0,), limit=2, num_envs=2, progress=False)
    assert set(seen) == {1} and torch.get_num_threads() == 2
    seen.clear()
    episode_returns(Acting(noting_random(seen)), "walker", "walk", episodes=1, seed=0, max_steps=2, threads=2)
    assert set(seen) == {2}


def test_the_default_is_settable_and_bad_counts_are_refused():
    assert default_threads() == 1
    try:
        set_default_threads(2)
        with torch_threads():
            assert torch.get_num_threads() == 2
    finally:
        set_default_threads(1)
    for bad in (0, -1, 1.5, "2", True):
        with pytest.raises(ValueError, match="threads must be a whole number >= 1"):
            with torch_threads(bad):
                pass
    with pytest.raises(ValueError, match="threads must be a whole number"):
        set_default_threads(0)
