"""The Jaco arm (dm-control's composer reach_site_features) through the flat-vector env API."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import maskdp_envs  # noqa: F401  (registers the envs)
from maskdp_envs.base import DMControlEnv
from maskdp_envs.jaco import OBS_KEYS, PINCH_SLICE, TARGET_SLICE, load_jaco
from maskdp_envs.relabel import relabel_rewards
from maskdp_envs.tasks import task_spec


def test_observation_and_actions_are_the_composer_tasks_own():
    """Same seed, same actions: our flat observation is the composer observation in OBS_KEYS
    order, and an action in [-1, 1] is the composer's action spec scaled."""
    ours = DMControlEnv("jaco", "reach")
    ref = load_jaco(seed=None)
    obs, _ = ours.reset(seed=4)
    ref.random_state.seed(4)
    ts = ref.reset()
    flat = lambda o: np.concatenate([np.asarray(o[k], np.float64).ravel() for k in OBS_KEYS]).astype(np.float32)  # noqa: E731
    np.testing.assert_array_equal(obs, flat(ts.observation))
    spec = ref.action_spec()
    rng = np.random.default_rng(0)
    for _ in range(10):
        a = rng.uniform(-1, 1, 9)
        obs, reward, *_ = ours.step(a)
        ts = ref.step(a * spec.maximum)
        np.testing.assert_array_equal(obs, flat(ts.observation))
        assert reward == pytest.approx(ts.reward)
    assert obs.shape == (task_spec("jaco", "reach").obs_dim,) == (45,)
    np.testing.assert_array_equal(
        obs[TARGET_SLICE], np.asarray(ts.observation["target_position"]).ravel().astype(np.float32)
    )
    np.testing.assert_array_equal(
        obs[PINCH_SLICE], np.asarray(ts.observation["jaco_arm/jaco_hand/pinch_site_pos"]).ravel().astype(np.float32)
    )


def test_physics_state_carries_the_target_and_restores_bit_exactly():
    env = DMControlEnv("jaco", "reach")
    obs0, info = env.reset(seed=1)
    state = info["physics"]
    assert state.shape == (21,) and np.allclose(state[-3:], obs0[TARGET_SLICE], atol=1e-6)
    actions = np.random.default_rng(1).uniform(-1, 1, (25, 9)).astype(np.float32)
    first = [env.step(a)[0] for a in actions]
    obs, info2 = env.reset(seed=99, options={"physics": state, "domain": "jaco"})  # another target, then ours
    np.testing.assert_array_equal(info2["physics"], state)
    np.testing.assert_array_equal(obs, obs0)
    np.testing.assert_array_equal(np.stack(first), np.stack([env.step(a)[0] for a in actions]))
    with pytest.raises(ValueError, match=r"shape \(18,\); expected \(21,\).*qpos, qvel, target position"):
        env.reset(options={"physics": state[:18]})
    with pytest.raises(ValueError, match="recorded in the 'walker' domain"):
        env.reset(options={"physics": state, "domain": "walker"})


def test_a_mid_episode_state_restores_all_but_the_joint_torques():
    """The last controls and the solver's warm start are not part of a state: a mid-episode
    restore gives back positions, velocities and target, and every observation dim but the
    joint torques, which read as under zero controls."""
    env = DMControlEnv("jaco", "reach")
    env.reset(seed=1)
    rng = np.random.default_rng(1)
    for _ in range(20):
        obs, _, _, _, info = env.step(rng.uniform(-1, 1, 9).astype(np.float32))
    other = DMControlEnv("jaco", "reach")
    restored, info2 = other.reset(options={"physics": info["physics"], "domain": "jaco"})
    np.testing.assert_array_equal(info2["physics"], info["physics"])
    torque = np.zeros(45, bool)
    torque[15:21] = True
    np.testing.assert_array_equal(restored[~torque], obs[~torque])
    assert not np.array_equal(restored[torque], obs[torque])
    again, _ = other.reset(options={"physics": info["physics"], "domain": "jaco"})
    np.testing.assert_array_equal(again, restored)  # the same state, the same observation


def test_episodes_last_250_steps_and_rewards_relabel_from_states():
    env = gym.make("maskdp/jaco-reach-v0")
    obs, info = env.reset(seed=2)
    states, rewards = [info["physics"]], [0.0]
    rng = np.random.default_rng(2)
    for t in range(250):
        obs, r, terminated, truncated, info = env.step(rng.uniform(-1, 1, 9).astype(np.float32))
        states.append(info["physics"])
        rewards.append(r)
        assert not terminated and truncated == (t == 249)
    with pytest.raises(RuntimeError, match="250-step limit"):
        env.step(np.zeros(9, np.float32))
    relabelled = relabel_rewards("jaco", "reach", np.stack(states))
    np.testing.assert_allclose(relabelled[:, 0], np.asarray(rewards, np.float32), atol=1e-6)


def test_goal_envs_report_the_pinch_site_distance(suite_paths):
    env = gym.make("maskdp/jaco-reach-goal-v0", suite=suite_paths[("jaco", "reach", "goal")])
    obs, info = env.reset(options={"index": 0})
    goal = obs["desired_goal"]
    assert info["min_pinch_distance"] == np.inf
    seen = []
    for _ in range(5):
        obs, _, _, _, info = env.step(np.zeros(9, np.float32))
        d = float(np.linalg.norm(obs["observation"][PINCH_SLICE].astype(np.float64) - goal[PINCH_SLICE]))
        assert info["pinch_distance"] == pytest.approx(d)
        seen.append(d)
    assert info["min_pinch_distance"] == pytest.approx(min(seen))
    multi = gym.make("maskdp/jaco-reach-multigoal-v0", suite=suite_paths[("jaco", "reach", "multigoal")])
    obs, info = multi.reset(options={"index": 0})
    obs, _, _, _, info = multi.step(np.zeros(9, np.float32))
    assert info["min_pinch_distances"].shape == (5,) and np.isfinite(info["min_pinch_distances"][0])
    assert (
        "pinch_distance"
        not in gym.make("maskdp/walker-walk-goal-v0", suite=suite_paths[("walker", "walk", "goal")]).reset(
            options={"index": 0}
        )[1]
    )


def test_renders_a_frame():
    env = gym.make("maskdp/jaco-reach-v0", render_mode="rgb_array", render_width=64, render_height=48)
    env.reset(seed=0)
    frame = env.render()
    assert frame.shape == (48, 64, 3) and frame.dtype == np.uint8 and frame.std() > 0


def test_video_of_a_jaco_goal_rollout(suite_paths, tmp_path):
    from maskdp_zoo.cli import main

    out = tmp_path / "jaco.gif"
    args = ["video", "--model", "random", "--task", "jaco-reach", "--kind", "goal", "--width", "64", "--height", "48"]
    assert main([*args, "--suite", str(suite_paths[("jaco", "reach", "goal")]), "--out", str(out)]) == 0
    assert out.stat().st_size > 1000


def test_the_harness_scores_the_pinch_site_too(suite_paths):
    from maskdp_zoo.evaluation.harness import RandomPolicy, run_suite, score

    for kind in ("goal", "multigoal"):
        suite = suite_paths[("jaco", "reach", kind)]
        out = score(kind, run_suite(RandomPolicy(9), "jaco", "reach", kind, suite=suite, limit=3)["entries"])
        assert 0 < out["pinch_distance"] < out["distance"]
