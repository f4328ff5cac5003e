"""The bundled suites: valid, loaded by name by default, and rebuilt from the committed experts.

Each bundled suite's entries are checked against the held-out episode they came from, which
is rebuilt here from the committed expert (episodes rebuild one at a time, byte for byte)."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

from maskdp_envs.suite import BUNDLED_DIR, bundled_suites, load_suite
from maskdp_zoo.data import collect, read_episode
from maskdp_zoo.data.recipes import ACTION_NOISE, SEEDS, expert_dir
from maskdp_zoo.data.reference import expert_reference_returns
from maskdp_zoo.experts.actor import ExpertActor
from maskdp_zoo.threads import torch_threads

BUNDLED = bundled_suites()
TASKS = sorted({n.rsplit("-", 2)[0] for n in BUNDLED})
pytestmark = pytest.mark.skipif(not BUNDLED, reason="no bundled suites yet")


@pytest.mark.parametrize("name", BUNDLED)
def test_bundled_suite_is_valid(name):
    suite = load_suite(BUNDLED_DIR / f"{name}.npz")
    kind = name.rsplit("-", 2)[1]
    assert suite.kind == kind and f"{suite.domain}-{suite.task}" == name.rsplit("-", 2)[0]
    assert len(suite) == {"goal": 300, "multigoal": 100, "prompt": 100}[kind]
    assert suite.meta["source"]["dataset"] == "heldout"


@pytest.mark.parametrize("task", TASKS)
def test_envs_load_bundled_suites_by_default_and_goals_come_from_the_experts_episodes(task, tmp_path):
    domain, name = task.split("-", 1)
    env = gym.make(f"maskdp/{task}-goal-v0")  # no suite argument: the bundled seed-0 suite
    suite = env.unwrapped.suite
    assert suite.meta["seed"] == 0
    i = 7
    e, start, off = int(suite.arrays["episode"][i]), int(suite.arrays["start_index"][i]), int(suite.arrays["offset"][i])
    with torch_threads(1):
        (path,) = collect(
            gym.make(f"maskdp/{task}-v0"),
            ExpertActor.from_dir(expert_dir(domain, name)),
            1,
            ACTION_NOISE,
            SEEDS["heldout"],
            tmp_path,
            start_index=e,
            progress=False,
        )
    ep = read_episode(path)
    np.testing.assert_array_equal(suite.arrays["start_physics"][i], ep["physics"][start])
    np.testing.assert_array_equal(suite.arrays["goal_obs"][i], ep["observation"][start + off])
    obs, info = env.reset(options={"index": i})
    assert info["budget"] == off + 3


@pytest.mark.parametrize("task", TASKS)
def test_prompt_reference_is_the_experts_own_return(task):
    domain, name = task.split("-", 1)
    suite = load_suite(BUNDLED_DIR / f"{task}-prompt-s0.npz")
    one = type(suite)(suite.kind, suite.domain, suite.task, {k: v[:1] for k, v in suite.arrays.items()}, suite.meta)
    ref = expert_reference_returns(one, ExpertActor.from_dir(expert_dir(domain, name)))
    np.testing.assert_allclose(ref[0], suite.arrays["reference_return"][0], rtol=1e-6)
    assert suite.horizons == (20, 40, 60)
