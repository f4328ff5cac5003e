"""Acting where a fresh user acts: the task policies (TD3 experts, offline-RL actors) in the
goal, multigoal and prompt envs, and the clear errors for what a model does not take."""

import json
import re

import gymnasium as gym
import numpy as np
import pytest

import maskdp_zoo
from maskdp_zoo import OfflineTD3, TrajectoryDataset
from maskdp_zoo.cli import main

KINDS = ("goal", "multigoal", "prompt")


@pytest.fixture(scope="module")
def walker_obs():
    """{kind: the first observation of the bundled walker-walk suite of that kind}."""
    return {kind: gym.make(f"maskdp/walker-walk-{kind}-v0").reset(seed=0)[0] for kind in KINDS}


def batch(obs, n=3):
    return {k: np.stack([v] * n) for k, v in obs.items()}


@pytest.mark.parametrize("name", ["td3-walker-walk", "maskdp-td3-walker-walk"])
def test_task_policies_act_on_the_current_state_of_dict_observations(name, walker_obs):
    policy = maskdp_zoo.from_pretrained(name)
    for obs in [*walker_obs.values(), *map(batch, walker_obs.values())]:
        policy.reset()
        want = policy.act(obs["observation"])
        policy.reset()
        np.testing.assert_array_equal(policy.act(obs), want)
        starts = np.ones(len(want), bool) if want.ndim == 2 else True
        np.testing.assert_array_equal(policy.predict(obs, episode_start=starts)[0], want)
    quadruped = gym.make("maskdp/quadruped-walk-goal-v0").reset(seed=0)[0]
    with pytest.raises(ValueError, match=r"observation\['observation'\] has shape \(78,\).*\(24,\) or \(N, 24\)"):
        policy.act(quadruped)
    with pytest.raises(ValueError, match=r"current state, 'observation', of a Dict observation; got keys \['goals'\]"):
        policy.act({"goals": walker_obs["multigoal"]["goals"]})


def test_the_offline_actor_takes_the_env_kind_the_harness_passes(walker_obs):
    policy = maskdp_zoo.from_pretrained("maskdp-td3-walker-walk")
    obs = walker_obs["prompt"]
    np.testing.assert_array_equal(policy.predict(obs, kind="prompt")[0], policy.act(obs["observation"]))
    with pytest.raises(ValueError, match="flat observation, which plain task envs emit, with kind='prompt'"):
        policy.act(obs["observation"], kind="prompt")
    with pytest.raises(ValueError, match="unknown env kind 'maze'"):
        policy.act(obs, kind="maze")


def test_the_cli_scores_the_expert_in_its_own_prompt_suite(tmp_path):
    """The help example `eval --model td3-walker-walk --kind prompt`: the expert earns its own
    reference return (the prompt suites' reference is its rollout from the same state)."""
    argv = ["eval", "--model", "td3-walker-walk", "--task", "walker-walk", "--kind", "prompt", "--horizon", "20"]
    assert main([*argv, "--seeds", "0", "--limit", "2", "--out", str(tmp_path)]) == 0
    (row,) = json.loads((tmp_path / "td3-walker-walk-walker-walk.json").read_text())
    assert row["summary"]["ratio"]["mean"] == pytest.approx(1.0, abs=1e-3)


def test_the_cli_records_an_expert_prompt_video(tmp_path):
    out = tmp_path / "cheetah.gif"
    argv = ["video", "--model", "td3-cheetah-run", "--task", "cheetah-run", "--kind", "prompt", "--horizon", "5"]
    assert main([*argv, "--width", "64", "--height", "48", "--out", str(out)]) == 0
    assert out.stat().st_size > 1000


def test_from_source_checks_the_task_and_the_source():
    with pytest.raises(ValueError, match=r"unknown task 'fly' for domain 'walker'"):
        OfflineTD3.from_source("maskdp-walker", task="fly")
    with pytest.raises(ValueError, match=r"unknown task 'walk' for domain 'cheetah'.*\['run', 'run_backward'\]"):
        OfflineTD3.from_source("maskdp-cheetah", task="walk")
    with pytest.raises(ValueError, match="finetunes a MaskDP or GPT checkpoint; td3-walker-walk is a TD3 expert"):
        OfflineTD3.from_source("td3-walker-walk", task="walk")


def tiny_dataset(task_names):
    rng = np.random.default_rng(0)
    episodes = [
        {
            "observation": rng.normal(size=(9, 24)).astype(np.float32),
            "action": rng.uniform(-1, 1, (9, 6)).astype(np.float32),
            "reward": rng.random(9).astype(np.float32),
        }
    ]
    return TrajectoryDataset(episodes, task_names=task_names)


