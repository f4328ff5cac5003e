"""Suites follow the paper's protocol, load strictly, and envs score them as stated."""

from __future__ import annotations

import json
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

from maskdp_envs.suite import (
    generate_goal_suite,
    generate_multigoal_suite,
    generate_prompt_suite,
    load_suite,
    resolve_suite,
)
from maskdp_zoo.data import read_episodes


@pytest.fixture(scope="module")
def eps(walker_episodes):
    return read_episodes(walker_episodes)


def test_goal_suite_follows_protocol(eps):
    s = generate_goal_suite(eps, "walker", "walk", seed=0)
    a = s.arrays
    assert len(s) == 300
    assert a["start_index"].min() >= 0 and a["start_index"].max() < 900
    assert set(np.unique(a["offset"])) <= set(range(15, 20)) and len(np.unique(a["offset"])) == 5
    np.testing.assert_array_equal(a["budget"], a["offset"] + 3)
    assert set(np.unique(a["episode"])) == {0, 1, 2}  # every held-out episode is used
    counts = np.bincount(a["episode"])
    assert counts.max() - counts.min() <= 1
    for i in range(0, 300, 37):
        ep, st, off = eps[a["episode"][i]], a["start_index"][i], a["offset"][i]
        np.testing.assert_array_equal(a["start_obs"][i], ep["observation"][st])
        np.testing.assert_array_equal(a["start_physics"][i], ep["physics"][st])
        np.testing.assert_array_equal(a["goal_obs"][i], ep["observation"][st + off])
    other = generate_goal_suite(eps, "walker", "walk", seed=1)
    assert not np.array_equal(other.arrays["start_index"], a["start_index"])
    again = generate_goal_suite(eps, "walker", "walk", seed=0)
    np.testing.assert_array_equal(again.arrays["goal_obs"], a["goal_obs"])


def test_multigoal_suite_follows_protocol(eps):
    s = generate_multigoal_suite(eps, "walker", "walk", seed=0)
    a = s.arrays
    assert len(s) == 100 and a["goal_obs"].shape == (100, 5, 24)
    np.testing.assert_array_equal(a["offset"][0], [12, 24, 36, 48, 60])
    np.testing.assert_array_equal(a["budget"], a["offset"] + 5)
    i = 17
    ep, st = eps[a["episode"][i]], a["start_index"][i]
    np.testing.assert_array_equal(a["goal_obs"][i], ep["observation"][st + np.array([12, 24, 36, 48, 60])])


def test_prompt_suite_follows_protocol(eps):
    s = generate_prompt_suite(eps, "walker", "walk", seed=0)
    a = s.arrays
    assert a["start_index"].min() >= 100 and a["start_index"].max() < 850
    assert s.horizons == (20, 40, 60) and a["prompt_obs"].shape[1:] == (5, 24)
    i = 3
    ep, st = eps[a["episode"][i]], a["start_index"][i]
    np.testing.assert_array_equal(a["prompt_obs"][i], ep["observation"][st - 5 : st])
    np.testing.assert_array_equal(a["prompt_action"][i], ep["action"][st - 4 : st + 1])  # action taken in each state
    assert a["reference_return"][i, 1] == pytest.approx(ep["reward"][st + 1 : st + 41].sum(), rel=1e-6)


