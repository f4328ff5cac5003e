"""TD3 expert trainer: learning, determinism, resume, export, clear errors (about a minute on 2 cores)."""

from __future__ import annotations

import csv
import json
import shutil
import warnings

import numpy as np
import pytest
import torch

from maskdp_zoo.experts import ExpertActor, TD3Agent, TD3Config
from maskdp_zoo.experts.actor import ACTION_GRID
from maskdp_zoo.experts.export import task_returns
from maskdp_zoo.experts.runs import load_checkpoint, save_checkpoint
from maskdp_zoo.experts.td3 import NStepReplay
from maskdp_zoo.experts.train import RunConfig, train

warnings.filterwarnings("ignore", message=".*settotalmass.*")

# A tiny, fast configuration for the plumbing tests (not for learning).
TINY = dict(
    hidden_sizes=(32, 32),
    batch_size=32,
    learning_starts=200,
    episode_steps=100,
    eval_episodes=1,
    final_eval_episodes=1,
    refill_steps=100,
)


def _run(tmp, task="walker-walk", steps=600, seed=0, **kw):
    domain, t = task.split("-")
    return RunConfig(
        domain,
        t,
        steps,
        str(tmp / "run"),
        str(tmp / "export"),
        seed=seed,
        **{"eval_every": 300, "checkpoint_every": 300, "log_every": 300, "snapshot_at": [300], **kw},
        progress=False,
    )


def _rows(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory):
    """A 600-step walker-walk run with tiny networks: (directory, TrainResult)."""
    d = tmp_path_factory.mktemp("td3tiny")
    result = train(_run(d), TINY, log=lambda s: None)
    return d, result


def test_nstep_replay_sums_rewards_and_bootstraps_through_truncation():
    rb = NStepReplay(obs_dim=1, action_dim=1, capacity=16, n_step=3, discount=0.5)
    obs = [np.array([float(i)], np.float32) for i in range(6)]
    for t in range(5):  # 5-step episode, truncated at the end
        rb.add(obs[t], np.zeros(1, np.float32), reward=1.0, next_obs=obs[t + 1], terminated=False, truncated=t == 4)
    assert len(rb) == 5
    np.testing.assert_allclose(rb.obs[:5, 0], [0, 1, 2, 3, 4])
    np.testing.assert_allclose(rb.next_obs[:5, 0], [3, 4, 5, 5, 5])  # n steps ahead, then the last obs
    np.testing.assert_allclose(rb.reward[:5, 0], [1.75, 1.75, 1.75, 1.5, 1.0])
    np.testing.assert_allclose(rb.discount[:5, 0], [0.125, 0.125, 0.125, 0.25, 0.5])  # truncation: not terminal
    rb.add(obs[0], np.zeros(1, np.float32), 1.0, obs[1], terminated=True, truncated=False)
    assert rb.discount[5, 0] == 0.0 and rb.reward[5, 0] == 1.0


def test_short_run_beats_random_policy(tmp_path):
    """cheetah-run, 3000 steps with small networks and 200-step episodes; deterministic under the seed."""
    cfg = dict(
        hidden_sizes=(64, 64),
        batch_size=128,
        learning_starts=500,
        episode_steps=200,
        eval_episodes=2,
        final_eval_episodes=1,
        actor_lr=1e-3,
        critic_lr=1e-3,
    )
    run = RunConfig(
        "cheetah",
        "run",
        3000,
        str(tmp_path / "run"),
        str(tmp_path / "export"),
        seed=0,
        eval_every=3000,
        checkpoint_every=10**9,
        log_every=1000,
        progress=False,
    )
    result = train(run, cfg, log=lambda s: None)
    rng = np.random.default_rng(0)
    random_returns = task_returns(
        lambda o: rng.uniform(-1, 1, 6).astype(np.float32), "cheetah", "run", 2, 1_000_000, 200
    )
    trained = result.last_eval[0]
    assert trained > 2.5 * random_returns.mean() and trained > random_returns.mean() + 2.0, (
        trained,
        random_returns.mean(),
    )


