"""Faults: each case ends in an exact resume or a clear error, and nothing good is lost.

kill -9 during `fit` and during a checkpoint write; a truncated or altered newest checkpoint;
every checkpoint damaged; stale temporary files; NaN, out-of-range or wrong-sized data; a
non-finite loss mid-run; resuming on other data."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import textwrap
import time

import numpy as np
import pytest
import torch

from maskdp_zoo.data import TrajectoryDataset, read_episodes
from maskdp_zoo.models.configs import preset
from maskdp_zoo.policies import MaskDP
from maskdp_zoo.training import fit
from maskdp_zoo.training.checkpoint import checkpoint_steps

FAST = dict(batch_size=8, lr=1e-3, progress=False, log_every=2, checkpoint_every=2)


pytestmark = pytest.mark.usefixtures("one_thread")


def make_policy():
    torch.manual_seed(0)
    return MaskDP(preset("maskdp", "tiny", obs_dim=24, action_dim=6, domain="walker"))


def same_weights(a, b) -> bool:
    return all(torch.equal(a.state_dict()[k], v) for k, v in b.state_dict().items())


@pytest.fixture(scope="module")
def whole(dataset):
    threads = torch.get_num_threads()  # module fixtures run before the one_thread fixture
    torch.set_num_threads(1)
    try:
        policy = make_policy()
        fit(policy, dataset, steps=8, **FAST)
    finally:
        torch.set_num_threads(threads)
    return policy


def test_truncated_newest_checkpoint_falls_back_to_the_one_before_and_resumes_exactly(dataset, whole, tmp_path):
    fit(make_policy(), dataset, steps=8, run_dir=tmp_path, stop_after=6, **FAST)
    assert checkpoint_steps(tmp_path) == [4, 6]
    newest = tmp_path / "checkpoint-000000006.safetensors"
    newest.write_bytes(newest.read_bytes()[: newest.stat().st_size // 2])
    resumed = make_policy()
    with pytest.warns(UserWarning, match=r"step 4; skipped: .*checkpoint-000000006"):
        fit(resumed, dataset, steps=8, run_dir=tmp_path, **FAST)
    assert same_weights(resumed, whole)


def test_ctrl_c_finishes_the_step_checkpoints_it_and_resumes_exactly(dataset, whole, tmp_path):
    policy = make_policy()
    draws = policy.sample_batch

    def interrupted_at_step_3(*args):  # the signal arrives in the middle of step 3
        batch = draws(*args)
        if policy.__dict__.setdefault("_draws", 0) == 3:  # draw 0 is fit's probe of the data, before step 1
            os.kill(os.getpid(), signal.SIGINT)
        policy.__dict__["_draws"] += 1
        return batch

    policy.sample_batch = interrupted_at_step_3
    handler = signal.getsignal(signal.SIGINT)
    with pytest.raises(KeyboardInterrupt, match="at step 3, checkpointed in"):
        fit(policy, dataset, steps=8, run_dir=tmp_path, **FAST)
    assert checkpoint_steps(tmp_path) == [2, 3] and signal.getsignal(signal.SIGINT) is handler
    resumed = make_policy()
    fit(resumed, dataset, steps=8, run_dir=tmp_path, **FAST)
    assert same_weights(resumed, whole)


def test_a_flipped_byte_in_a_checkpoint_is_caught_by_its_sha256(dataset, whole, tmp_path):
    fit(make_policy(), dataset, steps=8, run_dir=tmp_path, stop_after=6, **FAST)
    newest = tmp_path / "checkpoint-000000006.safetensors"
    data = bytearray(newest.read_bytes())
    data[-100] ^= 0xFF  # inside the tensor data: safetensors alone would load it
    newest.write_bytes(bytes(data))
    (tmp_path / "checkpoint.json").write_text("{truncated")
    resumed = make_policy()
    with pytest.warns(UserWarning, match="sha256"):
        fit(resumed, dataset, steps=8, run_dir=tmp_path, **FAST)
    assert same_weights(resumed, whole)


def test_every_checkpoint_damaged_is_a_clear_error_not_a_silent_restart(dataset, tmp_path):
    fit(make_policy(), dataset, steps=8, run_dir=tmp_path, stop_after=6, **FAST)
    for p in tmp_path.glob("checkpoint-*.safetensors"):
        p.write_bytes(b"")
    before = sorted(p.name for p in tmp_path.iterdir())
    with pytest.raises(ValueError, match=r"no readable checkpoint in .*Move the run aside"):
        fit(make_policy(), dataset, steps=8, run_dir=tmp_path, **FAST)
    assert sorted(p.name for p in tmp_path.iterdir()) == before  # nothing overwritten


def test_stale_temporary_files_are_removed(dataset, tmp_path):
    fit(make_policy(), dataset, steps=4, run_dir=tmp_path, stop_after=2, **FAST)
    stale = tmp_path / ".checkpoint-000000004.safetensors.abc123.tmp"
    stale.write_bytes(b"half a file")
    fit(make_policy(), dataset, steps=4, run_dir=tmp_path, **FAST)
    assert not stale.exists()


def test_a_non_finite_loss_stops_before_any_write_and_keeps_the_good_checkpoint(dataset, tmp_path):
    fit(make_policy(), dataset, steps=4, run_dir=tmp_path, **FAST)
    good = {p.name: p.read_bytes() for p in [*tmp_path.glob("checkpoint*"), *tmp_path.glob("final/*")]}
    policy = make_policy()
    with torch.no_grad():
        next(policy.parameters()).fill_(float("nan"))  # as if a bad batch had poisoned the weights
    with pytest.raises(FloatingPointError, match=r"non-finite loss at step 1\b"):
        fit(policy, dataset, steps=8, run_dir=tmp_path / "other", **FAST)
    bad = TrajectoryDataset(
        [
            {"observation": s * 1e30, "action": a, "reward": r}
            for s, a, r in zip(dataset.states, dataset.actions, dataset.rewards)
        ]
    )
    with pytest.raises(FloatingPointError, match=r"step 5 \(loss nan\).*the last good checkpoint \(step 4\)"):
        fit(make_policy(), bad, steps=8, run_dir=tmp_path, allow_data_change=True, **FAST)
    assert {p.name: p.read_bytes() for p in [*tmp_path.glob("checkpoint*"), *tmp_path.glob("final/*")]} == good


@pytest.mark.parametrize(
    "fault, message",
    [
        ("nan", "non-finite observations"),
        ("action", r"outside the action space \[-1.0, 1.0\]"),
        ("dims", "observations of 25 and actions of 6 dims; this policy expects 24 and 6"),
    ],
)
def test_bad_data_is_refused_before_the_first_step(data_dir, tmp_path, fault, message):
    episodes = read_episodes(data_dir)
    ep = episodes[1]
    if fault == "nan":
        ep["observation"][300, 4] = np.nan
    elif fault == "action":
        ep["action"][10] = 1e30
    else:
        for e in episodes:
            e["observation"] = np.concatenate([e["observation"], e["observation"][:, :1]], axis=1)
    with pytest.raises(ValueError, match=message):
        fit(make_policy(), TrajectoryDataset(episodes), steps=2, run_dir=tmp_path, **FAST)
    assert not list(tmp_path.glob("checkpoint*"))


def test_resuming_on_other_data_is_refused_unless_asked(dataset, data_dir, tmp_path):
    fit(make_policy(), dataset, steps=4, run_dir=tmp_path, stop_after=2, **FAST)
    other = TrajectoryDataset(read_episodes(data_dir)[:1])
    mine = make_policy()
    with torch.no_grad():
        next(mine.parameters()).add_(1.0)  # the caller's own weights, not the run's
    before = {k: v.clone() for k, v in mine.state_dict().items()}
    with pytest.raises(ValueError, match="trained on other data"):
        fit(mine, other, steps=4, run_dir=tmp_path, **FAST)
    with pytest.raises(ValueError, match="trained with Adam; this run uses AdamW"):
        fit(mine, dataset, steps=4, run_dir=tmp_path, **{**FAST, "weight_decay": 0.1})
    assert all(torch.equal(v, before[k]) for k, v in mine.state_dict().items())  # a refusal loads nothing
    assert fit(make_policy(), other, steps=4, run_dir=tmp_path, allow_data_change=True, **FAST)["step"] == 4
    state = json.loads((tmp_path / "checkpoint.json").read_text())
    del state["numpy_rng"]
    (tmp_path / "checkpoint.json").write_text(json.dumps(state))
    with pytest.raises(ValueError, match=r"lacks \['numpy_rng'\]; it cannot be resumed"):
        fit(mine, other, steps=6, run_dir=tmp_path, **FAST)
    assert all(torch.equal(v, before[k]) for k, v in mine.state_dict().items())


SCRIPT = textwrap.dedent("""
    import os, signal, sys, torch
    from maskdp_zoo.data import TrajectoryDataset
    from maskdp_zoo.models.configs import preset
    from maskdp_zoo.policies import MaskDP
    from maskdp_zoo.training import fit
    import maskdp_zoo.training.checkpoint as ckpt
    torch.set_num_threads(1)
    data, run_dir, mode = sys.argv[1:4]
    if mode == "during-write":  # die half-way through writing the step-6 tensors file
        real = ckpt.save_file
        def dying(tensors, path, metadata=None):
            if metadata and metadata.get("step") == "6":
                with open(path, "wb") as f:
                    f.write(b"\\0" * 1000)
                    f.flush()
                os.kill(os.getpid(), signal.SIGKILL)
            real(tensors, path, metadata=metadata)
        ckpt.save_file = dying
    torch.manual_seed(0)
    policy = MaskDP(preset("maskdp", "tiny", obs_dim=24, action_dim=6, domain="walker"))
    fit(policy, TrajectoryDataset.from_directories(data), steps=8, run_dir=run_dir, batch_size=8, lr=1e-3,
        progress=False, log_every=2, checkpoint_every=2)
