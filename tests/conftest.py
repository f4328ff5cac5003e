"""Shared fixtures: real dm-control episodes (random policy) and suites built from them."""

from __future__ import annotations

import warnings

import pytest

import maskdp_zoo  # noqa: F401  (registers the envs)
from maskdp_envs.suite import GENERATORS
from maskdp_envs.tasks import all_tasks
from maskdp_zoo.data import TrajectoryDataset, collect, read_episodes

warnings.filterwarnings("ignore", message=".*settotalmass.*")


@pytest.fixture(scope="session")
def episodes_dir(tmp_path_factory):
    """One random-policy episode per task, in ExoRL format: {(domain, task): directory}."""
    root = tmp_path_factory.mktemp("episodes")
    dirs = {}
    for domain, task in all_tasks():
        d = root / f"{domain}-{task}"
        collect(f"maskdp/{domain}-{task}-v0", "random", 1, 0.0, 0, d, progress=False)
        dirs[(domain, task)] = d
    return dirs


@pytest.fixture(scope="session")
def suite_paths(episodes_dir, tmp_path_factory):
    """{(domain, task, kind): suite path} for every task and kind, small suites."""
    root = tmp_path_factory.mktemp("suites")
    paths = {}
    for (domain, task), d in episodes_dir.items():
        eps = read_episodes(d)
        for kind, generate in GENERATORS.items():
            paths[(domain, task, kind)] = generate(eps, domain, task, seed=0, n=8).save(
                root / f"{domain}-{task}-{kind}.npz"
            )
    return paths


@pytest.fixture(scope="session")
def walker_episodes(tmp_path_factory):
    """Three random walker-walk episodes (enough for suite-protocol checks)."""
    d = tmp_path_factory.mktemp("walker3")
    collect("maskdp/walker-walk-v0", "random", 3, 0.0, 7, d, progress=False)
    return d


@pytest.fixture(scope="session")
def data_dir(tmp_path_factory):
    """Two random walker-walk episodes, for training tests."""
    d = tmp_path_factory.mktemp("fit-walker")
    collect("maskdp/walker-walk-v0", "random", 2, 0.0, 0, d, progress=False)
    return d


@pytest.fixture(scope="session")
def dataset(data_dir):
    return TrajectoryDataset.from_directories(data_dir)


@pytest.fixture
def one_thread():
    """Torch on one thread for the test, so float results do not depend on the core count."""
    from maskdp_zoo.threads import torch_threads

    with torch_threads(1):
        yield


@pytest.fixture(scope="session")
def exploratory_recipe():
    """A tiny exploratory recipe: three 200-step RND-explorer episodes and one random episode."""
    from maskdp_zoo.data.exploratory import ExploratoryRecipe

    return ExploratoryRecipe(rnd_steps=600, random_episodes=1, update_every=4, learning_starts=300, episode_steps=200)


@pytest.fixture(scope="session")
def exploratory_root(tmp_path_factory, exploratory_recipe):
    """Walker's exploratory datasets built with `exploratory_recipe`, relabelled for every task."""
    from maskdp_zoo.data.exploratory import build_exploratory

    root = tmp_path_factory.mktemp("exploratory")
    build_exploratory("walker", root=root, recipe=exploratory_recipe, progress=False, log=lambda s: None)
    return root