def test_suite_round_trip_and_errors(eps, tmp_path):
    s = generate_goal_suite(eps, "walker", "walk", seed=0, n=10)
    p = s.save(tmp_path / "g.npz")
    back = load_suite(p)
    for k in s.arrays:
        np.testing.assert_array_equal(back.arrays[k], s.arrays[k])
    with pytest.raises(ValueError, match="goal suite for walker-walk; expected a goal suite for walker-run"):
        resolve_suite(p, "walker", "run", "goal")
    with pytest.raises(ValueError, match="expected a prompt suite"):
        gym.make("maskdp/walker-walk-prompt-v0", suite=p)
    with pytest.raises(ValueError, match="neither a file nor a bundled suite"):
        resolve_suite("no-such-suite", "walker", "walk", "goal")
    raw = p.read_bytes()
    (tmp_path / "cut.npz").write_bytes(raw[: len(raw) // 2])
    with pytest.raises(ValueError, match="truncated or corrupt"):
        load_suite(tmp_path / "cut.npz")
    # a suite whose arrays have another domain's sizes
    bad = generate_goal_suite(eps, "walker", "walk", seed=0, n=4)
    bad.domain, bad.task = "cheetah", "run"
    with pytest.raises(ValueError, match="another task"):
        bad.validate()


def test_goal_env_scored_by_hand_equals_info(suite_paths):
    env = gym.make("maskdp/walker-walk-goal-v0", suite=suite_paths[("walker", "walk", "goal")])
    obs, info = env.reset(options={"index": 2})
    goal, budget = obs["desired_goal"], info["budget"]
    assert obs["time_left"][0] == budget
    rng = np.random.default_rng(0)
    dists, steps, done = [], 0, False
    while not done:
        obs, reward, terminated, truncated, info = env.step(rng.uniform(-1, 1, 6).astype(np.float32))
        d = float(np.linalg.norm(obs["observation"].astype(np.float64) - goal.astype(np.float64)))
        dists.append(d)
        steps += 1
        assert reward == pytest.approx(-d) and info["distance"] == pytest.approx(d)
        done = terminated or truncated
    assert steps == budget and obs["time_left"][0] == 0 and not terminated
    assert info["min_distance"] == pytest.approx(min(dists))
    batch = env.unwrapped.compute_reward(np.stack([obs["achieved_goal"]] * 4), np.stack([goal] * 4), {})
    assert batch.shape == (4,) and batch[0] == pytest.approx(-dists[-1])


def test_multigoal_env_scored_by_hand_equals_info(suite_paths):
    env = gym.make("maskdp/walker-walk-multigoal-v0", suite=suite_paths[("walker", "walk", "multigoal")])
    obs, info = env.reset(options={"index": 1})
    goals, deadlines = obs["goals"].astype(np.float64), info["budgets"]
    np.testing.assert_array_equal(deadlines, [17, 29, 41, 53, 65])
    rng = np.random.default_rng(1)
    states, done = [], False
    while not done:
        expected_goal = int(np.searchsorted(deadlines, len(states) + 1))
        np.testing.assert_array_equal(obs["desired_goal"], goals[expected_goal].astype(np.float32))
        obs, r, term, trunc, info = env.step(rng.uniform(-1, 1, 6).astype(np.float32))
        states.append(obs["observation"].astype(np.float64))
        done = term or trunc
    states = np.stack(states)
    bounds = np.concatenate([[0], deadlines])
    by_hand = [np.linalg.norm(states[bounds[k] : bounds[k + 1]] - goals[k], axis=1).min() for k in range(5)]
    np.testing.assert_allclose(info["min_distances"], by_hand, rtol=1e-9)
    assert info["mean_min_distance"] == pytest.approx(np.mean(by_hand))
    assert len(states) == 65


def test_prompt_env_reward_and_reference(suite_paths):
    env = gym.make("maskdp/walker-walk-prompt-v0", suite=suite_paths[("walker", "walk", "prompt")], horizon=20)
    obs, info = env.reset(options={"index": 0})
    assert obs["prompt_observations"].shape == (5, 24) and "reference_return" in info
    total, done = 0.0, False
    while not done:
        obs, r, term, trunc, info = env.step(np.zeros(6, np.float32))
        total += r
        done = term or trunc
    assert info["step"] == 20 and info["return"] == pytest.approx(total)
    assert (
        "reference_return"
        not in gym.make(
            "maskdp/walker-walk-prompt-v0", horizon=33, suite=suite_paths[("walker", "walk", "prompt")]
        ).reset(seed=0)[1]
    )


def test_reset_seed_picks_entry_deterministically(suite_paths):
    env = gym.make("maskdp/cheetah-run-goal-v0", suite=suite_paths[("cheetah", "run", "goal")])
    picks = [env.reset(seed=s)[1]["index"] for s in (0, 0, 1, 2, 3)]
    assert picks[0] == picks[1]
    o1, _ = env.reset(seed=4)
    o2, _ = env.reset(seed=4)
    for k in o1:
        np.testing.assert_array_equal(o1[k], o2[k])


def test_goal_env_start_observation_is_the_simulators(suite_paths):
    """The policy sees the simulator's own observation after restoring the stored state:
    on walker that is the recorded one; on quadruped the force/acceleration sensors depend on
    the control, which is not part of the state, so only history-independence holds."""
    path = suite_paths[("walker", "walk", "goal")]
    env = gym.make("maskdp/walker-walk-goal-v0", suite=path)
    obs, _ = env.reset(options={"index": 0})
    np.testing.assert_array_equal(obs["observation"], load_suite(path).arrays["start_obs"][0])
    env = gym.make("maskdp/quadruped-walk-goal-v0", suite=suite_paths[("quadruped", "walk", "goal")])
    first, _ = env.reset(options={"index": 0})
    for _ in range(5):
        env.step(env.action_space.sample())
    env.reset(options={"index": 3})
    env.step(env.action_space.sample())
    again, _ = env.reset(options={"index": 0})
    np.testing.assert_array_equal(first["observation"], again["observation"])


@pytest.mark.parametrize(
    "options,match",
    [
        ({"index": 10_000}, "out of range"),
        ({"index": "3"}, "must be an int"),
        ({"bogus": 1}, "unknown reset option"),
        ({"index": 0, "physics": np.zeros(18)}, "not both"),
        ({"physics": np.zeros(18)}, "lack"),
        ({"physics": np.zeros(5), "goal": np.zeros(24), "budget": 10}, r"shape \(5,\); expected \(18,\)"),
        ({"physics": np.zeros(18), "goal": np.zeros(17), "budget": 10}, r"goal has shape \(17,\)"),
        ({"physics": np.zeros(18), "goal": np.full(24, np.nan), "budget": 10}, "NaN"),
        ({"physics": np.zeros(18), "goal": np.zeros(24), "budget": 0}, r"in \[1, 1000\]"),
        (
            {"physics": np.zeros(18), "goal": np.zeros(24), "budget": 1001},
            r"in \[1, 1000\] \(walker-walk's step limit\)",
        ),
        ("index", "must be a dict"),
    ],
)
def test_bad_reset_options_get_clear_errors(suite_paths, options, match):
    env = gym.make("maskdp/walker-walk-goal-v0", suite=suite_paths[("walker", "walk", "goal")]).unwrapped
    with pytest.raises(ValueError, match=match):
        env.reset(options=options)


def test_bad_make_arguments_get_clear_errors(suite_paths):
    suite = suite_paths[("walker", "walk", "goal")]
    for order in ([0.7, 1.9], "57", []):
        with pytest.raises(ValueError, match="order must be a non-empty list of int entries"):
            gym.make("maskdp/walker-walk-goal-v0", suite=suite, order=order)
    with pytest.raises(TypeError, match=r"GoalReachingEnv got unknown keyword argument\(s\) \['horizon'\]"):
        gym.make("maskdp/walker-walk-goal-v0", suite=suite, horizon=5)


def test_explicit_goal_options_work(suite_paths, episodes_dir):
    eps = read_episodes(episodes_dir[("walker", "walk")])
    env = gym.make("maskdp/walker-walk-goal-v0", suite=suite_paths[("walker", "walk", "goal")])
    obs, info = env.reset(options={"physics": eps[0]["physics"][10], "goal": eps[0]["observation"][20], "budget": 13})
    assert info["index"] is None and info["budget"] == 13
    np.testing.assert_array_equal(obs["desired_goal"], eps[0]["observation"][20])


def test_bad_task_and_physics_inputs():
    from maskdp_envs.base import DMControlEnv

    with pytest.raises(ValueError, match="unknown domain 'dog'"):
        DMControlEnv("dog", "walk")
    with pytest.raises(ValueError, match="unknown task 'fly' for domain 'walker'"):
        DMControlEnv("walker", "fly")
    env = DMControlEnv("walker", "walk")
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"physics state has shape \(57,\); expected \(18,\)"):
        env.reset(options={"physics": np.zeros(57)})
    with pytest.raises(ValueError, match=r"action has shape \(12,\); expected \(6,\)"):
        env.step(np.zeros(12))
    with pytest.raises(ValueError, match="NaN"):
        env.step(np.full(6, np.nan))


def _edited(suite, **arrays):
    from maskdp_envs.suite import Suite

    return Suite(suite.kind, suite.domain, suite.task, {**suite.arrays, **arrays}, dict(suite.meta))


def test_suite_values_an_env_cannot_play_out_are_refused_at_load(eps, tmp_path):
    from maskdp_envs.suite import Suite

    goal = generate_goal_suite(eps, "walker", "walk", seed=0, n=4)
    multi = generate_multigoal_suite(eps, "walker", "walk", seed=0, n=4)
    prompt = generate_prompt_suite(eps, "walker", "walk", seed=0, n=4)
    b = goal.arrays["budget"]
    cases = [
        (_edited(goal, budget=np.where(np.arange(4) == 2, 0, b)), r"step counts in \[1, 1000\].*entry 2 has 0"),
        (_edited(goal, budget=b + 1000), r"entry 0 has 10\d\d"),
        (_edited(goal, budget=b + 0.7), "dtype float64"),
        (_edited(goal, budget=b.astype(str)), "'budget' has dtype <U"),
        (
            _edited(multi, budget=multi.arrays["budget"][:, [1, 1, 0, 3, 4]]),
            "strictly increasing deadlines per entry; entry 0",
        ),
        (
            _edited(multi, **{k: multi.arrays[k][:, :0] for k in ("goal_obs", "goal_physics", "offset", "budget")}),
            "no goals",
        ),
        (_edited(prompt, prompt_action=prompt.arrays["prompt_action"] * 5), r"must lie in \[-1, 1\]"),
        (_edited(prompt, reference_return=prompt.arrays["reference_return"][:, :2]), "one per column"),
        (Suite("goal", "walker", "walk", {k: v[:0] for k, v in goal.arrays.items()}), "has no entries"),
    ]
    for suite, message in cases:
        with pytest.raises(ValueError, match=message):
            suite.validate()
    path = Path(tmp_path) / "bad.npz"
    np.savez(path, meta=np.array(json.dumps({**goal.meta, "kind": "goal", "domain": "walker", "task": "walk",
             "format_version": 1})), **cases[0][0].arrays)  # fmt: skip
    with pytest.raises(ValueError, match=r"bad.npz: suite array 'budget' must hold integer step counts"):
        gym.make("maskdp/walker-walk-goal-v0", suite=path)
    with pytest.raises(ValueError, match="suite object: .*dimension 1 should be 24"):  # a Suite object is checked too
        gym.make("maskdp/walker-walk-goal-v0", suite=_edited(goal, goal_obs=goal.arrays["goal_obs"][:, :3]))


def test_a_multigoal_suite_whose_arrays_disagree_on_the_goals_is_refused_and_numpy_horizons_are_taken(eps, tmp_path):
    multi = generate_multigoal_suite(eps, "walker", "walk", seed=0, n=4)
    cut = _edited(multi, budget=multi.arrays["budget"][:, :3], offset=multi.arrays["offset"][:, :3])
    with pytest.raises(ValueError, match=r"'goal_obs' and 'offset' disagree on the number of goals \(K\): 5 against 3"):
        cut.validate()
    prompt = generate_prompt_suite(eps, "walker", "walk", seed=0, n=4)
    prompt.meta["horizons"] = np.array([20, 40, 60])
    prompt.validate()
    assert load_suite(prompt.save(tmp_path / "p.npz")).horizons == (20, 40, 60)
