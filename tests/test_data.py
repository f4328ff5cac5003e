"""ExoRL-format episodes: collect writes them, they read back identically, bad files are refused."""

from __future__ import annotations

import numpy as np
import pytest

from maskdp_envs.base import DMControlEnv
from maskdp_zoo.data import (
    EpisodeFormatError,
    TrajectoryDataset,
    collect,
    episode_paths,
    read_episode,
    read_episodes,
    write_episode,
)


def test_collect_writes_exorl_format_that_reads_back_identically(tmp_path):
    env = DMControlEnv("cheetah", "run")
    policy = lambda obs: np.tanh(obs[:6])  # noqa: E731  deterministic, state-dependent
    paths = collect(env, policy, 2, 0.2, seed=3, out_dir=tmp_path, progress=False)
    assert [p.name for p in paths] == ["episode_000000_1000.npz", "episode_000001_1000.npz"]
    ep = read_episode(paths[0])
    assert ep["observation"].shape == (1001, 17) and ep["observation"].dtype == np.float32
    assert ep["action"].shape == (1001, 6) and np.all(ep["action"][0] == 0)
    assert ep["reward"].shape == (1001, 1) and ep["reward"][0, 0] == 0
    assert ep["physics"].shape == (1001, 18) and ep["physics"].dtype == np.float64
    assert np.all(np.abs(ep["action"]) <= 1)
    # The recorded episode is real physics: replaying its actions from its first state reproduces it.
    replay = DMControlEnv("cheetah", "run")
    obs, info = replay.reset(options={"physics": ep["physics"][0]})
    np.testing.assert_array_equal(obs, ep["observation"][0])
    for t in range(1, 50):
        obs, r, *_ = replay.step(ep["action"][t])
        np.testing.assert_array_equal(obs, ep["observation"][t])
        assert np.float32(r) == ep["reward"][t, 0]
    # Writing what was read gives the same arrays, key for key.
    write_episode(tmp_path / "copy", 0, ep)
    back = read_episode(tmp_path / "copy" / "episode_000000_1000.npz")
    for k in ep:
        assert back[k].dtype == ep[k].dtype
        np.testing.assert_array_equal(back[k], ep[k])


def test_collect_is_byte_identical_on_rebuild(tmp_path):
    a = collect("maskdp/walker-stand-v0", "random", 1, 0.0, 5, tmp_path / "a", progress=False)
    b = collect("maskdp/walker-stand-v0", "random", 1, 0.0, 5, tmp_path / "b", progress=False)
    assert a[0].read_bytes() == b[0].read_bytes()
    # episodes are rebuildable one at a time: episode 1 of a run equals a run started at index 1
    c = collect("maskdp/walker-stand-v0", "random", 2, 0.0, 5, tmp_path / "c", progress=False)
    d = collect("maskdp/walker-stand-v0", "random", 1, 0.0, 5, tmp_path / "d", start_index=1, progress=False)
    assert c[1].read_bytes() == d[0].read_bytes()
    assert not list((tmp_path / "a").glob("*.tmp"))


