"""Datasets rebuilt from an expert are byte-identical; suites built from them load by name and
their goals are reachable states of the same episode."""

from __future__ import annotations

import json
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import torch

import maskdp_envs.suite as suite_mod
from maskdp_envs.base import DMControlEnv
from maskdp_zoo.cli import main as cli
from maskdp_zoo.data import episode_paths, read_episodes, read_metadata
from maskdp_zoo.data.recipes import build_dataset
from maskdp_zoo.experts.export import export_actor, save_snapshot
from maskdp_zoo.experts.td3 import Actor
from maskdp_zoo.hub import write_manifest


@pytest.fixture()
def expert_env(tmp_path, monkeypatch):
    """A (randomly initialised) exported walker-walk expert with two snapshots, as the zoo's."""
    ckpts = tmp_path / "checkpoints"
    torch.manual_seed(0)
    actor = Actor(24, 6)
    out = ckpts / "td3-walker-walk"
    export_actor(actor, out, {"domain": "walker", "task": "walk"})
    snaps = [save_snapshot(Actor(24, 6), out, s, None) for s in (10, 20)]
    cfg = json.loads((out / "config.json").read_text())
    (out / "config.json").write_text(json.dumps({**cfg, "snapshots": snaps}))
    write_manifest(out)
    monkeypatch.setenv("MASKDP_ZOO_CHECKPOINTS", str(ckpts))
    monkeypatch.setenv("MASKDP_ZOO_DATA", str(tmp_path / "data"))
    monkeypatch.setattr(suite_mod, "BUNDLED_DIR", tmp_path / "suites")
    return tmp_path


def test_rebuilding_datasets_is_byte_identical(expert_env):
    with pytest.warns(UserWarning, match="< its target 850"):
        a = build_dataset("walker", "walk", "near-expert", episodes=2, root=expert_env / "a", progress=False)
    b = build_dataset("walker", "walk", "near-expert", episodes=2, root=expert_env / "b", progress=False)
    pa, pb = episode_paths(a), episode_paths(b)
    assert [p.name for p in pa] == ["episode_000000_1000.npz", "episode_000001_1000.npz"]
    assert all(x.read_bytes() == y.read_bytes() for x, y in zip(pa, pb))
    meta = read_metadata(a)
    assert meta["kind"] == "near-expert" and meta["action_noise"] == 0.2 and meta["episodes"] == 2
    assert meta["sources"][0]["sha256"] and meta["format_version"] == 1
    assert meta["expert"]["target"] == 850 and meta["expert"]["meets_target"] is False  # a random actor
    held = build_dataset("walker", "walk", "heldout", episodes=1, root=expert_env / "a", progress=False)
    assert episode_paths(held)[0].read_bytes() != pa[0].read_bytes()  # other seeds


def test_experts_load_through_from_pretrained(expert_env):
    import maskdp_zoo
    from maskdp_zoo.experts.actor import ExpertActor

    expert = maskdp_zoo.from_pretrained("td3-walker-walk")
    assert isinstance(expert, ExpertActor) and expert.act(np.zeros(24, np.float32)).shape == (6,)
    assert {"name": "td3-walker-walk", "model_type": "td3-actor"}.items() <= maskdp_zoo.list_models()[0].items()
    with pytest.raises(ValueError, match="take no overrides"):
        maskdp_zoo.from_pretrained("td3-walker-walk", mode="open-loop")


def test_mixed_dataset_records_its_proportions(expert_env):
    out = build_dataset("walker", "walk", "mixed", episodes=3, root=expert_env / "m", progress=False)
    meta = read_metadata(out)
    shares = {s["policy"]: s["share"] for s in meta["sources"]}
    assert shares == {
        "td3-walker-walk/snapshots/actor-step10.safetensors": pytest.approx(1 / 3),
        "td3-walker-walk/snapshots/actor-step20.safetensors": pytest.approx(1 / 3),
        "random": pytest.approx(1 / 3),
    }
    assert len(episode_paths(out)) == 3
    out = build_dataset("walker", "walk", "mixed", episodes=2, root=expert_env / "m", progress=False)
    assert len(episode_paths(out)) == read_metadata(out)["episodes"] == 2  # a smaller rebuild leaves no stale episode