def test_same_seed_same_run(tiny_run, tmp_path):
    d, first = tiny_run
    again = train(_run(tmp_path), TINY, log=lambda s: None)
    for (k, a), b in zip(first.agent.actor.state_dict().items(), again.agent.actor.state_dict().values()):
        assert torch.equal(a, b), k
    assert _rows(d / "run" / "eval.csv")[0]["mean_return"] == _rows(tmp_path / "run" / "eval.csv")[0]["mean_return"]


def test_resume_continues_step_count_and_appends_logs(tiny_run, tmp_path):
    d, first = tiny_run
    shutil.copytree(d / "run", tmp_path / "run")
    shutil.copytree(d / "export", tmp_path / "export")
    before = _rows(tmp_path / "run" / "eval.csv")
    assert first.step == 600 and [r["step"] for r in before] == ["300", "600"]
    assert json.loads((tmp_path / "run" / "checkpoint.json").read_text())["step"] == 600

    resumed = train(_run(tmp_path, steps=1200), TINY, log=lambda s: None)
    assert resumed.step == 1200 and resumed.stopped == "steps"
    meta, _ = load_checkpoint(tmp_path / "run")
    # 6 episodes of 100 steps before, 6 after; the one the 100 refill steps make is not counted
    assert meta["step"] == 1200 and meta["episodes"] == 12
    after = _rows(tmp_path / "run" / "eval.csv")
    assert [r["step"] for r in after] == ["300", "600", "900", "1200"]
    assert after[:2] == before  # appended, not overwritten
    assert float(after[2]["wall_time_s"]) >= float(before[1]["wall_time_s"])
    assert [r["step"] for r in _rows(tmp_path / "run" / "metrics.csv")] == ["300", "600", "900", "1200"]
    assert len(json.loads((tmp_path / "run" / "run.json").read_text())["sessions"]) == 2
    assert sorted(p.name for p in (tmp_path / "run").glob("checkpoint-*.safetensors")) == [
        "checkpoint-000000900.safetensors",
        "checkpoint-000001200.safetensors",
    ]  # the last two are kept
    # Nothing left to do at the same target.
    assert train(_run(tmp_path, steps=1200), TINY, log=lambda s: None).stopped == "already-done"


def test_a_resume_after_a_kill_logs_the_steps_past_its_checkpoint_once(tiny_run, tmp_path):
    d, _ = tiny_run
    shutil.copytree(d / "run", tmp_path / "run")
    shutil.copytree(d / "export", tmp_path / "export")
    with open(tmp_path / "run" / "eval.csv", "a") as f:  # logged after the step-600 checkpoint, then killed
        f.write("900,1.0,5.0,0.0\n")
    (tmp_path / "run" / ".checkpoint-000000900.safetensors.x.tmp").write_bytes(b"half")  # a write cut short
    train(_run(tmp_path, steps=1200), TINY, log=lambda s: None)
    assert [r["step"] for r in _rows(tmp_path / "run" / "eval.csv")] == ["300", "600", "900", "1200"]
    assert not list((tmp_path / "run").glob(".*.tmp"))


def test_a_resume_into_another_export_folder_lists_only_the_snapshots_it_holds(tiny_run, tmp_path):
    from maskdp_zoo.experts.export import Exporter

    d, _ = tiny_run
    meta, _ = load_checkpoint(d / "run")
    assert meta["snapshots"]  # the run's own export holds them
    kept, moved = Exporter(d / "export"), Exporter(tmp_path / "elsewhere")
    kept.restore(meta)
    moved.restore(meta)
    assert kept.snapshots == meta["snapshots"] and moved.snapshots == []


def test_a_final_measurement_stopped_part_way_is_made_by_the_rerun(tiny_run, tmp_path):
    from maskdp_zoo.hub import write_manifest

    d, first = tiny_run
    shutil.copytree(d / "run", tmp_path / "run")
    shutil.copytree(d / "export", tmp_path / "export")
    config_path = tmp_path / "export" / "config.json"
    config = json.loads(config_path.read_text())
    assert config["eval_kind"] == "final"
    config_path.write_text(json.dumps({**config, "eval_kind": "periodic"}))  # as if killed inside `finish`
    write_manifest(tmp_path / "export")
    again = train(_run(tmp_path), TINY, log=lambda s: None)
    assert again.stopped == "already-done" and again.final_returns is not None
    assert json.loads(config_path.read_text())["eval_kind"] == "final"
    assert train(_run(tmp_path), TINY, log=lambda s: None).final_returns is None  # measured: nothing more to do