""")


@pytest.mark.parametrize("mode", ["mid-run", "during-write"])
def test_kill_9_then_resume_is_bit_identical(data_dir, dataset, whole, tmp_path, mode):
    run_dir = tmp_path / "run"
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    proc = subprocess.Popen(
        [sys.executable, "-c", SCRIPT, str(data_dir), str(run_dir), mode],
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
    )
    if mode == "mid-run":
        deadline = time.time() + 120
        while time.time() < deadline and 4 not in (checkpoint_steps(run_dir) if run_dir.exists() else []):
            time.sleep(0.005)
        proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=120)
    assert proc.returncode == -signal.SIGKILL, proc.stderr.read().decode()[-2000:]
    assert checkpoint_steps(run_dir)  # something to resume from
    resumed = make_policy()
    fit(resumed, dataset, steps=8, run_dir=run_dir, **FAST)
    assert same_weights(resumed, whole)
    assert not list(run_dir.glob(".*.tmp"))
    assert json.loads((run_dir / "checkpoint.json").read_text())["step"] == 8


# ----------------------------------------------------------------------------- verified loading


@pytest.fixture
def saved(tmp_path):
    policy = make_policy()
    policy.save_pretrained(tmp_path / "ckpt")
    return tmp_path / "ckpt"


def test_a_flipped_byte_in_a_weight_file_is_a_clear_error(saved):
    weights = saved / "model.safetensors"
    data = bytearray(weights.read_bytes())
    data[-64] ^= 0x01
    weights.write_bytes(bytes(data))
    with pytest.raises(ValueError, match=r"model.safetensors does not match the sha256 recorded in sha256.json"):
        MaskDP.from_pretrained(saved)


@pytest.mark.parametrize(
    "edit, message",
    [
        (lambda c: [c], "must be a JSON object"),
        (lambda c: {**c, "obs_dim": "24"}, r"'obs_dim' of maskdp must be int; got '24'"),
        (
            lambda c: {**c, "acting": {k: v for k, v in c["acting"].items() if k != "goal_history"}},
            r"lacks field\(s\) \['goal_history'\] for maskdp acting",
        ),
        (lambda c: {**c, "acting": {**c["acting"], "mode": "sideways"}}, r"mode must be one of"),
        (lambda c: {**c, "surprise": 1}, r"unknown field\(s\) \['surprise'\]"),
        (lambda c: {**c, "mask_ratios": [[0.5]]}, r"mask_ratios must be a flat list of fractions"),
        (
            lambda c: {**c, "domain": "cheetah"},
            r"a cheetah model has obs_dim 17 and action_dim 6; this one says 24 and 6",
        ),
    ],
)
def test_a_bad_config_is_a_clear_error(saved, edit, message):
    from maskdp_zoo.hub import write_manifest

    config = json.loads((saved / "config.json").read_text())
    (saved / "config.json").write_text(json.dumps(edit(config)))
    write_manifest(saved)  # the config is what it is: the manifest matches, the config itself is bad
    with pytest.raises(ValueError, match=message):
        MaskDP.from_pretrained(saved)


def test_a_save_that_fails_on_the_way_leaves_the_old_checkpoint_loadable(saved, monkeypatch):
    import maskdp_zoo.policies.base as base

    before = {p.name: p.read_bytes() for p in saved.iterdir()}
    (saved / "results.md").write_text("kept")  # a file the save does not write stays
    other = make_policy()
    with torch.no_grad():
        next(other.parameters()).add_(1.0)

    def full(*args, **kwargs):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(base, "save_file", full)
    with pytest.raises(OSError, match="No space left"):
        other.save_pretrained(saved)
    monkeypatch.undo()
    other.config.mask_ratios = tuple(np.float32(r) for r in other.config.mask_ratios)  # JSON cannot hold these
    with pytest.raises(TypeError, match="JSON serializable"):
        other.save_pretrained(saved)
    assert {p.name: p.read_bytes() for p in saved.iterdir() if p.name != "results.md"} == before
    assert same_weights(MaskDP.from_pretrained(saved), make_policy())
    fresh = saved.parent / "never-made"
    with pytest.raises(TypeError):
        other.save_pretrained(fresh)
    assert not fresh.exists()


def test_non_finite_weights_are_refused_at_save_and_at_load(saved):
    from safetensors.torch import load_file, save_file

    from maskdp_zoo.hub import write_manifest

    bad = make_policy()
    with torch.no_grad():
        bad.model.action_embed.weight[0, 0] = float("nan")
    with pytest.raises(ValueError, match=r"refusing to save MaskDP: tensors \['model.action_embed.weight'\]"):
        bad.save_pretrained(saved)
    huge = make_policy()
    huge.save_dtype = torch.float16
    with torch.no_grad():
        huge.model.action_embed.weight[0, 0] = 1e6  # beyond float16
    with pytest.raises(ValueError, match="NaN or inf in torch.float16"):
        huge.save_pretrained(saved)
    state = load_file(str(saved / "model.safetensors"))
    state["model.state_embed.bias"][0] = float("inf")
    save_file(state, str(saved / "model.safetensors"), metadata={"format": "pt"})
    write_manifest(saved)
    with pytest.raises(ValueError, match=r"holds NaN or inf in \['model.state_embed.bias'\]"):
        MaskDP.from_pretrained(saved)


def test_a_path_that_does_not_exist_is_an_error_not_the_bundled_model_of_that_name(tmp_path, monkeypatch):
    from pathlib import Path

    import maskdp_zoo
    from maskdp_zoo.hub import bundled_dir

    monkeypatch.chdir(tmp_path)  # no ./maskdp-walker here
    for path in ("./maskdp-walker", "maskdp-walker/", "../checkpoints/maskdp-walker", Path("maskdp-walker")):
        with pytest.raises(ValueError, match="there is no checkpoint directory at that path"):
            maskdp_zoo.from_pretrained(path)
    with pytest.raises(ValueError, match="is a file; pass the checkpoint's directory"):
        maskdp_zoo.from_pretrained(bundled_dir() / "maskdp-walker" / "model.safetensors")
    assert maskdp_zoo.from_pretrained("maskdp-walker").pretrained_from == str(bundled_dir() / "maskdp-walker")


@pytest.mark.parametrize(
    "edit, message",
    [
        ({"obs_dim": "24"}, r"'obs_dim' must be an int >= 1; got '24'"),
        ({"hidden_sizes": 256}, r"'hidden_sizes' must be a list of ints >= 1; got 256"),
        ({"domain": "cheetah"}, r"a cheetah expert has obs_dim 17 and action_dim 6; this one says 24 and 6"),
    ],
)
def test_a_bad_expert_config_is_a_clear_error(tmp_path, edit, message):
    import shutil

    from maskdp_zoo.experts.actor import ExpertActor
    from maskdp_zoo.hub import bundled_dir, write_manifest

    shutil.copytree(bundled_dir() / "td3-walker-walk", tmp_path / "e")
    config = json.loads((tmp_path / "e" / "config.json").read_text())
    (tmp_path / "e" / "config.json").write_text(json.dumps({**config, **edit}))
    write_manifest(tmp_path / "e")
    with pytest.raises(ValueError, match=message):
        ExpertActor.from_dir(tmp_path / "e")


def test_an_expert_takes_the_zoo_policies_acting_calls():
    import maskdp_zoo

    expert = maskdp_zoo.from_pretrained("td3-walker-walk")
    obs = {"observation": np.zeros((2, 24), np.float32), "desired_goal": np.zeros((2, 24), np.float32)}
    expert.reset([0])
    actions, state = expert.predict(obs, None, episode_start=np.array([True, False]), kind="goal")
    assert actions.shape == (2, 6) and state is None
    with pytest.raises(ValueError, match=r"is an empty batch, shape \(0, 24\)"):
        expert.act(np.zeros((0, 24), np.float32))


def test_mask_ratios_given_as_numpy_are_plain_floats_that_save(tmp_path):
    config = preset("maskdp", "tiny", obs_dim=24, action_dim=6, domain="walker", mask_ratios=np.array([0.25, 0.5]))
    assert config.mask_ratios == (0.25, 0.5) and all(type(r) is float for r in config.mask_ratios)
    MaskDP(config).save_pretrained(tmp_path / "np")
    assert MaskDP.from_pretrained(tmp_path / "np").config.mask_ratios == (0.25, 0.5)


def test_only_acting_fields_can_be_overridden_at_load(saved):
    assert MaskDP.from_pretrained(saved, mode="open-loop", goal_slack=1).config.acting.goal_slack == 1
    with pytest.raises(ValueError, match=r"\['context'\] are architecture or training fields"):
        MaskDP.from_pretrained(saved, context=8)


def test_an_old_checkpoint_is_upgraded_explicitly(saved):
    from maskdp_zoo.hub import upgrade_checkpoint

    config = json.loads((saved / "config.json").read_text())
    flat = {**{k: v for k, v in config.items() if k != "acting"}, **config["acting"], "query_rows": 0.0}
    (saved / "config.json").write_text(json.dumps(flat))  # the older, flat layout with a dropped field
    (saved / "sha256.json").unlink()
    with pytest.warns(UserWarning, match="no sha256.json"), pytest.raises(ValueError, match="upgrade_checkpoint"):
        MaskDP.from_pretrained(saved)
    changes = upgrade_checkpoint(saved)
    assert changes["query_rows"] == (0.0, None) and changes["goal_history"] == (0, "acting.goal_history")
    assert MaskDP.from_pretrained(saved).config == MaskDP(config).config
    (saved / "config.json").write_text(json.dumps({**flat, "mask_jointly": True}))
    with pytest.raises(ValueError, match=r"trained with \{'mask_jointly': True\}, which this version no longer"):
        upgrade_checkpoint(saved)
    assert json.loads((saved / "config.json").read_text())["mask_jointly"] is True  # left as it was


def test_a_corrupt_suite_names_the_file(tmp_path):
    from maskdp_envs.suite import load_suite

    bad = tmp_path / "walker-walk-goal-s0.npz"
    bad.write_bytes(b"PK\x03\x04 not really a zip")
    with pytest.raises(ValueError, match="walker-walk-goal-s0.npz is not a readable suite file"):
        load_suite(bad)


# ----------------------------------------------------------------------------- checked acting


@pytest.fixture(scope="module")
def goal_obs():
    import gymnasium as gym

    env = gym.make("maskdp/walker-walk-goal-v0")
    obs, _ = env.reset(seed=0)
    menv = gym.make("maskdp/walker-walk-multigoal-v0")
    mobs, _ = menv.reset(seed=0)
    return obs, mobs


def batch(obs, n):
    return {k: np.stack([v] * n) for k, v in obs.items()}


@pytest.mark.parametrize(
    "edit, message",
    [
        (lambda o: {**o, "desired_goal": o["desired_goal"][:5]}, r"'desired_goal'\] has shape"),
        (lambda o: {k: v for k, v in o.items() if k != "time_left"}, "needs 'time_left'"),
        (lambda o: {**o, "time_left": np.array([-1.0], np.float32)}, r"time_left'\] counts steps in \[0, 1000\]"),
        (lambda o: {**o, "time_left": np.array([1e9], np.float32)}, r"time_left'\] counts steps in \[0, 1000\]"),
        (lambda o: {k: v[:0] for k, v in batch(o, 2).items()}, r"empty batch, shape \(0, 24\)"),
        (lambda o: {**o, "desired_goal": np.full(24, np.nan, np.float32)}, "contains NaN"),
        (lambda o: {**o, "observation": np.full(24, 1e20, np.float32)}, "standard deviations from the training data"),
        (lambda o: {**o, "desired_goal": "far away"}, "not a numeric array"),
    ],
)
def test_bad_goal_observations_are_clear_errors(goal_obs, edit, message):
    policy = MaskDP.from_pretrained("maskdp-walker")
    with pytest.raises(ValueError, match=message):
        policy.act(edit(dict(goal_obs[0])))
    policy.act(goal_obs[0])  # nothing was remembered from the bad call
    assert np.isfinite(policy.act(goal_obs[0])).all()


def test_keys_the_env_kind_does_not_read_are_left_alone(goal_obs):
    """Acting converts and checks the keys its env kind reads; what else the dict holds (an
    achieved_goal a wrapper broke, a caller's own entries) neither changes the action nor is refused."""
    policy = MaskDP.from_pretrained("maskdp-walker")
    obs = dict(goal_obs[0])
    want = policy.act(obs)
    policy.reset()
    extra = {**obs, "achieved_goal": np.full(24, np.nan, np.float32), "note": "from my wrapper"}
    assert np.array_equal(policy.act(extra), want)


def test_the_state_bound_follows_the_statistics_when_they_change(goal_obs):
    """The bound acting checks against is cached; new statistics (set_normalization, a
    loaded state dict) must move it."""
    from maskdp_zoo.data.dataset import Stats

    policy = MaskDP.from_pretrained("maskdp-walker")
    obs = dict(goal_obs[0])
    policy.act(obs)
    far = Stats(mean=obs["observation"] + 1e3, std=np.full(24, 1e-6, np.float32))
    saved = {k: v.clone() for k, v in policy.state_dict().items()}
    policy.set_normalization(far)
    with pytest.raises(ValueError, match=r"'observation'\] is more than 1e\+06 standard deviations"):
        policy.act(obs)
    policy.load_state_dict(saved)
    assert np.isfinite(policy.act(obs)).all()


def test_batch_sizes_must_agree_and_episode_start_must_fit_the_batch(goal_obs):
    policy = MaskDP.from_pretrained("maskdp-walker")
    b = batch(goal_obs[0], 2)
    with pytest.raises(ValueError, match="batch size 2"):
        policy.act({**b, "desired_goal": np.stack([goal_obs[0]["desired_goal"]] * 3)})
    mb = batch(goal_obs[1], 2)
    with pytest.raises(ValueError, match=r"'time_left'\] has shape"):
        policy.act({**mb, "time_left": mb["time_left"][:, :3]})
    for bad in ([True, False, True], True, [[True, False]], ["yes", "no"]):
        with pytest.raises(ValueError, match="episode_start must hold one bool per env"):
            policy.predict(b, None, episode_start=bad)
    assert policy.predict(b, None, episode_start=[True, False])[0].shape == (2, 6)


def test_the_env_kind_is_given_or_read_from_unambiguous_keys(goal_obs):
    policy = MaskDP.from_pretrained("maskdp-walker")
    goal, multigoal = goal_obs
    np.testing.assert_array_equal(policy.act(goal, kind="goal"), policy.act(goal))
    with pytest.raises(ValueError, match="a prompt observation needs 'prompt_observations'"):
        policy.act(goal, kind="prompt")
    with pytest.raises(ValueError, match="unknown env kind 'maze'"):
        policy.act(goal, kind="maze")
    mixed = {**multigoal, "prompt_observations": np.zeros((4, 24), np.float32)}
    with pytest.raises(ValueError, match=r"holds the keys of \['multigoal', 'prompt'\] envs; pass kind="):
        policy.act(mixed)
    with pytest.raises(ValueError, match="GoalMLP acts in \\['goal', 'multigoal'\\] envs, not in a prompt env"):
        maskdp_zoo_load("goal-mlp-walker").act(goal, kind="prompt")


def maskdp_zoo_load(name):
    import maskdp_zoo

    return maskdp_zoo.from_pretrained(name)


def test_a_new_episode_with_the_same_budget_is_not_the_old_one(goal_obs):
    import gymnasium as gym

    policy = MaskDP.from_pretrained("maskdp-walker", mode="open-loop")
    env = gym.make("maskdp/walker-walk-goal-v0")
    obs, _ = env.reset(options={"index": 0})
    fresh = policy.act(obs)
    env.step(fresh)
    policy.act(env.step(fresh)[0])  # two steps into entry 0's plan
    obs, _ = env.reset(options={"index": 0})  # the same entry again, same budget, no reset() call
    np.testing.assert_array_equal(policy.act(obs), fresh)  # planned afresh, not the old plan's third action


def test_experts_refuse_nan_and_stay_bounded_on_huge_inputs():
    import maskdp_zoo

    expert = maskdp_zoo.from_pretrained("td3-walker-walk")
    with pytest.raises(ValueError, match="NaN or inf"):
        expert.act(np.full(24, np.nan, np.float32))
    action = expert.act(np.full(24, 1e20, np.float32))
    assert np.isfinite(action).all() and np.abs(action).max() <= 1


# ----------------------------------------------------------------------------- envs and files


def test_a_task_env_stepped_past_its_limit_is_a_clear_error_and_long_horizons_are_refused():
    import gymnasium as gym

    env = gym.make("maskdp/walker-walk-v0").unwrapped
    env.reset(seed=0)
    for _ in range(1000):
        *_, truncated, _ = env.step(np.zeros(6, np.float32))
    assert truncated
    with pytest.raises(RuntimeError, match="1000-step limit"):
        env.step(np.zeros(6, np.float32))
    with pytest.raises(ValueError, match="horizon 1200 runs past the task's 1000-step limit"):
        gym.make("maskdp/walker-walk-prompt-v0", horizon=1200)


def test_a_suite_with_a_nan_goal_is_refused_naming_the_file(tmp_path):
    from maskdp_envs.suite import BUNDLED_DIR, load_suite

    suite = load_suite(BUNDLED_DIR / "walker-walk-goal-s0.npz")
    suite.arrays["goal_obs"] = suite.arrays["goal_obs"].copy()
    suite.arrays["goal_obs"][3, 2] = np.nan
    with pytest.raises(ValueError, match=r"'goal_obs' holds NaN or inf \(entry 3\)"):
        suite.save(tmp_path / "bad.npz")
    from maskdp_envs.npz import write_npz

    path = write_npz(
        tmp_path / "bad.npz",
        {
            "meta": np.array(
                json.dumps({**suite.meta, "kind": "goal", "domain": "walker", "task": "walk", "format_version": 1})
            ),
            **suite.arrays,
        },
    )
    with pytest.raises(ValueError, match=r"bad.npz: suite array 'goal_obs' holds NaN"):
        load_suite(path)


def test_files_are_written_with_the_users_umask(tmp_path):
    old = os.umask(0o022)
    try:
        make_policy().save_pretrained(tmp_path / "ckpt")
    finally:
        os.umask(old)
    for p in (tmp_path / "ckpt").iterdir():
        assert p.stat().st_mode & 0o777 == 0o644, p


def test_a_physics_state_from_another_domain_is_refused_and_the_env_keeps_its_state():
    from maskdp_envs.base import DMControlEnv
    from maskdp_envs.suite import BUNDLED_DIR, load_suite

    cheetah, walker = DMControlEnv("cheetah", "run"), DMControlEnv("walker", "walk")
    walker_states = load_suite(BUNDLED_DIR / "walker-walk-goal-s0.npz").arrays["start_physics"]
    cheetah.reset(seed=0)
    before = cheetah.get_physics_state()
    # Named: always refused.
    with pytest.raises(ValueError, match="recorded in the 'walker' domain; this env is cheetah-run"):
        cheetah.reset(options={"physics": walker_states[0], "domain": "walker"})
    with pytest.raises(ValueError, match="give 'physics' with it"):
        cheetah.reset(options={"domain": "cheetah"})
    # Unnamed: refused where the model shows it impossible, and the simulator is untouched.
    refused = 0
    for state in walker_states[:40]:
        try:
            cheetah.set_physics_state(state)
        except ValueError as err:
            assert "not a plausible cheetah state" in str(err)
            assert np.array_equal(cheetah.get_physics_state(), before)
            refused += 1
        else:
            cheetah.set_physics_state(before)
    assert refused >= 10
    # The domain's own states all pass, named or not.
    for state in walker_states[:40]:
        walker.reset(options={"physics": state, "domain": "walker"})
    bad = walker_states[0].copy()
    bad[4] = 3.0  # right knee far outside [-2.62, 0]
    with pytest.raises(ValueError, match=r"joint 'right_knee' is at 3.000"):
        walker.set_physics_state(bad)
    with pytest.raises(ValueError, match="recorded in the 'cheetah' domain"):
        gym_goal_env("walker-walk").reset(
            options={"physics": walker_states[0], "domain": "cheetah", "goal": np.zeros(24), "budget": 10}
        )


def test_quadruped_quaternions_must_be_unit():
    from maskdp_envs.base import DMControlEnv

    env = DMControlEnv("quadruped", "walk")
    _, info = env.reset(seed=0)
    state = info["physics"].copy()
    state[3:7] *= 2.0
    with pytest.raises(ValueError, match="quaternion of norm 2.0000"):
        env.reset(options={"physics": state})


def gym_goal_env(task: str):
    import gymnasium as gym

    return gym.make(f"maskdp/{task}-goal-v0").unwrapped


def test_a_run_past_the_steps_asked_and_a_fresh_run_into_a_used_run_dir_are_refused(dataset, tmp_path):
    policy = make_policy()
    fit(policy, dataset, steps=4, run_dir=tmp_path, snapshot_at=(2,), **FAST)
    before = {p.name: p.read_bytes() for p in tmp_path.glob("checkpoint*")}
    again = make_policy()
    with pytest.raises(ValueError, match="is at step 4, past steps=2: nothing to train"):
        fit(again, dataset, steps=2, run_dir=tmp_path, **FAST)
    assert same_weights(again, make_policy())  # refused before the checkpoint was loaded into it
    with pytest.raises(ValueError, match="holds another run's checkpoints or snapshots; resume=False"):
        fit(make_policy(), dataset, steps=2, run_dir=tmp_path, resume=False, **FAST)
    assert {p.name: p.read_bytes() for p in tmp_path.glob("checkpoint*")} == before


def test_episodes_too_short_for_the_window_are_never_sampled_and_all_short_is_refused_up_front(dataset, tmp_path):
    episodes = [
        {"observation": s, "action": a, "reward": r}
        for s, a, r in zip(dataset.states, dataset.actions, dataset.rewards)
    ]
    short = {k: v[:11] for k, v in episodes[0].items()}  # 10 steps, under the tiny preset's window
    mixed = TrajectoryDataset([*episodes, short])
    with pytest.warns(UserWarning, match=r"1 of \d+ episodes are shorter than the 16-step window"):
        s, _ = mixed.sample(64, 16, np.random.default_rng(0))
    plain, _ = TrajectoryDataset(episodes).sample(64, 16, np.random.default_rng(0))
    np.testing.assert_array_equal(s, plain)  # the same draws as without the short episode
    with pytest.raises(ValueError, match="exceeds every episode .* at least 16 steps"):
        fit(make_policy(), TrajectoryDataset([short]), steps=2, run_dir=tmp_path / "r", **FAST)
    assert not (tmp_path / "r").exists()


def test_a_garbage_episode_file_is_named_without_numpys_pickle_advice(tmp_path):
    from maskdp_zoo.data import read_episode

    path = tmp_path / "episode_000001_1000.npz"
    path.write_bytes(b"not an archive at all" * 10)
    with pytest.raises(ValueError, match="not a readable .npz episode .*: it is not a zip archive$"):
        read_episode(path)