def test_a_rebuild_stopped_part_way_leaves_a_folder_that_reads_as_unbuilt(expert_env, monkeypatch):
    import maskdp_zoo.data.recipes as recipes

    out = build_dataset("walker", "walk", "heldout", episodes=1, root=expert_env / "h", progress=False)
    assert (out / "metadata.json").exists()

    def stopped(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(recipes, "collect", stopped)
    with pytest.raises(KeyboardInterrupt):
        build_dataset("walker", "walk", "heldout", episodes=2, root=expert_env / "h", progress=False)
    assert not (out / "metadata.json").exists()  # the old record no longer vouches for the folder


def test_mixed_v2_leaves_out_expert_level_snapshots(expert_env):
    cfg_path = expert_env / "checkpoints" / "td3-walker-walk" / "config.json"
    cfg = json.loads(cfg_path.read_text())
    cfg["eval_mean_return"] = 900.0
    cfg["snapshots"][0]["eval_mean_return"], cfg["snapshots"][1]["eval_mean_return"] = 120.0, 850.0
    cfg_path.write_text(json.dumps(cfg))
    write_manifest(cfg_path.parent)
    out = build_dataset("walker", "walk", "mixed-v2", episodes=2, root=expert_env / "v2", progress=False)
    meta = read_metadata(out)
    assert {s["policy"] for s in meta["sources"]} == {"td3-walker-walk/snapshots/actor-step10.safetensors", "random"}
    assert meta["snapshot_returns"] == {"snapshots/actor-step10.safetensors": 120.0} and meta["kind"] == "mixed-v2"
    cfg["snapshots"][0]["eval_mean_return"] = 700.0  # nothing below half the expert's return is left
    cfg_path.write_text(json.dumps(cfg))
    write_manifest(cfg_path.parent)
    with pytest.raises(ValueError, match="random episodes only"):
        build_dataset("walker", "walk", "mixed-v2", episodes=2, root=expert_env / "v3", progress=False)


def test_suites_from_heldout_load_by_name_and_goals_are_reachable(expert_env):
    assert cli(["collect", "--task", "walker-walk", "--dataset", "heldout", "--episodes", "2"]) == 0
    assert (
        cli(
            ["suites", "--task", "walker-walk", "--seeds", "0", "1", "--kinds", "goal", "prompt", "--overwrite-bundled"]
        )
        == 0
    )
    names = suite_mod.bundled_suites()
    assert "walker-walk-goal-s1" in names and "walker-walk-prompt-s0" in names
    walk = str(expert_env / "data" / "walker-walk" / "heldout")  # another task's episodes are refused
    argv = ["suites", "--task", "walker-run", "--episodes", walk, "--out", str(expert_env / "wrong")]
    assert cli(argv) == 2 and not list((expert_env / "wrong").glob("*.npz"))
    env = gym.make("maskdp/walker-walk-goal-v0")  # the bundled seed-0 suite, by default
    other = gym.make("maskdp/walker-walk-goal-v0", suite="walker-walk-goal-s1")
    assert len(env.unwrapped.suite) == 300 and env.unwrapped.suite.meta["seed"] == 0
    assert other.unwrapped.suite.meta["seed"] == 1
    # goals are states the same held-out episode reached: replay its actions from the start
    episodes = read_episodes(Path(expert_env / "data" / "walker-walk" / "heldout"))
    s = env.unwrapped.suite.arrays
    sim = DMControlEnv("walker", "walk")
    for i in (0, 5, 77):
        ep, start, off = episodes[s["episode"][i]], s["start_index"][i], s["offset"][i]
        np.testing.assert_array_equal(s["goal_obs"][i], ep["observation"][start + off])
        obs, _ = sim.reset(options={"physics": s["start_physics"][i]})
        for t in range(start + 1, start + off + 1):
            obs, *_ = sim.step(ep["action"][t])
        np.testing.assert_allclose(obs, s["goal_obs"][i], atol=1e-4)
    prompt = gym.make("maskdp/walker-walk-prompt-v0", horizon=40)
    _, info = prompt.reset(options={"index": 0})
    ps = prompt.unwrapped.suite
    assert "data_return" in ps.arrays and info["reference_return"] == pytest.approx(ps.arrays["reference_return"][0, 1])