def test_checkpoint_round_trip_restores_everything(tmp_path):
    cfg = TD3Config(hidden_sizes=(16, 16), batch_size=8)
    agent = TD3Agent(24, 6, cfg, seed=3)
    rb = NStepReplay(24, 6, 64, 3, 0.99)
    rng = np.random.default_rng(0)
    for t in range(40):
        rb.add(rng.normal(size=24), rng.uniform(-1, 1, 6), 0.5, rng.normal(size=24), False, False)
    for _ in range(4):
        agent.update(rb.sample(8, agent.generator))
    save_checkpoint(
        tmp_path,
        agent,
        {
            "step": 40,
            "episodes": 0,
            "domain": "walker",
            "task": "walk",
            "obs_dim": 24,
            "action_dim": 6,
            "td3": cfg.to_dict(),
        },
    )
    meta, tensors = load_checkpoint(tmp_path)
    other = TD3Agent(24, 6, cfg, seed=99)
    other.load_state(tensors, meta)
    for k, v in agent.state_tensors().items():
        assert torch.equal(v, other.state_tensors()[k]), k
    batch = rb.sample(8, torch.Generator().manual_seed(1))
    agent.update(batch), other.update(batch)  # same RNG, same optimiser state
    assert all(torch.equal(a, b) for a, b in zip(agent.critic.parameters(), other.critic.parameters()))


def test_export_loads_and_acts_like_the_in_memory_actor(tiny_run):
    d, result = tiny_run
    export = d / "export"
    cfg = json.loads((export / "config.json").read_text())
    for key in (
        "model_type",
        "domain",
        "task",
        "obs_dim",
        "action_dim",
        "hidden_sizes",
        "train_steps",
        "wall_time_s",
        "seed",
        "eval_mean_return",
        "eval_std_return",
        "eval_episodes",
    ):
        assert key in cfg, key
    assert cfg["model_type"] == "td3-actor" and (cfg["domain"], cfg["task"], cfg["obs_dim"]) == ("walker", "walk", 24)
    assert cfg["eval_kind"] == "final" and "--evaluate-only" in (export / "README.md").read_text()

    latest = ExpertActor.from_dir(export / "latest")  # the actor at the last step
    assert json.loads((export / "latest" / "config.json").read_text())["train_steps"] == result.step
    obs = np.random.default_rng(0).normal(size=(5, 24)).astype(np.float32)
    with torch.no_grad():
        ref = result.agent.actor(torch.from_numpy(obs)).numpy()
    # the exported expert acts in float64 on a 2^-20 grid (the same bits on any CPU): within a grid step of float32
    np.testing.assert_allclose(latest.act(obs), ref, rtol=0, atol=ACTION_GRID)
    assert np.all(np.round(latest.act(obs) / ACTION_GRID) * ACTION_GRID == latest.act(obs))
    np.testing.assert_array_equal(latest.act(obs[0]), latest.act(obs)[0])
    np.testing.assert_allclose(latest.act(obs[0]), result.agent.act(obs[0]), rtol=0, atol=ACTION_GRID)
    action, state = latest.predict(obs[0], state=None, episode_start=None, deterministic=True)
    assert action.dtype == np.float32 and action.shape == (6,) and state is None
    latest.reset()
    snap = ExpertActor.from_dir(export, weights="snapshots/actor-step300.safetensors")  # fp16 snapshot
    assert snap.act(obs).shape == (5, 6)
    total = sum(p.stat().st_size for p in export.rglob("*") if p.is_file())
    assert total < 1_500_000


