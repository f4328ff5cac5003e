"""Offline RL finetuning (OfflineTD3): trunks from pretrained checkpoints, the windows it
trains on, the TD3 step through `fit`, and acting in the plain task envs."""

import shutil

import numpy as np
import pytest
import torch

from maskdp_envs import kernels
from maskdp_zoo import OfflineTD3, OfflineTD3Config, TrajectoryDataset
from maskdp_zoo.policies import MaskDP, from_pretrained


def counting_dataset(lengths=(5, 7), D=24, A=6):
    """Episodes whose state row i holds (episode, i) and action row i holds i / 100, so every
    window can be read back."""
    episodes = []
    for e, L in enumerate(lengths):
        s = np.zeros((L + 1, D), np.float32)
        s[:, 0], s[:, 1] = e, np.arange(L + 1)
        a = np.zeros((L + 1, A), np.float32)
        a[:, 0] = np.arange(L + 1) / 100
        r = (np.arange(L + 1, dtype=np.float32) + 100 * e)[:, None]
        episodes.append({"observation": s, "action": a, "reward": r})
    return TrajectoryDataset(episodes)


def scratch(**fields):
    fields = {"width": 32, "depth": 1, "heads": 2, "context": 3, **fields}
    return OfflineTD3.from_source(None, "walk", domain="walker", **fields)


def test_windows_end_at_the_transition_are_right_padded_and_carry_the_next_reward():
    ds = counting_dataset()
    batch = scratch().sample_batch(ds, 256, np.random.default_rng(0))
    for b in range(256):
        s, a, n = batch["states"][b], batch["actions"][b], int(batch["lengths"][b])
        e, t = int(s[n - 1, 0]), int(s[n - 1, 1])  # the window's last state is s_t of episode e
        assert n == min(t + 1, 3)
        assert s[:n, 1].tolist() == list(range(t - n + 1, t + 1)) and (s[n:] == 0).all()
        assert a[:n, 0].tolist() == pytest.approx([(k + 1) / 100 for k in range(t - n + 1, t + 1)])  # a_k led from s_k
        assert float(batch["reward"][b]) == t + 1 + 100 * e
        s2, a2, n2 = batch["next_states"][b], batch["next_actions"][b], int(batch["next_lengths"][b])
        assert n2 == min(t + 2, 3) and s2[n2 - 1, 1] == t + 1 and (s2[:n2, 0] == e).all()
        assert (a2[n2 - 1 :] == 0).all()  # the target actor fills the last action
    ends = {
        (
            int(batch["states"][b, int(batch["lengths"][b]) - 1, 0]),
            int(batch["states"][b, int(batch["lengths"][b]) - 1, 1]),
        )
        for b in range(256)
    }
    assert (0, 4) in ends and (1, 6) in ends and (0, 0) in ends  # every transition, first and last, is drawn


def test_trunks_start_from_the_pretrained_encoder_and_heads_and_targets_are_fresh():
    src = MaskDP.from_pretrained("maskdp-walker")
    p = OfflineTD3.from_source("maskdp-walker", "walk")
    assert (p.config.init, p.config.width, p.config.depth) == ("maskdp", src.config.width, src.config.encoder_depth)
    for trunk in (p.actor.trunk, p.critic.trunk, p.actor_target.trunk, p.critic_target.trunk):
        for (k, v), (_, w) in zip(trunk.transformer.state_dict().items(), src.model.encoder.state_dict().items()):
            torch.testing.assert_close(v, w, rtol=0, atol=0, msg=k)
        torch.testing.assert_close(trunk.state_embed.weight, src.model.state_embed.weight, rtol=0, atol=0)
    torch.testing.assert_close(p.state_std, src.state_std, rtol=0, atol=0)
    g = OfflineTD3.from_source("gpt-walker", "walk")
    assert g.config.init == "gpt" and g.config.depth == from_pretrained("gpt-walker").config.depth


def test_the_actor_only_variant_leaves_the_critic_trunk_at_random():
    src = MaskDP.from_pretrained("maskdp-walker")
    encoder = src.model.encoder.state_dict()
    p = OfflineTD3.from_source("maskdp-walker", "walk", pretrained="actor")
    assert p.config.pretrained == "actor"
    for trunk, copied in ((p.actor.trunk, True), (p.actor_target.trunk, True), (p.critic.trunk, False)):
        same = [torch.equal(v, encoder[k]) for k, v in trunk.transformer.state_dict().items() if v.dim() == 2]
        assert all(same) if copied else not any(same)
    torch.testing.assert_close(p.critic_target.trunk.state_embed.weight, p.critic.trunk.state_embed.weight)
    with pytest.raises(ValueError, match="pretrained must be one of"):
        OfflineTD3.from_source("maskdp-walker", "walk", pretrained="critic")


