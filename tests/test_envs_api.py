"""Every env id passes Gymnasium's checker; task envs match dm-control exactly."""

from __future__ import annotations

import logging

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from maskdp_envs import env_ids
from maskdp_envs.base import DMControlEnv
from maskdp_envs.tasks import all_tasks, load_dm_env, task_spec

TASK_IDS = [f"maskdp/{d}-{t}-v0" for d, t in all_tasks()]


def test_registry_has_all_32_ids():
    ids = env_ids()
    assert len(ids) == 32 and all(i in gym.registry for i in ids)


@pytest.mark.parametrize("env_id", TASK_IDS)
def test_task_env_passes_check_env(env_id):
    env = gym.make(env_id)
    check_env(env.unwrapped, skip_render_check=True)
    assert env.observation_space.dtype == np.float32
    assert np.all(env.action_space.low == -1) and np.all(env.action_space.high == 1)


@pytest.mark.parametrize("kind", ["goal", "multigoal", "prompt"])
@pytest.mark.parametrize("domain,task", all_tasks())
def test_suite_env_passes_check_env(domain, task, kind, suite_paths):
    env = gym.make(f"maskdp/{domain}-{task}-{kind}-v0", suite=suite_paths[(domain, task, kind)])
    check_env(env.unwrapped, skip_render_check=True)


def test_making_a_cheetah_env_logs_no_settotalmass_warning(caplog):
    """dm-control's cheetah model uses MuJoCo's deprecated settotalmass; absl would log it
    on every env made."""
    with caplog.at_level(logging.WARNING):
        gym.make("maskdp/cheetah-run-v0").reset(seed=0)
    assert not [r for r in caplog.records if "settotalmass" in r.getMessage()]


@pytest.mark.parametrize("kind", ["", "goal", "multigoal", "prompt"])
def test_stepping_before_the_first_reset_says_to_reset(kind, suite_paths):
    name = f"maskdp/walker-walk-{kind}-v0" if kind else "maskdp/walker-walk-v0"
    env = gym.make(name, **({"suite": suite_paths[("walker", "walk", kind)]} if kind else {})).unwrapped
    with pytest.raises(RuntimeError, match="before reset"):
        env.step(np.zeros(6, np.float32))
    env.reset(seed=0)
    env.step(np.zeros(6, np.float32))


@pytest.mark.parametrize("domain,task", [t for t in all_tasks() if t[0] != "jaco"])  # jaco: tests/test_jaco.py
def test_observation_is_dm_control_flat_observation_order(domain, task):
    """Spec order, as `flat_observation=True` gives, not gymnasium's sorted-Dict order."""
    ours = DMControlEnv(domain, task)
    obs, _ = ours.reset(seed=3)
    ref = load_dm_env(domain, task, seed=3, environment_kwargs={"flat_observation": True})
    ts = ref.reset()
    np.testing.assert_array_equal(obs, ts.observation["observations"].astype(np.float32))
    rng = np.random.default_rng(0)
    for _ in range(20):
        a = rng.uniform(-1, 1, task_spec(domain, task).action_dim)
        obs, *_ = ours.step(a)
        ts = ref.step(a)
        np.testing.assert_array_equal(obs, ts.observation["observations"].astype(np.float32))
    assert obs.shape == (task_spec(domain, task).obs_dim,)


@pytest.mark.parametrize("domain", ["walker", "quadruped"])
def test_spec_order_differs_from_sorted_dict_order(domain):
    """The trap REFERENCE.md warns about is real on walker and quadruped."""
    keys = list(load_dm_env(domain, {"walker": "walk", "quadruped": "walk"}[domain]).observation_spec())
    assert keys != sorted(keys)


@pytest.mark.parametrize("domain,task", [("walker", "walk"), ("cheetah", "run_backward"), ("quadruped", "run")])
def test_physics_restore_is_bit_exact_and_replay_reproduces(domain, task):
    env = DMControlEnv(domain, task)
    obs0, info = env.reset(seed=1)
    state = info["physics"]
    rng = np.random.default_rng(1)
    actions = rng.uniform(-1, 1, (30, env.action_space.shape[0])).astype(np.float32)
    first = [env.step(a)[0] for a in actions]
    obs, info2 = env.reset(seed=99, options={"physics": state})
    np.testing.assert_array_equal(info2["physics"], state)  # restored exactly
    np.testing.assert_array_equal(obs, obs0)
    again = [env.step(a)[0] for a in actions]
    np.testing.assert_array_equal(np.stack(first), np.stack(again))