def test_clear_errors_for_mismatched_or_corrupt_checkpoints(tiny_run, tmp_path):
    d, _ = tiny_run
    shutil.copytree(d / "run", tmp_path / "run")
    with pytest.raises(ValueError, match="walker-walk, not cheetah-run"):
        train(_run(tmp_path, task="cheetah-run", steps=1200), TINY, log=lambda s: None)

    # A walker checkpoint relabelled as cheetah: sizes do not match cheetah's.
    meta_path = tmp_path / "run" / "checkpoint.json"
    meta = json.loads(meta_path.read_text())
    meta_path.write_text(json.dumps({**meta, "domain": "cheetah", "task": "run"}))
    with pytest.raises(ValueError, match="obs_dim=24"):
        train(_run(tmp_path, task="cheetah-run", steps=1200), TINY, log=lambda s: None)
    meta_path.write_text(json.dumps({**meta, "domain": "cheetah", "task": "run", "obs_dim": 17}))
    with pytest.raises(ValueError, match="shape"):
        train(_run(tmp_path, task="cheetah-run", steps=1200), TINY, log=lambda s: None)

    meta_path.write_text(json.dumps(meta))
    (tmp_path / "run" / meta["tensors"]).write_bytes(b"not a safetensors file")  # the newest (600) is damaged
    with pytest.warns(UserWarning, match=r"resuming from the checkpoint at step 300; skipped"):
        assert load_checkpoint(tmp_path / "run")[0]["step"] == 300
    for p in (tmp_path / "run").glob("checkpoint-*.safetensors"):
        p.write_bytes(b"not a safetensors file")
    with pytest.raises(ValueError, match="no readable checkpoint"):
        train(_run(tmp_path, steps=1200), TINY, log=lambda s: None)

    with pytest.raises(ValueError, match="unknown task"):
        train(_run(tmp_path, task="walker-jump"), TINY, log=lambda s: None)
    expert = ExpertActor.from_dir(d / "export")
    with pytest.raises(ValueError, match=r"expected \(24,\)"):
        expert.act(np.zeros(17, np.float32))


def test_cli_evaluate_only_and_help(tiny_run, tmp_path, capsys):
    from maskdp_zoo.cli import main

    d, _ = tiny_run
    shutil.copytree(d / "export", tmp_path / "export")
    config = (tmp_path / "export" / "config.json").read_bytes()
    check = ["train-expert", "--evaluate-only", "--export-dir", str(tmp_path / "export"), "--episodes", "2"]
    assert main([*check, "--seed", "0"]) == 0
    assert "mean return" in capsys.readouterr().out
    assert (tmp_path / "export" / "config.json").read_bytes() == config  # a check writes nothing
    assert main([*check, "--seed", "0", "--update-card"]) == 0
    assert json.loads((tmp_path / "export" / "config.json").read_text())["eval_episodes"] == 2
    assert (
        main(["train-expert", "--evaluate-only", "--export-dir", str(tmp_path / "export"), "--task", "cheetah-run"])
        == 2
    )
    assert "not cheetah-run" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["train-expert", "--help"])
    assert "--snapshot-at" in capsys.readouterr().out


def test_exploration_noise_decays_linearly_from_its_start():
    cfg = TD3Config(exploration_noise=0.1, exploration_noise_start=1.0, exploration_decay_steps=1000).check()
    assert [round(cfg.exploration_std(s), 6) for s in (0, 500, 1000, 5000)] == [1.0, 0.55, 0.1, 0.1]
    assert TD3Config().check().exploration_std(0) == 0.2  # constant without a start
    assert TD3Config.from_dict(TD3Config().to_dict()).exploration_noise_start is None  # older runs load
    with pytest.raises(ValueError, match="exploration_noise_start must be >= 0"):
        TD3Config(exploration_noise_start=-1.0).check()


def test_rnd_rewards_what_it_has_not_learned_to_predict():
    from maskdp_zoo.experts.rnd import RND

    rnd = RND(24, seed=0)
    seen, new = torch.randn(256, 24), torch.randn(256, 24) * 3 + 5
    first = rnd.reward(seen).mean()
    for _ in range(200):
        last = rnd.reward(seen).mean()
    assert last < first  # the predictor learns the states it is shown ...
    assert rnd.reward(new).mean() > last  # ... and others stay rewarding
    again = RND(24, seed=0)
    again.load_state_tensors(rnd.state_tensors())
    assert all(torch.equal(a, b) for a, b in zip(again.state_dict().values(), rnd.state_dict().values()))