def test_the_decoder_actor_variant_pretrains_the_actor_trunk_only():
    from maskdp_zoo.zoo.finetune import make_policy

    src = MaskDP.from_pretrained("maskdp-walker")
    p = make_policy("maskdp-decoder-actor", "walker", "walk")
    assert (p.config.pretrained, p.config.decoder_blocks) == ("actor", src.config.decoder_depth)
    decoder = src.model.decoder.state_dict()
    for trunk, copied in ((p.actor.trunk, True), (p.actor_target.trunk, True), (p.critic.trunk, False)):
        assert trunk.decoder is not None
        same = [torch.equal(v, decoder[k]) for k, v in trunk.decoder.state_dict().items() if v.dim() == 2]
        assert all(same) if copied else not any(same)


def assert_trunks_copy(p, src, net, near_net):
    """Both trunks hold `net`'s weights (and `src`'s state scaling), and `net` is another model
    than `near_net`, its near-expert counterpart."""
    for trunk in (p.actor.trunk, p.critic.trunk):
        for k, v in net.state_dict().items():
            assert torch.equal(trunk.transformer.state_dict()[k], v)
            if v.dim() == 2:
                assert not torch.equal(near_net.state_dict()[k], v)
    torch.testing.assert_close(p.state_std, src.state_std)


def test_the_mixed_variants_start_from_the_maskdp_pretrained_on_mixed_data():
    from maskdp_zoo.zoo.finetune import MIXED_SOURCE, make_policy

    src = MaskDP.from_pretrained(MIXED_SOURCE.format(domain="walker"))
    near = MaskDP.from_pretrained("maskdp-walker")
    for method, decoder in (("maskdp-mixed", 0), ("maskdp-mixed-decoder", src.config.decoder_depth)):
        p = make_policy(method, "walker", "walk")
        assert p.config.source == MIXED_SOURCE.format(domain="walker") and p.config.decoder_blocks == decoder
        assert_trunks_copy(p, src, src.model.encoder, near.model.encoder)


def test_gpt_mixed_starts_from_the_gpt_pretrained_on_the_same_mixed_data():
    from maskdp_zoo.hub import resolve
    from maskdp_zoo.policies import GPT
    from maskdp_zoo.zoo.finetune import GPT_MIXED_SOURCE, MIXED_SOURCE, make_policy

    name = GPT_MIXED_SOURCE.format(domain="walker")
    src, near = GPT.from_pretrained(name), GPT.from_pretrained("gpt-walker")
    assert "--data mixed" in (resolve(name) / "README.md").read_text()
    maskdp_mixed = MaskDP.from_pretrained(MIXED_SOURCE.format(domain="walker"))
    assert src.config.width == maskdp_mixed.config.width and src.config.context == maskdp_mixed.config.context
    p = make_policy("gpt-mixed", "walker", "walk")
    assert (p.config.source, p.config.init, p.config.depth) == (name, "gpt", src.config.depth)
    assert_trunks_copy(p, src, src.model.transformer, near.model.transformer)


def test_scratch_decoder_is_the_decoder_trunks_architecture_at_random():
    from maskdp_zoo.zoo.finetune import make_policy

    pretrained = make_policy("maskdp-decoder", "walker", "walk")
    fresh = make_policy("scratch-decoder", "walker", "walk")
    blocks = pretrained.config.decoder_blocks
    assert (fresh.config.init, fresh.config.source, fresh.config.decoder_blocks) == ("scratch", "", blocks)
    shapes = {k: v.shape for k, v in pretrained.state_dict().items()}
    assert {k: v.shape for k, v in fresh.state_dict().items()} == shapes  # the same modules, the same sizes
    decoder = pretrained.actor.trunk.decoder.state_dict()
    fresh_decoder = fresh.actor.trunk.decoder.state_dict()
    assert not any(torch.equal(v, decoder[k]) for k, v in fresh_decoder.items() if v.dim() == 2)
    assert bool((fresh.state_std == 1).all())  # scaled by the data it trains on, as scratch is