@pytest.mark.parametrize("domain,task", [(d, t) for d, t in all_tasks() if t in ("walk", "run", "reach")])
def test_a_restoring_reset_plays_out_as_a_full_reset_then_the_restore(domain, task):
    """A reset with a physics state skips the task's episode initialisation (Jaco's model
    recompilation and IK placement, quadruped's drop search); the whole episode that follows,
    to its time limit, is the one a full reset followed by `set_physics_state` gives."""
    source = DMControlEnv(domain, task)
    source.reset(seed=3)
    for a in np.random.default_rng(3).uniform(-1, 1, (7, source.action_space.shape[0])):
        source.step(a.astype(np.float32))
    state = source.get_physics_state()
    fast, full = DMControlEnv(domain, task), DMControlEnv(domain, task)
    for env in (fast, full):  # both mid-episode elsewhere first
        env.reset(seed=5)
        env.step(np.zeros(env.action_space.shape, np.float32))
    obs_fast, info = fast.reset(seed=11, options={"physics": state})
    full.reset(seed=11)
    obs_full = full.set_physics_state(state)
    np.testing.assert_array_equal(obs_fast, obs_full)
    np.testing.assert_array_equal(info["physics"], state)
    rng = np.random.default_rng(4)
    for t in range(task_spec(domain, task).episode_steps):
        a = rng.uniform(-1, 1, fast.action_space.shape[0]).astype(np.float32)
        out_fast, out_full = fast.step(a), full.step(a)
        np.testing.assert_array_equal(out_fast[0], out_full[0])
        assert out_fast[1:4] == out_full[1:4], t  # reward, terminated, truncated
        if out_full[3]:
            break
    assert t == task_spec(domain, task).episode_steps - 1 and out_fast[3]  # the time limit, at the same step


def test_reset_with_same_seed_is_deterministic():
    env = gym.make("maskdp/quadruped-walk-v0")
    a, ia = env.reset(seed=5)
    b, ib = env.reset(seed=5)
    c, _ = env.reset(seed=6)
    np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(ia["physics"], ib["physics"])
    assert not np.array_equal(a, c)


@pytest.mark.parametrize("domain,task,fps", [("walker", "walk", 40), ("cheetah", "run", 100), ("quadruped", "run", 50)])
def test_render_fps_and_headless_rgb_array(domain, task, fps):
    env = gym.make(f"maskdp/{domain}-{task}-v0", render_mode="rgb_array", render_width=64, render_height=48)
    assert env.metadata["render_fps"] == pytest.approx(fps)
    env.reset(seed=0)
    frame = env.render()
    assert frame.shape == (48, 64, 3) and frame.dtype == np.uint8 and frame.std() > 0


def test_episode_truncates_at_1000_steps():
    env = gym.make("maskdp/cheetah-run-v0")
    env.reset(seed=0)
    for t in range(1, 1001):
        _, _, terminated, truncated, _ = env.step(np.zeros(6, np.float32))
        assert not terminated
        if truncated:
            break
    assert t == 1000


def test_run_backward_rewards_the_opposite_direction():
    fwd, bwd = DMControlEnv("cheetah", "run"), DMControlEnv("cheetah", "run_backward")
    _, info = fwd.reset(seed=0)
    bwd.reset(seed=0)
    state = info["physics"].copy()
    state[9] = 12.0  # root x velocity: fast forwards
    fwd.reset(options={"physics": state})
    bwd.reset(options={"physics": state})
    zero = np.zeros(6, np.float32)
    assert fwd.step(zero)[1] > 0.5 and bwd.step(zero)[1] == 0.0
    state[9] = -12.0
    fwd.reset(options={"physics": state})
    bwd.reset(options={"physics": state})
    assert fwd.step(zero)[1] == 0.0 and bwd.step(zero)[1] > 0.5


@pytest.mark.parametrize("domain, task", [("walker", "walk"), ("quadruped", "run")])
def test_a_reused_simulator_behaves_like_a_fresh_one(domain, task):
    from maskdp_envs.base import _POOL, DMControlEnv

    def rollout(env):
        obs, _ = env.reset(seed=3)
        rng = np.random.default_rng(0)
        return np.array([obs] + [env.step(rng.uniform(-1, 1, env.action_space.shape))[0] for _ in range(30)])

    fresh = DMControlEnv(domain, task)
    expected = rollout(fresh)
    fresh.step(np.ones(fresh.action_space.shape, np.float32))  # leave controls and velocities behind
    fresh.close()
    assert _POOL[(domain, task)]
    reused = DMControlEnv(domain, task)  # takes the closed env's simulator
    np.testing.assert_array_equal(rollout(reused), expected)
    with pytest.raises(RuntimeError, match="was closed; make a new one"):
        fresh.step(np.zeros(fresh.action_space.shape, np.float32))