def test_an_rnd_explorer_records_its_episodes_and_resumes(tmp_path):
    from maskdp_envs.relabel import relabel_rewards
    from maskdp_zoo.data import read_episodes
    from maskdp_zoo.data.record import EpisodeRecorder

    cfg = {**TINY, "intrinsic": "rnd", "n_step": 1}
    train(_run(tmp_path, steps=600), cfg, log=lambda s: None, recorder=EpisodeRecorder(tmp_path / "episodes"))
    episodes = read_episodes(tmp_path / "episodes")
    assert len(episodes) == 6 and all(len(e["observation"]) == 101 for e in episodes)  # 100-step episodes
    for e in episodes[:2]:  # what is recorded is the task's reward, as its physics states give it
        np.testing.assert_array_equal(relabel_rewards("walker", "walk", e["physics"]), e["reward"])
    _, tensors = load_checkpoint(tmp_path / "run")
    assert any(k.startswith("rnd.") for k in tensors) and any(k.startswith("rnd_optim.") for k in tensors)
    card = (tmp_path / "export" / "README.md").read_text()
    assert card.startswith("# RND explorer for") and "Below its target" not in card  # not a task expert
    resumed = train(_run(tmp_path, steps=900), cfg, log=lambda s: None, recorder=EpisodeRecorder(tmp_path / "episodes"))
    assert resumed.step == 900 and len(read_episodes(tmp_path / "episodes")) >= 9
    with pytest.raises(ValueError, match="needs n_step=1"):
        TD3Config(intrinsic="rnd").check()


def test_quadruped_returns_split_by_start_orientation():
    from maskdp_zoo.experts.export import QUADRUPED_UPRIGHT, by_orientation

    starts = [np.zeros(78, np.float32) for _ in range(4)]
    for o, up in zip(starts, (0.9, -0.5, 0.2, -1.0)):
        o[QUADRUPED_UPRIGHT] = up
    split = by_orientation(np.array([900.0, 50.0, 800.0, 60.0]), starts)
    assert split == {
        "upright": {"episodes": 2, "mean_return": 850.0},
        "upside_down": {"episodes": 2, "mean_return": 55.0},
    }
    assert by_orientation(np.array([10.0]), starts[:1])["upside_down"] == {"episodes": 0, "mean_return": None}
    import gymnasium as gym

    obs, _ = gym.make("maskdp/quadruped-walk-v0").reset(seed=5)
    assert obs[QUADRUPED_UPRIGHT] == pytest.approx(-0.92, abs=0.01)  # the card's seed 5: upside down


def test_training_episodes_can_be_cut_shorter_than_evaluation_episodes(tmp_path):
    from maskdp_zoo.data import read_episodes
    from maskdp_zoo.data.record import EpisodeRecorder

    cfg = {**TINY, "train_episode_steps": 50}
    result = train(_run(tmp_path, steps=600), cfg, log=lambda s: None, recorder=EpisodeRecorder(tmp_path / "episodes"))
    episodes = read_episodes(tmp_path / "episodes")
    assert len(episodes) == 12 and all(len(e["observation"]) == 51 for e in episodes)  # 50-step training episodes
    assert result.episodes == 12
    # the periodic evaluation still runs episode_steps (100) steps: the last one is the final agent's
    from maskdp_zoo.experts.train import EVAL_SEED

    last = _rows(tmp_path / "run" / "eval.csv")[-1]
    again = task_returns(result.agent.act, "walker", "walk", 1, EVAL_SEED, 100)
    assert int(last["step"]) == 600 and float(last["mean_return"]) == pytest.approx(float(again.mean()), abs=1e-3)
    assert TD3Config(**cfg).check().training_episode_steps() == 50 and TD3Config().training_episode_steps() == 1000
    with pytest.raises(ValueError, match="train_episode_steps must be >= 1"):
        TD3Config(train_episode_steps=0).check()