def test_the_trunk_learning_rate_scale_puts_the_trunks_in_their_own_optimiser_group():
    from maskdp_zoo.training.fit import TrainConfig, make_optimizer
    from maskdp_zoo.zoo.finetune import make_policy

    p = make_policy("maskdp-decoder-trunk-lr0.3", "walker", "walk")
    assert p.config.trunk_lr_scale == 0.3
    opt = make_optimizer(p, TrainConfig(lr=1e-4), torch.device("cpu"))
    slow, fast = opt.param_groups
    trunks = {id(q) for net in (p.actor, p.critic) for q in net.trunk.parameters()}
    assert {id(q) for q in slow["params"]} == trunks and slow["lr"] == pytest.approx(3e-5)
    assert fast["lr"] == 1e-4 and {id(q) for q in p.actor.head.parameters()} <= {id(q) for q in fast["params"]}
    assert len(slow["params"]) + len(fast["params"]) == len(list(p.parameters()))
    # the default keeps one group at the run's rate
    (only,) = make_optimizer(scratch(), TrainConfig(lr=1e-4), torch.device("cpu")).param_groups
    assert only["lr"] == 1e-4
    with pytest.raises(ValueError, match="trunk_lr_scale must be > 0"):
        scratch(trunk_lr_scale=0.0)
    with pytest.raises(ValueError, match="trunk_lr_scale"):
        OfflineTD3Config(network="mlp", trunk_lr_scale=2.0)


def test_the_decoder_trunk_reads_the_action_maskdp_inpaints(tmp_path):
    """With MaskDP's own action head on it, the decoder variant's actor is MaskDP inpainting
    the last step's action from the window's states: bidirectional over a full window, and
    causal over the default one-step window, where the two attentions agree."""
    src = MaskDP.from_pretrained("maskdp-walker")
    depth = src.config.decoder_depth
    torch.manual_seed(0)
    states, none = torch.randn(2, 3, 24), torch.zeros(2, 3, dtype=torch.bool)
    for fields, T in ((dict(context=3, attention="bidirectional"), 3), ({}, 1)):
        p = OfflineTD3.from_source("maskdp-walker", "walk", decoder_blocks=depth, **fields)
        assert p.config.decoder_blocks == depth and p.critic.trunk.decoder is not None
        p.actor.head.load_state_dict(src.model.action_head.state_dict())
        s = states[:, -T:]
        with torch.no_grad():
            _, inpainted = src.model.inpaint(s, torch.zeros(2, T, 6), ~none[:, :T], none[:, :T])
            torch.testing.assert_close(p.actor(s, torch.full((2,), T)), inpainted[:, -1])
    p.save_pretrained(tmp_path / "dec")
    back = from_pretrained(tmp_path / "dec")
    with torch.no_grad():
        torch.testing.assert_close(back.actor(states[:, -1:], torch.ones(2, dtype=torch.long)), inpainted[:, -1])
    with pytest.raises(ValueError, match="only a MaskDP source's own decoder"):
        OfflineTD3.from_source("gpt-walker", "walk", decoder_blocks=1)
    with pytest.raises(ValueError, match="only a MaskDP source's own decoder"):
        OfflineTD3.from_source("maskdp-walker", "walk", decoder_blocks=depth + 1)


def test_an_actor_reading_past_actions_is_maskdp_inpainting_the_current_action_from_them():
    """With MaskDP's action head, the states+actions actor over a bidirectional window is
    MaskDP inpainting the last action with every earlier action visible; the current action
    in the batch is never read, and acting feeds back the actions it took."""
    src = MaskDP.from_pretrained("maskdp-walker")
    p = OfflineTD3.from_source(
        "maskdp-walker", "walk", context=3, attention="bidirectional",
        decoder_blocks=src.config.decoder_depth, actor_reads="states+actions",
    )  # fmt: skip
    p.actor.head.load_state_dict(src.model.action_head.state_dict())
    torch.manual_seed(0)
    states, actions = torch.randn(2, 3, 24), torch.rand(2, 3, 6) * 2 - 1
    known_a = torch.tensor([True, True, False]).expand(2, 3)
    with torch.no_grad():
        _, inpainted = src.model.inpaint(states, actions, torch.ones(2, 3, dtype=torch.bool), known_a)
        full = torch.full((2,), 3)
        torch.testing.assert_close(p.actor(states, full, actions), inpainted[:, -1])
        other = actions.clone()
        other[:, -1] = 0.9
        torch.testing.assert_close(p.actor(states, full, other), inpainted[:, -1])
        assert not torch.allclose(p.actor(states, full, actions * 0), inpainted[:, -1])
    # acting: step k's window holds the last states and the actions act() returned after them
    obs = np.random.default_rng(0).normal(size=(4, 24)).astype(np.float32) * 0.1
    p.reset()
    taken = [p.act(o) for o in obs]
    s = p.normalize(torch.from_numpy(obs[1:]))[None]
    a = torch.from_numpy(np.stack(taken[1:]))[None]  # its last (the current) is not read
    with torch.no_grad():
        np.testing.assert_allclose(taken[-1], p.actor(s, torch.tensor([3]), a)[0].numpy(), atol=1e-6)
    with pytest.raises(ValueError, match="reads the window's actions"):
        p.actor(states, full)
    with pytest.raises(ValueError, match="actor_reads"):
        OfflineTD3Config(network="mlp", actor_reads="states+actions")


