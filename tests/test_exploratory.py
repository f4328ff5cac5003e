"""The exploratory (offline-RL) recipe on a tiny budget: an RND explorer's recorded episodes
plus random ones, relabelled for every walker task, deterministic."""

import json

import numpy as np
import pytest

from maskdp_zoo.data import read_episodes, read_metadata
from maskdp_zoo.data.exploratory import ExploratoryRecipe, build_exploratory


@pytest.fixture(scope="module")
def built(exploratory_root):
    root = exploratory_root
    return root, [root / f"walker-{t}" / "exploratory" for t in ("stand", "walk", "run")]


def test_every_task_gets_the_same_episodes_with_its_own_relabelled_rewards(built):
    from maskdp_envs.relabel import relabel_rewards

    root, outs = built
    assert [p.parent.name for p in outs] == ["walker-stand", "walker-walk", "walker-run"]
    per_task = {p.parent.name: read_episodes(p) for p in outs}
    stand, walk = per_task["walker-stand"], per_task["walker-walk"]
    assert len(stand) == 600 // 200 + 1  # three explorer episodes, one random
    assert [len(e["observation"]) for e in stand] == [201, 201, 201, 1001]
    for a, b in zip(stand, walk):
        np.testing.assert_array_equal(a["physics"], b["physics"])
        np.testing.assert_array_equal(a["action"], b["action"])
    for task, episodes in per_task.items():
        e = episodes[1]
        np.testing.assert_array_equal(relabel_rewards("walker", task.split("-")[1], e["physics"]), e["reward"])


def test_metadata_records_sources_and_each_tasks_mean_return(built):
    root, outs = built
    meta = read_metadata(outs[1])
    assert meta["kind"] == "exploratory" and meta["task"] == "walk"
    assert meta["transitions"] == 600 + 1000
    assert {s["policy"]: s["transitions"] for s in meta["sources"]} == {"rnd": 600, "random": 1000}
    assert meta["explorer"]["intrinsic"] == "rnd" and meta["explorer"]["update_every"] == 4
    episodes = read_episodes(outs[2])
    run_returns = [float(e["reward"].sum()) for e in episodes]
    assert meta["mean_return"]["run"]["all"] == pytest.approx(np.mean(run_returns), abs=0.01)
    assert set(meta["mean_return"]) == {"stand", "walk", "run"}
    assert meta["expert_return"]["walk"] > 800  # the committed expert, for comparison
    assert meta["deterministic"] is True


class _Stop(BaseException):
    """What a kill is to the explorer's loop: it leaves without a checkpoint."""


def test_a_second_build_stopped_before_the_explorers_first_checkpoint_is_identical_and_deterministic(
    built, tmp_path, exploratory_recipe, monkeypatch
):
    from maskdp_zoo.data.record import EpisodeRecorder

    root, outs = built
    end, ended = EpisodeRecorder.end, []

    def stopping(self):
        path = end(self)
        ended.append(path)
        if len(ended) == 2:  # at explorer step 400, past its first logs (120), before any checkpoint
            raise _Stop
        return path

    monkeypatch.setattr(EpisodeRecorder, "end", stopping)
    with pytest.raises(_Stop):
        build_exploratory("walker", root=tmp_path, recipe=exploratory_recipe, progress=False, log=lambda s: None)
    run_dir = tmp_path / "walker" / "exploratory-source" / "run"
    assert (run_dir / "eval.csv").exists() and not (run_dir / "checkpoint.json").exists()
    monkeypatch.setattr(EpisodeRecorder, "end", end)
    again = build_exploratory("walker", root=tmp_path, recipe=exploratory_recipe, progress=False, log=lambda s: None)
    assert read_metadata(again[1])["deterministic"] is True
    for a, b in zip(read_episodes(outs[0]), read_episodes(again[0]), strict=True):
        for k in a:
            np.testing.assert_array_equal(a[k], b[k])


def test_a_source_collected_with_another_recipe_is_refused(built):
    root, _ = built
    other = ExploratoryRecipe(rnd_steps=800, random_episodes=1, learning_starts=300, episode_steps=200)
    with pytest.raises(ValueError, match="collected with recipe"):
        build_exploratory("walker", root=root, recipe=other, progress=False, log=lambda s: None)
    assert (
        json.loads((root / "walker" / "exploratory-source" / "sources.json").read_text())["recipe"]["rnd_steps"] == 600
    )


def test_bad_recipe_values_are_refused():
    with pytest.raises(ValueError, match="update_every must be >= 1"):
        ExploratoryRecipe(update_every=0).check()
