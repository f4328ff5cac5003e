"""Policies load strictly, save/reload identically, act on every env kind, single or batched."""

from __future__ import annotations

import copy
import json

import gymnasium as gym
import numpy as np
import pytest
import torch
from safetensors.torch import load_file, save_file

import maskdp_zoo
from maskdp_zoo import GPT, GoalGPT, GoalMLP, MaskDP, preset
from maskdp_zoo.policies.queries import goal_batch, goal_query, history_room, pack_queries, prompt_query

WALKER = dict(obs_dim=24, action_dim=6, domain="walker")


def tiny(cls, **fields):
    torch.manual_seed(0)
    return cls(preset(cls.config_class().model_type, "tiny", **{**WALKER, **fields}))


def inpaint_queries(policy, queries, first_only=False):
    """The policy's inpainting of a list of queries, packed into one batch as acting packs them."""
    return policy._inpaint_batch(pack_queries(queries, policy.config.obs_dim, policy.config.action_dim), first_only)


def query_of(policy, state, goals, time_left, slack, history=()):
    """The policy's goal query: (query, current step, last goal's step)."""
    q = policy.goal_query(state, goals, time_left, slack, history)
    return q, q.first, q.end


def rollout(policy, env, index, vector=False):
    """Return (actions taken, final info) of one episode on a suite entry."""
    policy.reset()
    obs, info = env.reset(options={"index": index})
    actions, done = [], False
    while not done:
        a = policy.act(obs)
        actions.append(a)
        obs, r, term, trunc, info = env.step(a)
        done = term or trunc
    return np.stack(actions), info


@pytest.mark.parametrize(
    "cls,kinds",
    [
        (MaskDP, ["goal", "multigoal", "prompt"]),
        (GoalMLP, ["goal", "multigoal"]),
        (GoalGPT, ["goal", "multigoal"]),
        (GPT, ["prompt"]),
    ],
)
def test_policies_act_in_their_envs_and_batched_matches_single(cls, kinds, suite_paths):
    """A batch of 3 envs gets the actions that 3 single-env copies give on the same observations."""
    policy = tiny(cls)
    singles = [tiny(cls) for _ in range(3)]  # same seed, same weights
    for kind in kinds:
        path = suite_paths[("walker", "walk", kind)]
        env = gym.make(f"maskdp/walker-walk-{kind}-v0", suite=path)
        actions, info = rollout(policy, env, 0)
        assert np.all(np.abs(actions) <= 1) and actions.dtype == np.float32
        venv = gym.vector.SyncVectorEnv([lambda: gym.make(f"maskdp/walker-walk-{kind}-v0", suite=path)] * 3)
        venv.reset(seed=0)
        obs = {}
        for i, e in enumerate(venv.envs):  # three different entries, one per sub-env
            obs_i, _ = e.reset(options={"index": i})
            for k, v in obs_i.items():
                obs.setdefault(k, np.zeros((3,) + v.shape, v.dtype))[i] = v
        policy.reset()
        for p in singles:
            p.reset()
        state = None
        for t in range(15):
            a, state = policy.predict(obs, state, episode_start=np.full(3, t == 0))
            assert a.shape == (3, 6) and a.dtype == np.float32
            for i, p in enumerate(singles):
                np.testing.assert_allclose(a[i], p.act({k: v[i] for k, v in obs.items()}), atol=1e-5)
            obs, *_ = venv.step(a)


@pytest.mark.parametrize("mode", ["closed-loop", "open-loop"])
def test_maskdp_modes_plan_and_queue(mode, suite_paths):
    policy = tiny(MaskDP, mode=mode)
    env = gym.make("maskdp/walker-walk-goal-v0", suite=suite_paths[("walker", "walk", "goal")])
    actions, info = rollout(policy, env, 0)
    assert len(actions) == info["budget"] and np.isfinite(info["min_distance"])
    if mode == "open-loop":  # the first plan is executed as planned
        obs, info0 = env.reset(options={"index": 0})
        q = query_of(policy, obs["observation"], [obs["desired_goal"]], obs["time_left"], 0)[0]
        plan = policy.inpaint(q.states, q.actions, q.state_mask, q.action_mask)[1]
        np.testing.assert_allclose(actions[: len(plan) - 1], plan[:-1], atol=1e-5)