def test_training_can_start_only_upside_down_quadrupeds(tmp_path):
    from maskdp_zoo.data import read_episodes
    from maskdp_zoo.data.record import EpisodeRecorder
    from maskdp_zoo.experts.export import QUADRUPED_UPRIGHT

    cfg = {**TINY, "train_episode_steps": 30, "train_starts": "upside-down", "learning_starts": 100}
    run = _run(tmp_path, task="quadruped-walk", steps=300)
    result = train(run, cfg, log=lambda s: None, recorder=EpisodeRecorder(tmp_path / "episodes"))
    episodes = read_episodes(tmp_path / "episodes")
    assert len(episodes) == 10 and result.episodes == 10
    assert all(e["observation"][0][QUADRUPED_UPRIGHT] <= 0.0 for e in episodes)  # every start upside down
    # the redraws are deterministic: a second run starts its episodes from the same states
    train(
        _run(tmp_path / "b", task="quadruped-walk", steps=300),
        cfg,
        log=lambda s: None,
        recorder=EpisodeRecorder(tmp_path / "again"),
    )
    again = read_episodes(tmp_path / "again")
    assert [e["observation"][0].tolist() for e in again] == [e["observation"][0].tolist() for e in episodes]
    with pytest.raises(ValueError, match="train_starts must be one of"):
        TD3Config(train_starts="sideways").check()
    with pytest.raises(ValueError, match="is for quadruped"):
        train(_run(tmp_path / "w"), {**TINY, "train_starts": "upside-down"}, log=lambda s: None)


def test_a_righting_actor_acts_where_the_torso_is_upside_down(tmp_path, capsys):
    from maskdp_zoo.cli import main
    from maskdp_zoo.experts.export import QUADRUPED_UPRIGHT
    from maskdp_zoo.experts.righting import compose_righting
    from maskdp_zoo.hub import verify_manifest

    cfg = {**TINY, "learning_starts": 100, "episode_steps": 50}
    for name, starts in (("up", "any"), ("down", "upside-down")):
        run = _run(tmp_path / name, task="quadruped-walk", steps=300)
        train(run, {**cfg, "train_starts": starts}, log=lambda s: None)
    up_dir, down_dir, out = tmp_path / "up" / "export", tmp_path / "down" / "export", tmp_path / "composed"
    returns = compose_righting(up_dir, down_dir, out, at_or_below=0.25, episodes=2)
    assert returns.shape == (2,) and verify_manifest(out)
    both, up, down = (ExpertActor.from_dir(d) for d in (out, up_dir, down_dir))
    obs = np.random.default_rng(0).normal(size=(6, 78)).astype(np.float32)
    obs[:, QUADRUPED_UPRIGHT] = [-0.9, 0.0, 0.25, 0.26, 0.9, -0.1]
    rows = obs[:, QUADRUPED_UPRIGHT] <= 0.25
    expected = np.where(rows[:, None], down.act(obs), up.act(obs))
    assert np.array_equal(both.act(obs), expected) and np.array_equal(both.act(obs[3]), up.act(obs[3]))
    snap = ExpertActor.from_dir(out, weights="snapshots/actor-step300.safetensors")  # the first actor's, alone
    assert np.array_equal(
        snap.act(obs), ExpertActor.from_dir(up_dir, weights="snapshots/actor-step300.safetensors").act(obs)
    )
    c = json.loads((out / "config.json").read_text())
    assert c["righting"]["at_or_below"] == 0.25 and c["righting"]["obs_index"] == QUADRUPED_UPRIGHT
    assert set(c["eval_by_start"]) == {"upright", "upside_down"}
    assert "righting.safetensors" in (out / "README.md").read_text()
    # from the command line, and its clear errors
    assert main(["train-expert", "--compose-righting", str(down_dir), "--from", str(up_dir), "--export-dir",
                 str(tmp_path / "cli"), "--episodes", "1"]) == 0  # fmt: skip
    assert "by start" in capsys.readouterr().out
    with pytest.raises(ValueError, match="already carries a righting actor"):
        compose_righting(out, down_dir, tmp_path / "again", episodes=1)
    with pytest.raises(ValueError, match="must differ from both source experts"):
        compose_righting(up_dir, down_dir, up_dir, episodes=1)
    with pytest.raises(ValueError, match="one quadruped task"):
        compose_righting(up_dir, tiny_walker_export(tmp_path), tmp_path / "x", episodes=1)
    (out / "righting.safetensors").write_bytes(b"not a safetensors file")
    with pytest.raises(Exception, match="righting"):
        ExpertActor.from_dir(out)