def test_offline_rl_refuses_data_rewarded_for_another_task():
    policy = OfflineTD3.from_source(None, "run", domain="walker", width=16, depth=1, heads=2)
    kw = dict(steps=1, batch_size=4, progress=False)
    for names in (["walker-walk"], ["walker-run", "walker-walk"]):
        with pytest.raises(ValueError, match=r"learns walker-run from the dataset's rewards.*'walker-walk'"):
            policy.fit(tiny_dataset(names), **kw)
    for names in (["walker-run"], ["task"]):  # its own task, or labels that name no task
        assert policy.fit(tiny_dataset(names), **kw)["step"] == 1


def test_acting_fields_a_model_does_not_read_are_refused():
    for name, bad, takes in (
        ("goal-mlp-walker", {"mode": "open-loop", "goal_slack": 7}, r"\['multigoal_slack'\]"),
        ("goal-gpt-walker", {"goal_history": 0}, r"\['multigoal_slack'\]"),
        ("gpt-walker", {"multigoal_slack": 0}, "it takes none"),
        ("maskdp-td3-walker-walk", {"mode": "open-loop"}, "it takes none"),
    ):
        refused = re.escape(str(sorted(bad)))
        with pytest.raises(ValueError, match=rf"does not use the acting field\(s\) {refused}.*{takes}"):
            maskdp_zoo.from_pretrained(name, **bad)
    assert maskdp_zoo.from_pretrained("goal-mlp-walker", multigoal_slack=0).config.acting.multigoal_slack == 0
    fields = dict(mode="open-loop", goal_slack=7, multigoal_slack=1, goal_history=0)
    fields.update(long_queries="interpolate", query_window="plan")
    acting = maskdp_zoo.from_pretrained("maskdp-walker", **fields).config.acting
    assert {k: getattr(acting, k) for k in fields} == fields


def test_observation_errors_say_what_was_wrong_and_what_each_model_takes(walker_obs):
    policy = maskdp_zoo.from_pretrained("maskdp-walker")
    goal = walker_obs["goal"]
    with pytest.raises(ValueError) as err:
        policy.act({**goal, "desired_goal": goal["desired_goal"][:20]})
    assert str(err.value) == "observation['desired_goal'] has shape (20,); expected (24,) for this walker checkpoint"
    prompt = walker_obs["prompt"]
    with pytest.raises(ValueError, match=r"\(3, 6\); expected \(5, 6\) \(prompt steps as in 'prompt_observations'"):
        policy.act({**prompt, "prompt_actions": prompt["prompt_actions"][:3]})
    no_goal = {k: v for k, v in goal.items() if k != "desired_goal"}
    with pytest.raises(ValueError, match=r"lacks 'desired_goal' \(a goal env's\), 'goals' \(a multigoal env's\) or"):
        policy.act(no_goal)
    with pytest.raises(ValueError, match="GoalMLP acts in goal and multigoal envs"):
        maskdp_zoo.from_pretrained("goal-mlp-walker").act(no_goal)
    with pytest.raises(ValueError, match=r"Dict observations of the maskdp goal and multigoal envs; got ndarray"):
        maskdp_zoo.from_pretrained("goal-mlp-walker").act(goal["observation"])
    with pytest.raises(ValueError, match=r"Dict observations of the maskdp prompt envs; got ndarray"):
        maskdp_zoo.from_pretrained("gpt-walker").act(goal["observation"])


@pytest.mark.parametrize("name", ["maskdp-walker", "goal-mlp-walker", "maskdp-td3-walker-walk"])
def test_acting_in_another_dtype_is_a_clear_error_and_float32_is_unchanged(name, walker_obs):
    policy = maskdp_zoo.from_pretrained(name)
    obs = walker_obs["goal"]
    want = policy.act(obs)
    policy.double()
    with pytest.raises(RuntimeError, match=r"acts on the CPU in float32; its parameters are torch.float64"):
        policy.act(obs)
    policy.float().reset()  # float64 holds every float32 exactly: the weights come back unchanged
    np.testing.assert_array_equal(policy.act(obs), want)
    policy.half()
    with pytest.raises(RuntimeError, match=r"torch.float16 on cpu. Call policy.float\(\).cpu\(\) before acting"):
        policy.act(obs)


@pytest.mark.parametrize("name", ["", "  "])
def test_an_empty_model_name_is_a_clear_error(name):
    with pytest.raises(ValueError, match=r"unknown model '\s*': the name is empty. Available bundled models: "):
        maskdp_zoo.from_pretrained(name)