@pytest.mark.parametrize("kind", ["goal", "multigoal", "prompt"])
def test_closed_loop_reads_only_the_next_action_and_gets_the_full_inpaintings(kind, suite_paths):
    """Closed loop decodes only the executed action's token in the decoder's last block; over a
    batched rollout with the bundled weights, that action equals the full inpainting's."""
    policy = maskdp_zoo.from_pretrained("maskdp-walker")
    path = suite_paths[("walker", "walk", kind)]
    venv = gym.vector.SyncVectorEnv([lambda: gym.make(f"maskdp/walker-walk-{kind}-v0", suite=path)] * 4)
    obs, _ = venv.reset(seed=0)
    policy.reset()
    worst = 0.0
    for t in range(12):
        ref = copy.deepcopy(policy)  # its queries now, leaving the acting policy's memory as it is
        if t == 0:
            ref.reset()
        memories = [ref._memory_of(i, float(obs["time_left"][i].max())) for i in range(4)]
        queries = [ref._query(kind, obs, i, memories[i]) for i in range(4)]
        fast = inpaint_queries(ref, queries, first_only=True)
        full = [plan[q.first] for q, plan in zip(queries, inpaint_queries(ref, queries))]
        worst = max(worst, max(float(np.abs(a - b).max()) for a, b in zip(fast, full)))
        actions, _ = policy.predict(obs, None, episode_start=np.full(4, t == 0))
        np.testing.assert_array_equal(actions, np.stack(fast))  # what act executes
        obs, *_ = venv.step(actions)
    assert worst < 1e-5, worst


def test_inpaint_keeps_known_tokens_and_interpolates_long_queries():
    policy = tiny(MaskDP)
    rng = np.random.default_rng(0)
    T = 40  # longer than the trained context (16): the positional table is interpolated
    states, actions = rng.normal(size=(T, 24)).astype(np.float32), rng.uniform(-1, 1, (T, 6)).astype(np.float32)
    sm, am = np.zeros(T, bool), np.zeros(T, bool)
    sm[[0, 10, 39]] = True
    am[:3] = True
    s, a = policy.inpaint(states, actions, sm, am)
    assert s.shape == (T, 24) and a.shape == (T, 6)
    np.testing.assert_array_equal(s[sm], states[sm])
    np.testing.assert_array_equal(a[am], actions[am])
    assert not np.allclose(s[~sm], 0)
    with pytest.raises(ValueError, match="at least one known"):
        policy.inpaint(states, actions, np.zeros(T, bool), np.zeros(T, bool))
    with pytest.raises(ValueError, match=r"states \[B, T, 24\]"):
        policy.inpaint(states[:, :5], actions, sm, am)
    with pytest.raises(ValueError, match="known states lie more than 1e"):
        policy.inpaint(np.where(sm[:, None], 1e20, states).astype(np.float32), actions, sm, am)
    with pytest.raises(ValueError, match=r"known actions lie outside the action space \[-1, 1\]"):
        policy.inpaint(states, actions * 50, sm, am)


def test_inpaint_rows_of_other_lengths_get_what_each_gets_alone():
    """Padded past the trained context or not, each row is inpainted as if it ran alone, and what
    lies past a row's length is neither read nor allowed to hide that nothing is known in it."""
    policy = tiny(MaskDP)  # context 16
    rng = np.random.default_rng(1)
    T, lengths = 24, np.array([10, 14])
    states, actions = rng.normal(size=(2, T, 24)).astype(np.float32), rng.uniform(-1, 1, (2, T, 6)).astype(np.float32)
    sm, am = np.zeros((2, T), bool), np.zeros((2, T), bool)
    sm[:, [0, 8]] = True
    sm[0, 20] = True  # past row 0's length: must not count
    _, a = policy.inpaint(states, actions, sm, am, length=lengths)
    for r, n in enumerate(lengths):
        _, alone = policy.inpaint(states[r, :n], actions[r, :n], sm[r, :n], am[r, :n])
        np.testing.assert_allclose(a[r, :n], alone, atol=1e-5)
    only_past = np.zeros((2, T), bool)
    only_past[:, 20] = True
    with pytest.raises(ValueError, match=r"at least one known state or action \(within its length\)"):
        policy.inpaint(states, actions, only_past, am, length=lengths)
    for bad in ([0, 3], [3, 99], [3], 3.5):
        with pytest.raises(ValueError, match="length"):
            policy.inpaint(states, actions, sm, am, length=bad)


def test_reset_takes_env_indices_or_a_bool_mask():
    policy = tiny(MaskDP)
    for i in range(3):
        policy._memory_of(i, None)
    policy.reset(np.array([False, False, True]))  # the envs that just finished
    assert sorted(policy._memory) == [0, 1]
    policy.reset([0])
    assert sorted(policy._memory) == [1]
    for bad in (-1, [0.5], "a"):
        with pytest.raises(ValueError, match="env_ids must be env indices"):
            policy.reset(bad)