def tiny_walker_export(tmp_path):
    train(_run(tmp_path / "walker"), {**TINY, "learning_starts": 100}, log=lambda s: None)
    return tmp_path / "walker" / "export"


def test_an_export_stays_loadable_after_an_evaluation_that_is_not_the_best(tmp_path):
    """A snapshot, then a periodic evaluation below the best, rewrites config.json's snapshot
    list; the manifest must follow it, or the export cannot be loaded while the run goes on."""
    from maskdp_zoo.experts.export import Exporter
    from maskdp_zoo.experts.td3 import Actor
    from maskdp_zoo.hub import verify_manifest

    actor = Actor(24, 6, (8, 8))
    (tmp_path / "curve.csv").write_text("step,wall_time_s,mean_return,std_return\n1,0,1,0\n")
    meta = {"domain": "walker", "task": "walk", "train_steps": 1, "wall_time_s": 0.0, "seed": 0}
    meta.update(eval_mean_return=2.0, eval_std_return=0.0, eval_episodes=1, eval_seed=0, eval_kind="periodic")
    ex = Exporter(tmp_path / "export")
    ex.record(actor, 2.0, meta, tmp_path / "curve.csv")  # the best so far
    ex.snapshot(actor, 2, 1.0)
    ex.record(actor, 1.0, {**meta, "train_steps": 2, "eval_mean_return": 1.0}, tmp_path / "curve.csv")
    assert verify_manifest(tmp_path / "export")
    loaded = ExpertActor.from_dir(tmp_path / "export")
    assert loaded.config["train_steps"] == 1 and [s["step"] for s in loaded.config["snapshots"]] == [2]


class _Stop(BaseException):
    """What a kill is to the loop: it leaves without a checkpoint."""


class _StoppingRecorder:
    """An EpisodeRecorder that stops the run as its `n`-th episode ends."""

    def __init__(self, directory, n):
        from maskdp_zoo.data.record import EpisodeRecorder

        self.inner, self.n = EpisodeRecorder(directory), n

    def begin(self, *a):
        self.inner.begin(*a)

    def step(self, *a):
        self.inner.step(*a)

    def end(self):
        path = self.inner.end()
        self.n -= 1
        if self.n == 0:
            raise _Stop
        return path


def test_a_run_stopped_before_its_first_checkpoint_starts_again_and_replays_an_uninterrupted_one(tmp_path):
    from maskdp_zoo.data import read_episodes
    from maskdp_zoo.data.record import EpisodeRecorder
    from maskdp_zoo.experts.runs import sessions

    def run(d, **kw):
        return _run(d, steps=600, checkpoint_every=10_000, **kw)

    whole = train(run(tmp_path / "a"), TINY, log=lambda s: None, recorder=EpisodeRecorder(tmp_path / "a" / "ep"))
    with pytest.raises(_Stop):  # at step 500: logs at 300, no checkpoint yet
        train(run(tmp_path / "b"), TINY, log=lambda s: None, recorder=_StoppingRecorder(tmp_path / "b" / "ep", 5))
    assert (tmp_path / "b" / "run" / "eval.csv").exists() and load_checkpoint(tmp_path / "b" / "run") is None
    with pytest.raises(ValueError, match="is not a run of walker-walk with seed 1 stopped before its first checkpoint"):
        train(run(tmp_path / "b", seed=1), TINY, log=lambda s: None)
    lines = []
    again = train(run(tmp_path / "b"), TINY, log=lines.append, recorder=EpisodeRecorder(tmp_path / "b" / "ep"))
    assert any("stopped before its first checkpoint; starting again from step 0" in line for line in lines)
    assert [s["start_step"] for s in sessions(tmp_path / "b" / "run")] == [0]
    returns = [
        [(r["step"], r["mean_return"]) for r in _rows(d / "run" / "eval.csv")] for d in (tmp_path / "a", tmp_path / "b")
    ]
    assert len(returns[0]) == 2 and returns[1] == returns[0]  # logged once each, the same values
    for a, b in zip(whole.agent.actor.state_dict().values(), again.agent.actor.state_dict().values()):
        assert torch.equal(a, b)
    for a, b in zip(read_episodes(tmp_path / "a" / "ep"), read_episodes(tmp_path / "b" / "ep"), strict=True):
        for k in a:
            np.testing.assert_array_equal(a[k], b[k])