@pytest.mark.parametrize("domain,task", [("walker", "walk"), ("jaco", "reach")])
def test_a_simulator_whose_model_was_edited_is_not_handed_to_the_next_env(domain, task):
    """Domain randomisation edits the model (masses, gravity); a later env must still get the
    stock one. Jaco's own per-episode target site does not count as an edit."""
    from maskdp_envs.base import _POOL, DMControlEnv

    _POOL.clear()
    plain = DMControlEnv(domain, task)
    plain.reset(seed=0)
    plain.close()
    assert len(_POOL[(domain, task)]) == 1  # a stock simulator is pooled after an episode
    edited = DMControlEnv(domain, task)
    edited.reset(seed=0)
    edited._dm.physics.model.opt.gravity[2] = -1.0
    edited._dm.physics.model.body_mass[1] *= 3
    edited.close()
    assert not _POOL[(domain, task)]  # discarded, not pooled
    fresh = DMControlEnv(domain, task)
    assert fresh._dm.physics.model.opt.gravity[2] == -9.81
    fresh.close()


@pytest.mark.parametrize("domain,task", [("walker", "walk"), ("cheetah", "run"), ("quadruped", "walk")])
def test_advance_steps_exactly_as_step_without_the_reward(domain, task):
    """The goal envs' `advance` skips the task's reward; physics and observations stay `step`'s,
    bit for bit, through dm-control's 1000-step end."""
    envs = [DMControlEnv(domain, task), DMControlEnv(domain, task)]
    for env in envs:
        env.reset(seed=3)
    rng = np.random.default_rng(0)
    steps = 1000 if domain == "walker" else 60
    for t in range(steps):
        action = rng.uniform(-1.2, 1.2, envs[0].action_space.shape).astype(np.float32)  # clipped by both
        obs, _, _, truncated, info = envs[0].step(action)
        fast, ended = envs[1].advance(action)
        assert np.array_equal(obs, fast) and np.array_equal(info["physics"], envs[1].get_physics_state()), t
        assert ended == truncated
    if domain == "walker":
        assert ended
        with pytest.raises(RuntimeError, match="call reset"):
            envs[1].advance(action)


def test_advance_falls_back_to_step_on_another_dm_control_layout():
    envs = [DMControlEnv("walker", "walk"), DMControlEnv("walker", "walk")]
    for env in envs:
        env.reset(seed=1)

    class Reorganised:  # dm-control as if its internals had moved: no `_step_limit`
        def __init__(self, dm):
            self.__dict__["inner"] = dm

        def __getattr__(self, name):
            if name == "_step_limit":
                raise AttributeError(name)
            return getattr(self.inner, name)

    envs[1]._dm = Reorganised(envs[1]._dm)  # shimmy keeps stepping the real one
    action = np.full(6, 0.3, np.float32)
    obs, *_ = envs[0].step(action)
    fast, ended = envs[1].advance(action)
    assert np.array_equal(obs, fast) and not ended


@pytest.mark.parametrize("action", [np.full(6, "0.1"), np.zeros(6, bool), np.zeros(6, complex)], ids=str)
def test_a_non_numeric_action_is_refused(action):
    env = gym.make("maskdp/walker-walk-goal-v0")
    env.reset(seed=0)
    with pytest.raises(ValueError, match="must be a numeric .*array of shape \\(6,\\).*got dtype"):
        env.step(action)


def test_seeds_past_2_32_are_taken_as_gymnasium_takes_them_and_smaller_ones_are_unchanged():
    a, b = gym.make("maskdp/walker-walk-v0"), gym.make("maskdp/jaco-reach-v0")
    for env in (a, b):
        big = env.reset(seed=2**32)[0]
        np.testing.assert_array_equal(big, env.reset(seed=2**32)[0])  # deterministic
        assert not np.array_equal(big, env.reset(seed=2**32 + 1)[0])
    fresh = DMControlEnv("walker", "walk")
    np.testing.assert_array_equal(a.reset(seed=7)[0], fresh.reset(seed=7)[0])
    import dm_control.suite

    dm = dm_control.suite.load("walker", "walk", task_kwargs={"random": 7})  # dm-control's own seeding
    dm.reset()
    np.testing.assert_array_equal(fresh.get_physics_state(), dm.physics.get_state())


def test_render_after_close_and_none_options_are_handled(suite_paths):
    env = gym.make("maskdp/walker-walk-goal-v0", render_mode="rgb_array")
    env.reset(seed=0)
    env.close()
    with pytest.raises(RuntimeError, match="env was closed; make a new one"):
        env.render()
    env = gym.make("maskdp/walker-walk-goal-v0")
    np.testing.assert_array_equal(
        env.reset(options={"physics": None, "domain": None, "index": 3})[0]["observation"],
        env.reset(options={"index": 3})[0]["observation"],
    )