def test_maskdp_prompted_with_no_steps_continues_from_the_current_state():
    policy = tiny(MaskDP)
    obs = {
        "observation": np.zeros(24, np.float32),
        "prompt_observations": np.zeros((0, 24), np.float32),
        "prompt_actions": np.zeros((0, 6), np.float32),
        "time_left": np.array([60.0], np.float32),
    }
    assert policy.act(obs).shape == (6,)


@pytest.mark.parametrize("cls", [MaskDP, GoalMLP, GoalGPT, GPT])
def test_save_then_reload_by_path_and_bundled_name_acts_identically(cls, tmp_path, monkeypatch, suite_paths):
    policy = tiny(cls)
    kind = "prompt" if cls is GPT else "goal"
    name = f"{policy.config.model_type}-walker-test"
    policy.save_pretrained(tmp_path / name)
    files = sorted(p.name for p in (tmp_path / name).iterdir())
    assert files == ["README.md", "config.json", "model.safetensors", "sha256.json"]
    assert json.loads((tmp_path / name / "config.json").read_text())["model_type"] == policy.config.model_type
    monkeypatch.setenv("MASKDP_ZOO_CHECKPOINTS", str(tmp_path))
    by_path = cls.from_pretrained(tmp_path / name)
    by_name = maskdp_zoo.from_pretrained(name)
    assert type(by_name) is cls
    assert name in [m["name"] for m in maskdp_zoo.list_models()]
    env = gym.make(f"maskdp/walker-walk-{kind}-v0", suite=suite_paths[("walker", "walk", kind)])
    ref = rollout(policy, env, 1)[0]
    np.testing.assert_array_equal(rollout(by_path, env, 1)[0], ref)
    np.testing.assert_array_equal(rollout(by_name, env, 1)[0], ref)


def test_overrides_and_fp16_storage(tmp_path):
    policy = tiny(MaskDP)
    policy.save_pretrained(tmp_path / "m")
    assert MaskDP.from_pretrained(tmp_path / "m", mode="open-loop").mode == "open-loop"
    with pytest.raises(ValueError, match="unknown override"):
        MaskDP.from_pretrained(tmp_path / "m", colour="red")
    policy.save_dtype = torch.float16
    policy.save_pretrained(tmp_path / "half")
    assert load_file(str(tmp_path / "half" / "model.safetensors"))["model.state_embed.weight"].dtype == torch.float16
    back = MaskDP.from_pretrained(tmp_path / "half")
    assert back.model.state_embed.weight.dtype == torch.float32
    torch.testing.assert_close(back.model.state_embed.weight, policy.model.state_embed.weight, atol=1e-3, rtol=1e-3)