def test_resuming_with_another_intrinsic_reward_is_refused_before_the_session_is_recorded(tmp_path):
    from maskdp_zoo.experts.runs import sessions

    train(_run(tmp_path, steps=300), TINY, log=lambda s: None)
    with pytest.raises(ValueError, match="trained with intrinsic='none'; cannot resume with 'rnd'"):
        train(_run(tmp_path, steps=600), {**TINY, "intrinsic": "rnd", "n_step": 1}, log=lambda s: None)
    assert len(sessions(tmp_path / "run")) == 1


def test_recorded_training_episodes_name_their_run_and_refuse_another_collection(tmp_path, capsys):
    from maskdp_zoo.cli import main
    from maskdp_zoo.data import read_metadata

    def argv(run_dir, steps):
        tiny = ["--hidden-sizes", "32,32", "--batch-size", "32", "--learning-starts", "200", "--episode-steps", "100"]
        return [
            "train-expert", "--task", "walker-walk", "--steps", str(steps), "--run-dir", str(run_dir),
            "--export-dir", str(tmp_path / "export"), "--record-episodes", str(tmp_path / "ep"), "--no-progress",
            "--eval-every", "300", "--checkpoint-every", "300", "--eval-episodes", "1", "--final-eval-episodes", "1",
            *tiny,
        ]  # fmt: skip

    assert main(argv(tmp_path / "run", 300)) == 0
    meta = read_metadata(tmp_path / "ep")
    assert meta["source"] == "train-expert" and (meta["domain"], meta["task"]) == ("walker", "walk")
    assert meta["run_dir"] == str((tmp_path / "run").resolve()) and meta["episodes"] == 3
    assert main(argv(tmp_path / "run", 400)) == 0  # the same run, resumed, records on
    assert read_metadata(tmp_path / "ep")["episodes"] == 4
    capsys.readouterr()
    assert main(argv(tmp_path / "other", 300)) == 2
    assert "already holds 4 episodes of another collection" in capsys.readouterr().err
    assert not (tmp_path / "other").exists() and read_metadata(tmp_path / "ep")["episodes"] == 4
    assert main(["collect", "--task", "walker-walk", "--episodes", "1", "--out", str(tmp_path / "ep")]) == 2
    assert read_metadata(tmp_path / "ep")["seed"] == 0
    shutil.rmtree(tmp_path / "run")  # the run is gone; another seed in its folder is another collection
    capsys.readouterr()
    assert main([*argv(tmp_path / "run", 300), "--seed", "1"]) == 2
    assert "'seed': (0, 1)" in capsys.readouterr().err


def test_a_run_whose_checkpoints_are_gone_is_not_taken_for_one_stopped_before_its_first(tmp_path, walker_episodes):
    from maskdp_zoo.data import read_episodes, write_episode
    from maskdp_zoo.data.record import EpisodeRecorder
    from maskdp_zoo.experts.runs import sessions

    train(_run(tmp_path, steps=600), TINY, log=lambda s: None)  # checkpoints at 300 and 600
    for path in (tmp_path / "run").glob("checkpoint*"):
        path.unlink()
    with pytest.raises(ValueError, match="is not a run of walker-walk with seed 0 stopped before its first checkpoint"):
        train(_run(tmp_path, steps=900), TINY, log=lambda s: None)
    assert len(sessions(tmp_path / "run")) == 1 and (tmp_path / "run" / "eval.csv").exists()  # nothing deleted
    old = tmp_path / "recorded"  # what an older version recorded: episodes, no metadata.json
    write_episode(old, 0, read_episodes(walker_episodes)[0])
    with pytest.raises(ValueError, match="no metadata.json"):
        EpisodeRecorder(old, {"source": "train-expert"})
    EpisodeRecorder(old, {"source": "train-expert"}, resuming=True)  # the run it belongs to goes on