def test_the_decoder_window_is_maskdp_continuing_a_trajectory_from_its_first_steps(tmp_path):
    """With `decoder_window` N and MaskDP's own action head, the actor is MaskDP inpainting an
    N-step trajectory of which only the window's states are known, read at the window's last
    action; padding a short window changes nothing, and the config round-trips."""
    src = MaskDP.from_pretrained("maskdp-walker")
    N, depth = src.config.context, src.config.decoder_depth
    torch.manual_seed(0)
    states, actions = torch.randn(2, 3, 24), torch.rand(2, 3, 6) * 2 - 1
    p = OfflineTD3.from_source(
        "maskdp-walker", "walk", context=3, attention="bidirectional", decoder_blocks=depth, decoder_window=N
    )
    p.actor.head.load_state_dict(src.model.action_head.state_dict())
    lengths = torch.tensor([3, 2])
    full = torch.zeros(2, N, 24)
    full[:, :3] = states
    known = torch.arange(N)[None] < lengths[:, None]
    with torch.no_grad():
        _, inpainted = src.model.inpaint(full, torch.zeros(2, N, 6), known, torch.zeros_like(known))
        torch.testing.assert_close(p.actor(states, lengths), inpainted[torch.arange(2), lengths - 1])
        padded_s = torch.cat([states[:, :2], torch.randn(2, 1, 24) * 50], 1)
        padded_a = torch.cat([actions[:, :2], torch.ones(2, 1, 6)], 1)
        two = torch.tensor([2, 2])
        for q, r in zip(p.critic(padded_s, padded_a, two), p.critic(states[:, :2], actions[:, :2], two)):
            torch.testing.assert_close(q, r)
    p.save_pretrained(tmp_path / "win")
    back = from_pretrained(tmp_path / "win")
    assert back.config.decoder_window == N
    with torch.no_grad():
        torch.testing.assert_close(back.actor(states, lengths), p.actor(states, lengths))
    with pytest.raises(ValueError, match="exceeds the"):
        OfflineTD3.from_source("maskdp-walker", "walk", decoder_blocks=depth, decoder_window=N + 1)
    with pytest.raises(ValueError, match="decoder_window must be 0, or at least context"):
        OfflineTD3.from_source("maskdp-walker", "walk", decoder_window=N)


@pytest.mark.parametrize("decoder", [False, True])
@pytest.mark.parametrize("attention", ["causal", "bidirectional"])
def test_a_padded_window_gives_what_the_unpadded_window_gives(attention, decoder):
    """Right-padding never reaches the output: causal attention cannot look ahead, and
    bidirectional attention (the variant that keeps MaskDP's pretrained attention) masks it,
    in the encoder and, where there is one, in the decoder."""
    depth = MaskDP.from_pretrained("maskdp-walker").config.decoder_depth if decoder else 0
    p = OfflineTD3.from_source("maskdp-walker", "walk", attention=attention, context=4, decoder_blocks=depth)
    assert p.actor.trunk.causal == (attention == "causal")
    torch.manual_seed(0)
    states, actions = torch.randn(1, 4, 24), torch.rand(1, 4, 6) * 2 - 1
    short = torch.tensor([2])
    padded_s = torch.cat([states[:, :2], torch.randn(1, 2, 24) * 50], 1)  # garbage after the window
    padded_a = torch.cat([actions[:, :2], torch.ones(1, 2, 6)], 1)
    with torch.no_grad():
        torch.testing.assert_close(p.actor(padded_s, short), p.actor(states[:, :2], short))
        for q, r in zip(p.critic(padded_s, padded_a, short), p.critic(states[:, :2], actions[:, :2], short)):
            torch.testing.assert_close(q, r)
        full = p.actor(states, torch.tensor([4]))  # the later steps do count when they are valid
    assert not torch.allclose(full, p.actor(states[:, :2], short))