def test_strict_loading_errors(tmp_path, monkeypatch):
    from maskdp_zoo.hub import write_manifest

    policy = tiny(MaskDP)
    policy.save_pretrained(tmp_path / "m")
    weights = load_file(str(tmp_path / "m" / "model.safetensors"))
    # missing and unexpected weights
    extra = dict(weights, **{"model.bogus": torch.zeros(3)})
    del extra["model.mask_token"]
    save_file(extra, str(tmp_path / "m" / "model.safetensors"))
    write_manifest(tmp_path / "m")  # a consistent checkpoint of the wrong layout: strict loading must catch it
    with pytest.raises(
        ValueError, match=r"missing weights \['model.mask_token'\].*unexpected weights \['model.bogus'\]"
    ):
        MaskDP.from_pretrained(tmp_path / "m")
    # a config of another class
    with pytest.raises(ValueError, match="model_type 'maskdp'; expected 'goal-gpt'"):
        GoalGPT.from_pretrained(tmp_path / "m")
    # corrupt / truncated weights
    policy.save_pretrained(tmp_path / "c")
    raw = (tmp_path / "c" / "model.safetensors").read_bytes()
    (tmp_path / "c" / "model.safetensors").write_bytes(raw[: len(raw) // 2])
    with pytest.raises(ValueError, match="corrupt or truncated"):
        MaskDP.from_pretrained(tmp_path / "c")
    # shapes that don't match the config
    cfg = json.loads((tmp_path / "c" / "config.json").read_text())
    policy.save_pretrained(tmp_path / "s")
    (tmp_path / "s" / "config.json").write_text(json.dumps(dict(cfg, width=64)))
    write_manifest(tmp_path / "s")
    with pytest.raises(ValueError, match="wrong shape"):
        MaskDP.from_pretrained(tmp_path / "s")
    # an unknown name while offline lists what is available
    monkeypatch.setenv("MASKDP_ZOO_CHECKPOINTS", str(tmp_path))
    monkeypatch.setattr("huggingface_hub.constants.HF_HUB_OFFLINE", True)
    with pytest.raises(
        ValueError, match=r"unknown model 'org/no-such-model'.*offline.*Available bundled models: .*m, s"
    ):
        maskdp_zoo.from_pretrained("org/no-such-model")
    with pytest.raises(ValueError, match=r"unknown model 'maskdp-nowhere'.*Available bundled models"):
        maskdp_zoo.from_pretrained("maskdp-nowhere")


def test_bad_observations_get_clear_errors(suite_paths):
    policy = tiny(MaskDP)
    env = gym.make("maskdp/quadruped-walk-goal-v0", suite=suite_paths[("quadruped", "walk", "goal")])
    obs, _ = env.reset(seed=0)
    with pytest.raises(ValueError, match=r"shape \(78,\).*walker.*expects \(24,\)"):
        policy.act(obs)
    with pytest.raises(ValueError, match="checkpoint was trained on walker"):
        policy.check_env(env)
    walker = gym.make("maskdp/walker-walk-goal-v0", suite=suite_paths[("walker", "walk", "goal")])
    policy.check_env(walker)
    with pytest.raises(ValueError, match="this env's are flat"):
        policy.check_env(gym.make("maskdp/walker-walk-v0"))
    with pytest.raises(ValueError, match=r"GPT acts in \['prompt'\] envs, not in a goal env"):
        tiny(GPT).check_env(walker)
    obs, _ = walker.reset(seed=0)
    obs["observation"][3] = np.nan
    with pytest.raises(ValueError, match="NaN"):
        policy.act(obs)
    with pytest.raises(ValueError, match="Dict observations"):
        policy.act(np.zeros(24, np.float32))
    gpt = tiny(GPT)
    with pytest.raises(ValueError, match=r"GPT acts in \['prompt'\] envs.*goal env"):
        gpt.act(walker.reset(seed=0)[0])


def test_hub_repo_id_is_read_from_the_local_cache_offline(tmp_path, monkeypatch):
    """`org/name` resolves through huggingface_hub's cache layout, without any network."""
    policy = tiny(GoalMLP)
    commit = "0" * 40
    repo = tmp_path / "hub" / "models--someorg--goal-mlp-walker"
    policy.save_pretrained(repo / "snapshots" / commit)
    (repo / "refs").mkdir(parents=True)
    (repo / "refs" / "main").write_text(commit)
    monkeypatch.setattr("huggingface_hub.constants.HF_HUB_OFFLINE", True)
    loaded = maskdp_zoo.from_pretrained("someorg/goal-mlp-walker", cache_dir=str(tmp_path / "hub"))
    assert type(loaded) is GoalMLP
    for a, b in zip(loaded.parameters(), policy.parameters()):
        assert torch.equal(a, b)


def test_random_masking_keeps_states_and_actions_independently():
    model = tiny(MaskDP).model
    visible = model.random_masking(256, 16, np.random.default_rng(0))  # [B, 2T]
    states, actions = visible[:, 0::2], visible[:, 1::2]
    assert visible.shape == (256, 32) and states.sum(1).min() >= 1 and actions.sum(1).min() >= 1
    assert torch.equal(states.sum(1), actions.sum(1))  # same ratio for both ...
    assert not torch.equal(states, actions)  # ... but drawn independently
    assert len(set(states.sum(1).tolist())) == 1  # one ratio per batch
    rng = np.random.default_rng(1)
    counts = {int(model.random_masking(4, 16, rng)[0, 0::2].sum()) for _ in range(200)}
    assert counts == {max(1, round(16 * (1 - r))) for r in (0.15, 0.35, 0.55, 0.75, 0.95)}


def test_multigoal_window_keeps_queries_inside_the_context(suite_paths):
    env = gym.make("maskdp/walker-walk-multigoal-v0", suite=suite_paths[("walker", "walk", "multigoal")])
    obs, _ = env.reset(options={"index": 0})
    full = tiny(MaskDP)  # context 16
    q, _, last = query_of(full, obs["observation"], obs["goals"], obs["time_left"], 0)
    assert last == 65 and q.state_mask.sum() == 6  # start + 5 goals, interpolated positions
    window = tiny(MaskDP, long_queries="window")
    q, _, last = query_of(window, obs["observation"], obs["goals"], obs["time_left"], 0)
    assert last == 17 and q.state_mask.sum() == 2  # no goal fits in 16 steps: the first is kept alone
    wide = tiny(MaskDP, long_queries="window", context=32)
    q, _, last = query_of(wide, obs["observation"], obs["goals"], obs["time_left"], 0)
    assert last == 29 and q.state_mask.sum() == 3  # goals at 17 and 29 fit, 41.. wait their turn
    actions, info = rollout(window, env, 0)
    assert len(actions) == 65 and np.all(np.isfinite(info["min_distances"]))
    with pytest.raises(ValueError, match="long_queries"):
        tiny(MaskDP, long_queries="stretch")
    actions, info = rollout(tiny(MaskDP, long_queries="window", multigoal_slack=5), env, 0)  # runs past the last goal
    assert len(actions) == 65 and np.all(np.isfinite(info["min_distances"]))


@pytest.mark.parametrize("cls", [MaskDP, GoalMLP, GoalGPT])
def test_multigoal_slack_moves_on_once_a_goal_is_due(cls, suite_paths):
    deadlines = np.array([17, 29, 41, 53, 65], np.float32)  # the protocol's offsets + 5
    at = lambda t, slack: tiny(cls, multigoal_slack=slack).pursued_goal(np.maximum(deadlines - t, 0))  # noqa: E731
    assert [at(t, 0) for t in (0, 12, 16, 17, 29, 64)] == [0, 0, 0, 1, 2, 4]  # slack 0: the env's desired_goal
    assert [at(t, 5) for t in (0, 11, 12, 16, 17, 47, 48, 60, 64)] == [0, 0, 1, 1, 1, 3, 4, 4, 4]  # due at 12, 24, ..
    # the goal a baseline conditions on / the goals MaskDP's query holds follow that index
    env = gym.make("maskdp/walker-walk-multigoal-v0", suite=suite_paths[("walker", "walk", "multigoal")])
    obs, _ = env.reset(options={"index": 0})
    for _ in range(12):
        obs, *_ = env.step(np.zeros(6, np.float32))
    assert np.array_equal(obs["desired_goal"], obs["goals"][0])  # goal 1's deadline (17) is still ahead
    policy = (
        tiny(cls, multigoal_slack=5, long_queries="window", context=32)
        if cls is MaskDP
        else tiny(cls, multigoal_slack=5)
    )
    batch = {k: np.asarray(v, np.float32)[None] for k, v in obs.items()}
    if cls is MaskDP:
        k = policy.pursued_goal(obs["time_left"])
        q, _, last = query_of(policy, obs["observation"], obs["goals"][k:], obs["time_left"][k:], 5)
        assert k == 1 and last == 24 and q.state_mask.sum() == 3  # goals 2 and 3 (due at 24, 36) fit in 32
        assert np.array_equal(q.states[12], obs["goals"][1]) and np.array_equal(q.states[24], obs["goals"][2])
    else:
        from maskdp_zoo.policies.baselines import current_goals

        assert np.array_equal(current_goals(policy, batch, "multigoal")[0], obs["goals"][1])
    actions, info = rollout(policy, env, 0)
    assert len(actions) == 65 and np.all(np.isfinite(info["min_distances"]))
    with pytest.raises(ValueError, match="multigoal_slack"):
        tiny(cls, multigoal_slack=-1)


def test_goal_slack_and_query_window_shape_the_goal_query(suite_paths):
    env = gym.make("maskdp/walker-walk-goal-v0", suite=suite_paths[("walker", "walk", "goal")])
    obs, _ = env.reset(options={"index": 0})
    budget = int(obs["time_left"][0])
    q, _, last = query_of(tiny(MaskDP), obs["observation"], [obs["desired_goal"]], obs["time_left"], 0)
    assert last == budget and len(q.state_mask) == budget + 1 and q.state_mask[[0, budget]].all()
    slack = tiny(MaskDP, goal_slack=3)
    q, _, last = query_of(slack, obs["observation"], [obs["desired_goal"]], obs["time_left"], 3)
    assert last == budget - 3 and np.array_equal(q.states[last], obs["desired_goal"])
    ctx = tiny(MaskDP, query_window="context", context=32)
    q, _, last = query_of(ctx, obs["observation"], [obs["desired_goal"]], obs["time_left"], 0)
    assert last == budget and len(q.state_mask) == 32 and q.state_mask.sum() == 2  # the rest is masked
    actions, info = rollout(ctx, env, 0)
    assert len(actions) == info["budget"] and np.isfinite(info["min_distance"])
    with pytest.raises(ValueError, match="query_window"):
        tiny(MaskDP, query_window="full")


def test_positions_are_one_per_token_and_interpolate_past_the_context():
    model = tiny(MaskDP).model
    pt = model.positions(10)
    assert pt.shape == (10, 32) and not torch.equal(pt[0], pt[1])
    assert model.positions(80).shape == (80, 32)  # beyond the context (16 steps): interpolated


def test_masked_loss_scores_only_masked_tokens():
    total, masked = tiny(MaskDP).model, tiny(MaskDP, loss="masked").model
    rng = np.random.default_rng(0)
    s, a = torch.randn(4, 16, 24), torch.rand(4, 16, 6) * 2 - 1
    visible = total.random_masking(4, 16, rng)
    ps, pa = torch.randn(4, 16, 24), torch.rand(4, 16, 6) * 2 - 1
    ps2, pa2 = ps.clone(), pa.clone()  # change the predictions at visible tokens only
    ps2[visible[:, 0::2]] += 5.0
    pa2[visible[:, 1::2]] -= 5.0
    loss_t, _ = total.forward_loss(s, a, ps, pa, visible)
    loss_t2, _ = total.forward_loss(s, a, ps2, pa2, visible)
    loss_m, logs = masked.forward_loss(s, a, ps, pa, visible)
    loss_m2, _ = masked.forward_loss(s, a, ps2, pa2, visible)
    assert loss_t2 > loss_t and torch.allclose(loss_m, loss_m2)
    assert torch.allclose(loss_t, ((ps - s) ** 2).mean() + ((pa - a) ** 2).mean())
    assert set(logs) == {"loss", "state_loss", "action_loss"}
    with pytest.raises(ValueError, match="loss"):
        tiny(MaskDP, loss="l1")


def test_configs_are_validated_where_they_are_defined():
    from maskdp_zoo.models.configs import ActingConfig, MaskDPConfig

    with pytest.raises(ValueError, match="mode must be one of"):
        ActingConfig(mode="sideways")
    with pytest.raises(ValueError, match="goal_history counts steps"):
        ActingConfig(goal_history=-1)
    with pytest.raises(ValueError, match="config field 'goal_slack' of acting must be int"):
        ActingConfig(goal_slack="3")
    with pytest.raises(ValueError, match="width 30 must be a multiple of heads 4"):
        MaskDPConfig(width=30)
    with pytest.raises(ValueError, match="mask_ratios must be fractions"):
        MaskDPConfig(mask_ratios=(0.5, 1.0))
    with pytest.raises(ValueError, match="encoder_depth must be >= 1"):
        MaskDPConfig(encoder_depth=0)
    config = preset("maskdp", "tiny", obs_dim=24, action_dim=6, goal_history=4)
    assert config.acting.goal_history == 4
    assert type(config).from_dict(config.to_dict(), require_all=True) == config  # JSON round trip
    with pytest.raises(ValueError, match="not acting fields"):
        config.replace_acting(width=8)


def test_goal_history_shows_the_episodes_last_steps_before_the_current_state(suite_paths):
    env = gym.make("maskdp/walker-walk-goal-v0", suite=suite_paths[("walker", "walk", "goal")])
    policy = tiny(MaskDP, goal_history=4, query_window="context", context=32)
    obs, _ = env.reset(options={"index": 0})
    seen = []
    for _ in range(6):  # six steps: the history holds the last four (state, action) pairs
        a = policy.act(obs)
        seen.append((obs["observation"], a))
        obs, *_ = env.step(a)
    mem = policy._memory[0]
    pairs = list(zip(mem.states, mem.actions))
    assert len(pairs) == 4
    assert all(np.array_equal(s, hs) and np.array_equal(a, ha) for (s, a), (hs, ha) in zip(seen[-4:], pairs))
    q, h, last = query_of(policy, obs["observation"], [obs["desired_goal"]], obs["time_left"], 0, tuple(pairs))
    assert h == 4 and last == 4 + int(obs["time_left"][0]) and len(q.state_mask) == 32
    assert q.state_mask[:5].all() and q.action_mask[:4].all() and not q.action_mask[4:].any()
    assert np.array_equal(q.states[4], obs["observation"]) and np.array_equal(q.states[last], obs["desired_goal"])
    # the history makes room for the goal: never pushes it out of the context
    assert history_room(32, np.array([29.0], np.float32)) == 1
    assert history_room(32, np.array([31.0], np.float32)) == 0
    obs, _ = env.reset(options={"index": 1})  # a new episode starts with no history
    policy.act(obs)
    assert len(policy._memory[0].states) == 1
    actions, info = rollout(policy, env, 0)
    assert len(actions) == info["budget"] and np.isfinite(info["min_distance"])
    with pytest.raises(ValueError, match="goal_history"):
        tiny(MaskDP, goal_history=-1)


def test_query_builders_are_pure_functions_of_what_the_env_shows():
    state, goals = np.full(3, 1.0, np.float32), [np.full(3, 2.0, np.float32), np.full(3, 3.0, np.float32)]
    q = goal_query(state, goals, [4, 6], action_dim=2, slack=1, context=8)
    assert (q.first, q.end, len(q)) == (0, 5, 6)  # goals due 1 step early: at steps 3 and 5
    assert q.state_mask.tolist() == [True, False, False, True, False, True] and not q.action_mask.any()
    assert q.states[3].tolist() == [2.0] * 3 and q.states[5].tolist() == [3.0] * 3
    window = goal_query(state, goals, [4, 12], action_dim=2, slack=0, context=8, long_queries="window")
    assert (window.end, window.state_mask.sum()) == (4, 2)  # the second goal (step 12) waits its turn
    padded = goal_query(state, goals[:1], [3], action_dim=2, slack=0, context=8, query_window="context")
    assert len(padded) == 8 and padded.state_mask.sum() == 2
    history = ((np.zeros(3, np.float32), np.ones(2, np.float32)),)
    shown = goal_query(state, goals[:1], [3], action_dim=2, slack=0, context=8, history=history)
    assert (shown.first, shown.end) == (1, 4) and shown.action_mask.tolist() == [True, False, False, False, False]
    p = prompt_query(state, np.zeros((2, 3)), np.ones((2, 2)), 100.0, context=8, action_dim=2)
    assert (p.first, p.end, len(p)) == (2, 8, 8) and p.state_mask[:3].all() and not p.state_mask[3:].any()
    assert (
        prompt_query(state, np.zeros((2, 3)), np.ones((2, 2)), 1.0, context=8, action_dim=2).end == 4
    )  # the episode ends
    before = state.copy()
    goal_query(state, goals, [4, 6], action_dim=2, slack=0, context=8)
    assert np.array_equal(state, before)  # inputs are not changed


def test_queries_of_mixed_lengths_batch_as_if_run_alone(suite_paths):
    policy = tiny(MaskDP)  # context 16: the 40-step query below is interpolated
    rng = np.random.default_rng(0)
    queries = [policy.goal_query(rng.normal(size=24), [rng.normal(size=24)], [t], 0) for t in (5, 15, 40, 40, 23)]
    together = inpaint_queries(policy, queries)
    for q, plan in zip(queries, together):
        np.testing.assert_allclose(plan, inpaint_queries(policy, [q])[0], rtol=0, atol=1e-6)
        assert len(plan) == len(q)
    # equal lengths batch without a padding mask; the next-action path agrees with each alone
    assert pack_queries(queries[2:4], 24, policy.config.action_dim).lengths is None
    assert pack_queries(queries, 24, policy.config.action_dim).lengths.tolist() == [len(q) for q in queries]
    for batch in (queries[2:4], queries):
        for q, action in zip(batch, inpaint_queries(policy, batch, first_only=True)):
            np.testing.assert_allclose(action, inpaint_queries(policy, [q], first_only=True)[0], rtol=0, atol=1e-6)


@pytest.mark.parametrize("long_queries", ["interpolate", "window"])
@pytest.mark.parametrize("query_window", ["plan", "context"])
def test_a_goal_batch_is_the_goal_queries_packed(long_queries, query_window):
    """`goal_batch` writes N goal queries straight into one batch: the arrays, lengths, first
    and end steps that packing the N `goal_query`s gives, over mixed histories (none, short,
    long), goal counts and deadlines past the context."""
    rng = np.random.default_rng(0)
    D, A, context = 5, 2, 12
    envs = []
    for h, deadlines in [(0, [3]), (2, [4, 9]), (0, [30]), (5, [1, 2, 15]), (3, [6])]:
        shown = (list(rng.normal(size=(h, D)).astype(np.float32)), list(rng.uniform(-1, 1, (h, A)).astype(np.float32)))
        envs.append((rng.normal(size=D).astype(np.float32), rng.normal(size=(len(deadlines), D)), deadlines, shown))
    fields = dict(action_dim=A, slack=1, context=context, long_queries=long_queries, query_window=query_window)
    queries = [goal_query(s, g, tl, history=tuple(zip(*shown)), **fields) for s, g, tl, shown in envs]
    states, goals, deadlines, shown = zip(*envs)
    for rows in ([0, 1, 2, 3, 4], [0, 4], [1, 3]):
        want = pack_queries([queries[r] for r in rows], D, A)
        got = goal_batch(
            np.stack([states[r] for r in rows]),
            [goals[r] for r in rows],
            [deadlines[r] for r in rows],
            [shown[r] for r in rows],
            **fields,
        )
        for a, b in zip(got.inputs()[:4], want.inputs()[:4]):
            assert a.dtype == b.dtype and np.array_equal(a, b)
        assert (got.lengths is None) == (want.lengths is None)
        if want.lengths is not None:
            assert got.lengths.tolist() == want.lengths.tolist()
        assert got.first.tolist() == want.first.tolist() and got.end.tolist() == want.end.tolist()


@pytest.mark.parametrize("decoder_depth", [1, 2])
def test_the_masked_loss_decodes_only_the_masked_tokens_to_the_same_loss_and_gradients(decoder_depth):
    """`training_loss` with loss="masked" runs the decoder's last block and the heads on the
    hidden tokens only; loss, logs and every gradient match decoding every token and scoring
    with `forward_loss`."""
    policy = tiny(MaskDP, loss="masked", decoder_depth=decoder_depth)
    model = policy.model
    rng = np.random.default_rng(1)
    T = policy.config.context
    for _ in range(3):
        s, a = torch.randn(4, T, 24), torch.rand(4, T, 6) * 2 - 1
        visible = model.random_masking(4, T, rng)
        fast, fast_logs = model.training_loss(s, a, visible)
        full, full_logs = model.forward_loss(s, a, *model(s, a, visible), visible)
        torch.testing.assert_close(fast, full)
        assert fast_logs == pytest.approx(full_logs, rel=1e-5)
        params = [p for p in model.parameters() if p.requires_grad]
        for g_fast, g_full in zip(torch.autograd.grad(fast, params), torch.autograd.grad(full, params)):
            torch.testing.assert_close(g_fast, g_full, atol=1e-6, rtol=1e-4)
    with pytest.raises(ValueError, match="mask ratio is a fraction"):
        model.random_masking(4, T, rng, ratio=1.0)
    uneven = visible.clone()
    uneven[0, 0::2] = True  # row 0 hides no state: the rows differ, so every token is decoded
    torch.testing.assert_close(
        model.training_loss(s, a, uneven)[0], model.forward_loss(s, a, *model(s, a, uneven), uneven)[0]
    )


def test_acting_runs_in_inference_mode_with_the_bits_of_no_grad_and_leaves_training_intact(monkeypatch):
    """`act` runs in torch's inference mode (less bookkeeping per op than no_grad), with the
    states standardised in numpy: its action is the no_grad model call's on torch-standardised
    states, bit for bit, and the policy trains afterwards as before."""
    from maskdp_zoo.data.dataset import Stats

    policy = tiny(MaskDP)
    stats = np.random.default_rng(1).normal(size=(2, 24)).astype(np.float32)
    policy.set_normalization(Stats(mean=stats[0], std=np.exp(stats[1])))
    modes, inpaint = [], policy.model.inpaint
    monkeypatch.setattr(
        policy.model, "inpaint", lambda *a, **k: modes.append(torch.is_inference_mode_enabled()) or inpaint(*a, **k)
    )
    rng = np.random.default_rng(0)
    obs = {
        "observation": rng.normal(size=24).astype(np.float32),
        "desired_goal": rng.normal(size=24).astype(np.float32),
        "achieved_goal": rng.normal(size=24).astype(np.float32),
        "time_left": np.array([9.0], np.float32),
    }
    q = policy._query("goal", {k: v[None] for k, v in obs.items()}, 0, policy._memory_of(0, None))
    policy.reset()
    action = policy.act(obs, kind="goal")
    with torch.no_grad():
        s = policy.normalize(torch.from_numpy(q.states)[None])
        masks = torch.from_numpy(q.state_mask)[None], torch.from_numpy(q.action_mask)[None]
        _, want = policy.model.inpaint(s, torch.from_numpy(q.actions)[None], *masks, None, torch.tensor([q.first]))
    assert np.array_equal(action, want[0].numpy()) and modes == [True, False]
    assert torch.equal(policy.normalized(q.states), policy.normalize(torch.from_numpy(q.states)))
    T = policy.config.context
    batch = {
        "states": torch.randn(4, T, 24),
        "actions": torch.rand(4, T, 6) * 2 - 1,
        "visible": policy.model.random_masking(4, T, rng),
    }
    loss, _ = policy(batch)
    loss.backward()
    assert all(p.grad is not None and torch.isfinite(p.grad).all() for p in policy.parameters() if p.requires_grad)
