"""The bundled offline-RL actors load by name, act in their task env, and carry cards that
state their data, budget and measured return."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import maskdp_zoo
from maskdp_zoo import OfflineTD3
from maskdp_zoo.hub import bundled_dir

BUNDLED = sorted(p.name for p in bundled_dir().glob("*-td3-walker-*") if (p / "config.json").exists())


def test_every_method_and_walker_task_has_a_bundled_actor():
    want = {f"{m}-td3-walker-{t}" for m in ("maskdp", "gpt", "scratch") for t in ("stand", "walk", "run")}
    assert want <= set(BUNDLED)


@pytest.mark.parametrize("name", BUNDLED)
def test_a_bundled_offline_actor_loads_acts_and_states_its_return(name):
    method, _, task = name.partition("-td3-walker-")
    policy = maskdp_zoo.from_pretrained(name)
    assert isinstance(policy, OfflineTD3) and policy.config.task == task
    assert policy.config.init == method and policy.config.objective == "td3"
    assert policy.config.attention == "causal"  # saved before the field existed, or with it: the paper's switch
    card = (bundled_dir() / name / "README.md").read_text()
    assert "exploratory dataset" in card and "gradient steps at batch 64" in card and "Stored in fp" in card
    env = gym.make(f"maskdp/walker-{task}-v0")
    obs, _ = env.reset(seed=0)
    policy.reset()
    for t in range(5):
        action, _ = policy.predict(obs, None, episode_start=np.array([t == 0]))
        assert action.shape == (6,) and np.all(np.abs(action) <= 1)
        obs, *_ = env.step(action)


@pytest.mark.parametrize("name", BUNDLED)
def test_a_bundled_offline_actor_returns_what_its_card_states(name):
    """The card's return, re-measured on the card's own episodes: the same to the last digit."""
    import re

    from maskdp_zoo.evaluation.returns import episode_returns

    card = (bundled_dir() / name / "README.md").read_text()
    found = re.search(r"over (\d+) episodes \(reset seeds (\d+)\+j\):\s*\*\*([\d.]+) ± ([\d.]+)\*\*", card)
    assert found, f"{name}'s card states no measured return"
    episodes, seed = int(found.group(1)), int(found.group(2))
    policy = maskdp_zoo.from_pretrained(name)
    returns = episode_returns(policy, "walker", policy.config.task, episodes, seed)
    assert f"{returns.mean():.1f} ± {returns.std():.1f}" == f"{found.group(3)} ± {found.group(4)}"