def test_bad_sources_and_fields_are_refused():
    with pytest.raises(ValueError, match="MaskDP or GPT"):
        OfflineTD3.from_source("goal-mlp-walker", "walk")
    with pytest.raises(ValueError, match="come from the pretrained"):
        OfflineTD3.from_source("maskdp-walker", "walk", width=128)
    with pytest.raises(ValueError, match="exceeds"):
        OfflineTD3.from_source("maskdp-walker", "walk", context=999)
    with pytest.raises(ValueError, match="pretrained on walker"):
        OfflineTD3.from_source("maskdp-walker", "walk", domain="cheetah")
    with pytest.raises(ValueError, match="objective must be one of"):
        scratch(objective="cql")
    with pytest.raises(ValueError, match="MLP actor-critic starts from scratch"):
        OfflineTD3Config(network="mlp", context=4)


def test_the_actor_step_leaves_the_critic_alone_and_targets_move_only_on_actor_steps():
    torch.manual_seed(0)
    p = scratch(policy_noise=0.0).train()
    batch = p.sample_batch(counting_dataset(), 32, np.random.default_rng(1))

    def grads(updates_before):
        p.zero_grad(set_to_none=True)
        p.num_updates.fill_(updates_before)
        loss, logs = p(batch)
        loss.backward()
        actor = [a.grad for n, a in p.actor.named_parameters() if "action_embed" not in n]  # it reads states only
        return [q.grad.clone() for q in p.critic.parameters()], actor, logs

    critic_only, actor_grads, logs = grads(0)  # update 1 of policy_delay 2: the critic alone
    assert all(g is None for g in actor_grads) and set(logs) == {"loss", "critic_loss", "q"}
    with_actor, actor_grads, logs = grads(1)  # update 2: critic and actor
    assert all(g is not None for g in actor_grads) and "actor_loss" in logs
    for a, b in zip(critic_only, with_actor):
        torch.testing.assert_close(a, b)  # the actor's loss adds nothing to the critic's gradients

    with torch.no_grad():
        for q in p.critic.parameters():
            q.add_(1.0)
    before = [t.clone() for t in p.critic_target.parameters()]
    p.num_updates.fill_(3)
    p.after_optimizer_step()  # not an actor step: targets stay
    assert all(torch.equal(a, b) for a, b in zip(before, p.critic_target.parameters()))
    p.num_updates.fill_(4)
    p.after_optimizer_step()  # an actor step: targets move tau of the way
    for a, b, q in zip(before, p.critic_target.parameters(), p.critic.parameters()):
        torch.testing.assert_close(b, a + p.config.tau * (q - a))


@pytest.mark.parametrize("objective", ["td3", "td3+bc", "bc"])
def test_fit_is_deterministic_and_resumes_exactly(tmp_path, objective):
    ds = counting_dataset(lengths=(30, 40))

    def run(run_dir, stop_after=None):
        torch.manual_seed(0)  # the scratch initialisation
        p = scratch(objective=objective)
        p.fit(
            ds,
            steps=8,
            batch_size=16,
            seed=3,
            run_dir=run_dir,
            checkpoint_every=4,
            progress=False,
            stop_after=stop_after,
        )
        return p

    whole = run(tmp_path / "a")
    run(tmp_path / "b", stop_after=5)  # killed after step 5: the step-4 checkpoint survives
    resumed = run(tmp_path / "b")
    for (k, v), w in zip(whole.state_dict().items(), resumed.state_dict().values()):
        assert torch.equal(v, w), k
    assert int(whole.num_updates) == (0 if objective == "bc" else 8)