def test_bad_episode_files_get_clear_errors(tmp_path, episodes_dir):
    good = episode_paths(episodes_dir[("walker", "walk")])[0]
    raw = good.read_bytes()
    (tmp_path / "episode_000000_1000.npz").write_bytes(raw[: len(raw) // 3])
    with pytest.raises(EpisodeFormatError, match="truncated or corrupt"):
        read_episode(tmp_path / "episode_000000_1000.npz")
    ep = read_episode(good)
    np.savez(tmp_path / "episode_000001_1000.npz", **{k: v for k, v in ep.items() if k != "physics"})
    with pytest.raises(EpisodeFormatError, match=r"missing key\(s\) \['physics'\]"):
        read_episode(tmp_path / "episode_000001_1000.npz")
    short = {k: v[:500] for k, v in ep.items()}
    np.savez(tmp_path / "episode_000002_1000.npz", **short)
    with pytest.raises(EpisodeFormatError, match="name says 1000 steps"):
        read_episode(tmp_path / "episode_000002_1000.npz")
    uneven = dict(ep, action=ep["action"][:-1])
    with pytest.raises(EpisodeFormatError, match="'action' has 1000 rows but observation has 1001"):
        write_episode(tmp_path / "x", 0, uneven)
    with pytest.raises(EpisodeFormatError, match=r"expected \(L\+1, 78\)"):
        read_episode(good, dims=(78, 12, 57))
    with pytest.raises(FileNotFoundError, match="no episode"):
        (tmp_path / "empty").mkdir()
        read_episodes(tmp_path / "empty")
    with pytest.raises(EpisodeFormatError, match=r"'observation' has shape \(1001,\); expected \(L\+1, width\)"):
        write_episode(tmp_path / "x", 0, dict(ep, observation=ep["observation"][:, 0]))
    with pytest.raises(EpisodeFormatError, match=r"'reward' has shape \(1001, 2\); expected \(1001, 1\)"):
        write_episode(tmp_path / "x", 0, dict(ep, reward=np.zeros((1001, 2), np.float32)))
    with pytest.raises(ValueError, match="limit counts episodes and must be an int >= 1"):
        read_episodes(good.parent, limit=-1)


def test_dataset_arguments_and_values_are_checked(tmp_path, episodes_dir):
    from maskdp_zoo.data import read_metadata

    walk = episodes_dir[("walker", "walk")]
    with pytest.raises(ValueError, match="2 names for 1 directories"):
        TrajectoryDataset.from_directories([walk], names=["a", "b"])
    ep = read_episode(episode_paths(walk)[0])
    ep["reward"][7] = np.nan
    with pytest.raises(ValueError, match=r"episode 0 has non-finite rewards \(step 7\)"):
        TrajectoryDataset([ep]).check_values()
    (tmp_path / "metadata.json").write_text('{"domain": "walker",')
    with pytest.raises(ValueError, match=r"metadata.json is not valid JSON .*records how the dataset was built"):
        read_metadata(tmp_path)


def test_dataset_windows_pair_each_state_with_its_action(episodes_dir):
    ds = TrajectoryDataset.from_directories([episodes_dir[("walker", "walk")], episodes_dir[("walker", "run")]])
    assert len(ds) == 2 and list(ds.task_ids) == [0, 1] and ds.task_names == ["walker-walk", "walker-run"]
    states, actions = ds.window(1, 1, 8)
    np.testing.assert_array_equal(states, ds.states[1][0:8])
    np.testing.assert_array_equal(actions, ds.actions[1][1:9])
    s, a = ds.sample(64, 16, np.random.default_rng(0))
    assert s.shape == (64, 16, 24) and a.shape == (64, 16, 6)
    # every sampled window is a real (state, action-taken-in-it) run from some episode
    for b in range(0, 64, 9):
        hits = [(e, i) for e in range(2) for i in range(1, 986) if np.array_equal(ds.states[e][i - 1], s[b, 0])]
        assert any(np.array_equal(a[b], ds.actions[e][i : i + 16]) for e, i in hits)
    s2, _ = ds.sample(64, 16, np.random.default_rng(0))
    np.testing.assert_array_equal(s, s2)
    st = ds.state_stats()
    assert st.mean.shape == (24,) and np.all(st.std > 0)
    with pytest.raises(ValueError, match="exceeds every episode"):
        ds.sample(1, 2000, np.random.default_rng(0))


def test_dataset_refuses_mixed_domains(episodes_dir):
    with pytest.raises(ValueError, match="one domain"):
        TrajectoryDataset.from_directories([episodes_dir[("walker", "walk")], episodes_dir[("cheetah", "run")]])


def test_rewards_relabelled_from_physics_states_equal_each_tasks_own(tmp_path):
    from maskdp_envs.relabel import relabel_rewards
    from maskdp_zoo.data import collect, read_episodes

    episodes = {}
    for task in ("stand", "walk", "run"):  # the same random actions and starts in each task
        collect(f"maskdp/walker-{task}-v0", "random", 1, 0.0, 7, tmp_path / task, progress=False)
        (episodes[task],) = read_episodes(tmp_path / task)
    physics = episodes["walk"]["physics"]
    for task, episode in episodes.items():
        np.testing.assert_array_equal(episode["physics"], physics)  # the tasks differ only in reward
        np.testing.assert_array_equal(relabel_rewards("walker", task, physics), episode["reward"])
    assert not np.array_equal(episodes["stand"]["reward"], episodes["run"]["reward"])
    with pytest.raises(ValueError, match=r"physics states has shape \(1001, 17\); expected \(1001, 18\)"):
        relabel_rewards("walker", "walk", physics[:, :17])


def test_minari_round_trip_keeps_every_array_and_gives_our_env_back(exploratory_root, tmp_path):
    """Export a small dataset made here to Minari, read it with Minari itself and back into
    our format: identical arrays, and the env spec is our task env."""
    minari = pytest.importorskip("minari")
    from maskdp_zoo.cli import main
    from maskdp_zoo.data import TrajectoryDataset, read_episodes
    from maskdp_zoo.data.minari_io import from_minari

    src = exploratory_root / "walker-walk" / "exploratory"
    root = tmp_path / "minari"
    assert (
        main(
            [
                "export",
                "--format",
                "minari",
                "--data",
                str(src),
                "--id",
                "maskdp/walker-walk-tiny-v0",
                "--root",
                str(root),
            ]
        )
        == 0
    )
    ours = read_episodes(src)
    back = from_minari("maskdp/walker-walk-tiny-v0", root=root)
    assert len(back) == len(ours)
    for a, b in zip(ours, back):
        for k in ("observation", "action", "reward", "discount", "physics"):
            assert a[k].dtype == b[k].dtype, k
            np.testing.assert_array_equal(a[k], b[k], err_msg=k)
    import os

    os.environ["MINARI_DATASETS_PATH"] = str(root)
    try:
        dataset = minari.load_dataset("maskdp/walker-walk-tiny-v0")
        ep = next(dataset.iterate_episodes())
        assert ep.truncations[-1] and not ep.terminations.any() and len(ep.actions) == len(ep.observations) - 1
        assert dataset.recover_environment().spec.id == "maskdp/walker-walk-v0"
    finally:
        del os.environ["MINARI_DATASETS_PATH"]
    ds = TrajectoryDataset.from_minari("maskdp/walker-walk-tiny-v0", root=root)
    assert ds.num_steps == sum(len(e["observation"]) - 1 for e in ours)
    with pytest.raises(FileNotFoundError, match="nothing is downloaded"):
        from_minari("maskdp/not-here-v0", root=root)


def test_a_minari_export_stopped_part_way_leaves_no_dataset_and_an_existing_one_is_kept(
    exploratory_root, tmp_path, monkeypatch
):
    """Ctrl-C in the middle of Minari's write leaves nothing under the id (the export is staged
    in a hidden folder and moved in whole), so the same export then succeeds; an id that
    exists is refused with the reason, and the dataset there stays readable."""
    pytest.importorskip("minari")
    from minari.dataset._storages.hdf5_storage import HDF5Storage

    from maskdp_zoo.data import read_episodes
    from maskdp_zoo.data.minari_io import from_minari, to_minari

    src, root, dataset_id = exploratory_root / "walker-walk" / "exploratory", tmp_path / "minari", "maskdp/stop-v0"
    write = HDF5Storage.update_episodes

    def stopped(self, episodes):
        write(self, list(episodes)[:1])
        raise KeyboardInterrupt

    monkeypatch.setattr(HDF5Storage, "update_episodes", stopped)
    with pytest.raises(KeyboardInterrupt):
        to_minari(src, dataset_id, root=root)
    assert not (root / dataset_id).exists() and [p.name for p in root.iterdir()] == []
    (root / ".maskdp-export-killed").mkdir()  # what kill -9 would leave: hidden, so not a dataset
    monkeypatch.setattr(HDF5Storage, "update_episodes", write)
    assert to_minari(src, dataset_id, root=root).total_episodes == len(read_episodes(src))
    with pytest.raises(FileExistsError, match="already exists at .*stop-v0; export under another version"):
        to_minari(src, dataset_id, root=root)
    assert len(from_minari(dataset_id, root=root)) == len(read_episodes(src))


def test_an_unreadable_local_minari_dataset_is_named_with_what_to_do(exploratory_root, tmp_path):
    pytest.importorskip("minari")
    from maskdp_zoo.data.minari_io import from_minari, to_minari

    src, root = exploratory_root / "walker-walk" / "exploratory", tmp_path / "minari"
    to_minari(src, "maskdp/cut-v0", root=root)
    data = root / "maskdp" / "cut-v0" / "data" / "main_data.hdf5"
    data.write_bytes(data.read_bytes()[:4096])  # truncated
    with pytest.raises(ValueError, match=r"cannot be read .*delete .*cut-v0 and export it again"):
        from_minari("maskdp/cut-v0", root=root)