def test_it_saves_loads_and_acts_in_the_task_env_single_and_batched(tmp_path):
    import gymnasium as gym

    import maskdp_zoo  # noqa: F401 (registers envs)

    p = scratch()
    p.save_pretrained(tmp_path / "ft")
    q = from_pretrained(tmp_path / "ft")
    assert isinstance(q, OfflineTD3) and q.config == p.config
    env = gym.make("maskdp/walker-walk-v0")
    obs, _ = env.reset(seed=0)
    first = q.act(obs)
    assert first.shape == (6,) and first.dtype == np.float32 and np.abs(first).max() <= 1
    for _ in range(4):
        obs, *_ = env.step(q.act(obs))
    assert len(q._windows[0]) == 3  # the rolling window holds the last `context` states
    q.reset()
    assert q._windows == {}
    np.testing.assert_array_equal(q.act(env.reset(seed=0)[0]), first)  # same start, same action after reset
    batch = np.stack([env.reset(seed=s)[0] for s in range(3)])
    q.reset()
    actions, _ = q.predict(batch, episode_start=np.ones(3, bool))
    assert actions.shape == (3, 6)
    q.predict(batch, episode_start=np.array([True, False, False]))
    assert len(q._windows[0]) == 1 and len(q._windows[1]) == 2


def test_bad_observations_are_refused_with_what_was_expected():
    p = scratch()
    with pytest.raises(ValueError, match=r"expects \(24,\) or \(N, 24\)"):
        p.act(np.zeros(17, np.float32))
    with pytest.raises(ValueError, match="NaN"):
        p.act(np.full(24, np.nan, np.float32))
    with pytest.raises(ValueError, match="one bool per env"):
        p.predict(np.zeros((2, 24), np.float32), episode_start=np.ones(3, bool))
    with pytest.raises(ValueError, match="plain task envs"):
        p.act(np.zeros(24, np.float32), kind="goal")


def test_sb3_evaluate_policy_runs_it():
    import gymnasium as gym
    from stable_baselines3.common.evaluation import evaluate_policy
    from stable_baselines3.common.monitor import Monitor

    import maskdp_zoo  # noqa: F401

    env = Monitor(gym.make("maskdp/walker-stand-v0", max_episode_steps=20))
    mean, std = evaluate_policy(scratch(), env, n_eval_episodes=2)
    assert np.isfinite(mean) and mean > 0


def test_finetune_trains_evaluates_resumes_and_exports(exploratory_root, tmp_path):
    from maskdp_zoo.zoo.finetune import FinetuneRecipe, export_actor, finetune

    recipe = FinetuneRecipe(steps=20, batch_size=16, eval_every=10, episodes=2, context=2)
    kw = dict(run_root=tmp_path / "runs", results_root=tmp_path / "results", data_root=exploratory_root, progress=False)
    out = finetune("scratch", "walker", "walk", 0, recipe, **kw)
    assert [s for s, _, _ in out["curve"]] == [0, 10, 20]
    assert all(len(r) == 2 for r in out["returns"].values())
    csv = tmp_path / "results" / "walker-walk" / "scratch" / "seed-0" / "returns.csv"
    before = csv.read_text()
    again = finetune("scratch", "walker", "walk", 0, recipe, **kw)  # finished: nothing retrained or re-evaluated
    assert csv.read_text() == before and again["curve"] == out["curve"]
    run = tmp_path / "runs" / "walker-walk" / "scratch" / "seed-0"
    log = (run / "log.csv").read_text()
    assert (csv.parent / "log.csv").read_text() == log  # the finished run's log is kept with its results
    for path in [*run.glob("checkpoint*"), run / "snapshots"]:  # a finished run's training state leaves the tree
        shutil.rmtree(path) if path.is_dir() else path.unlink()
    kept = finetune("scratch", "walker", "walk", 0, recipe, **kw)  # still nothing retrained
    assert (run / "log.csv").read_text() == log and not list(run.glob("checkpoint*"))
    assert kept["curve"] == out["curve"] and isinstance(kept["policy"], OfflineTD3)
    shutil.rmtree(run / "final")  # the weights gone too: nothing to export, and the error says what to do
    with pytest.raises(ValueError, match="another --run-root and --results-root"):
        export_actor(finetune("scratch", "walker", "walk", 0, recipe, **kw), tmp_path / "gone", "test")
    measured = export_actor(out, tmp_path / "export", "test", episodes=2)
    loaded = from_pretrained(tmp_path / "export")
    assert isinstance(loaded, OfflineTD3) and loaded.config.init == "scratch"
    card = (tmp_path / "export" / "README.md").read_text()
    assert f"{measured['return_mean']:.1f}" in card and f"Stored in {measured['dtype']}" in card
    assert "20 gradient steps at batch 16, seed 0" in card
    assert f"CPU kernels: {kernels.describe()}." in card  # which code path made these bits
    from safetensors import safe_open

    with safe_open(str(tmp_path / "export" / "model.safetensors"), "pt") as f:
        dtypes = {str(f.get_tensor(k).dtype) for k in f.keys()} - {"torch.int64"}  # integer buffers aside
    assert dtypes == {"torch.float16" if measured["dtype"] == "fp16" else "torch.float32"}
    with pytest.raises(ValueError, match="unknown offline-RL method"):
        finetune("cql", "walker", "walk", 0, recipe, **kw)
    too_long = FinetuneRecipe(steps=20, batch_size=16, eval_every=10, episodes=2, context=64)
    with pytest.raises(ValueError, match="context 64 exceeds the 32 steps"):
        finetune("maskdp", "walker", "walk", 0, too_long, **kw)
    assert not (tmp_path / "results" / "walker-walk" / "maskdp").exists()  # refused before any record
    with pytest.raises(ValueError, match="builds on the bundled maskdp-mixed-small-cheetah, which is not bundled"):
        finetune("maskdp-mixed-decoder", "cheetah", "run", 0, recipe, dataset=counting_dataset(D=17), **kw)
    wider = FinetuneRecipe(steps=20, batch_size=16, eval_every=10, episodes=2, context=3)
    with pytest.raises(ValueError, match="another recipe \\(context 2 there, 3 asked\\)"):
        finetune("scratch", "walker", "walk", 0, wider, **kw)  # one results root never mixes windows
    assert csv.read_text() == before
    (csv.parent / "recipe.json").write_text('{"batch_size": 16, "epis')  # truncated
    with pytest.raises(ValueError, match="recipe.json is not valid JSON"):
        finetune("scratch", "walker", "walk", 0, recipe, **kw)


def test_finetune_data_is_labelled_with_its_task_so_another_tasks_policy_refuses_it(exploratory_root):
    from maskdp_zoo.zoo.finetune import load_data

    dataset, _ = load_data("walker", "walk", exploratory_root)
    assert dataset.task_names == ["walker-walk"]
    policy = OfflineTD3.from_source(None, "run", domain="walker", width=32, depth=1, heads=2, context=1)
    with pytest.raises(ValueError, match=r"learns walker-run .* \['walker-walk'\]"):
        policy.fit(dataset, steps=1, batch_size=2, progress=False)


def test_results_record_their_data_and_refuse_other_data(exploratory_root, tmp_path):
    import json

    from maskdp_zoo.data import read_metadata
    from maskdp_zoo.data.recipes import dataset_dir
    from maskdp_zoo.zoo.data_record import read_data_record, record_data
    from maskdp_zoo.zoo.finetune import FinetuneRecipe, finetune

    recipe = FinetuneRecipe(steps=10, batch_size=8, eval_every=10, episodes=1, context=1)
    kw = dict(run_root=tmp_path / "runs", results_root=tmp_path / "results", data_root=exploratory_root, progress=False)
    finetune("scratch", "walker", "walk", 0, recipe, **kw)
    meta = read_metadata(dataset_dir("walker", "walk", "exploratory", exploratory_root))
    record = read_data_record(tmp_path / "results", "walker", "walk")
    assert record["expert_return"] == meta["expert_return"] and record["mean_return"] == meta["mean_return"]
    assert record["seed"] == meta["seed"] and record["stack"] == meta["stack"]  # which data, built on what
    path = tmp_path / "results" / "walker-walk" / "data.json"
    other = dict(record, seed=record["seed"] + 1)  # results of another build of the data
    path.write_text(json.dumps(other))
    with pytest.raises(ValueError, match=r"measured on other data \(seed differ"):
        finetune("mlp-bc", "walker", "walk", 0, recipe, **kw)
    assert json.loads(path.read_text()) == other  # the record is not overwritten
    assert not (tmp_path / "results" / "walker-walk" / "mlp-bc").exists()  # and nothing was trained
    path.write_text('{"seed": 3')  # truncated
    with pytest.raises(ValueError, match="data.json is not valid JSON"):
        record_data(tmp_path / "results", "walker", "walk", meta)
    with pytest.raises(ValueError, match="has no metadata"):
        record_data(tmp_path / "results", "walker", "walk", {})
