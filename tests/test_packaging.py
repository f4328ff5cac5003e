"""What a regular install carries, the software stack every artefact records, and CI.

The wheel itself is built and smoke-tested from outside the repository by `scripts/wheel_smoke.sh`
(which `.ci/run` runs); these tests guard the pieces it relies on.
"""

from __future__ import annotations

import configparser
import json
import warnings
from pathlib import Path

import numpy as np
import pytest

from maskdp_envs import stack
from maskdp_envs.suite import BUNDLED_DIR, bundled_suites, generate_goal_suite, load_suite
from maskdp_zoo.data import collect, read_episodes
from maskdp_zoo.data.episodes import read_metadata, write_metadata
from maskdp_zoo.hub import bundled_dir, bundled_names

ROOT = Path(__file__).resolve().parents[1]


def setup_cfg() -> configparser.ConfigParser:
    cfg = configparser.ConfigParser()
    cfg.read(ROOT / "setup.cfg")
    return cfg


def test_setup_cfg_lists_every_package_in_the_tree():
    listed = set(setup_cfg()["options"]["packages"].split())
    tree = {".".join(p.parent.relative_to(ROOT).parts) for p in (ROOT / "maskdp_zoo").rglob("__init__.py")}
    tree |= {"maskdp_envs", "maskdp_zoo.checkpoints"}
    assert listed == tree


def test_envs_folder_installs_under_the_projects_own_name():
    mapping = dict(line.split(" = ") for line in setup_cfg()["options"]["package_dir"].strip().splitlines())
    assert mapping == {"maskdp_envs": "envs", "maskdp_zoo.checkpoints": "checkpoints"}
    import maskdp_envs  # no bare `envs` is installed: scripts/wheel_smoke.sh checks that from outside the repo

    assert Path(maskdp_envs.__file__).parent.name in ("envs", "maskdp_envs")


def test_bundled_zoo_is_found_through_the_package():
    assert bundled_dir().is_dir() and "maskdp-walker" in bundled_names() and "td3-walker-walk" in bundled_names()


def test_constraints_file_pins_exactly_the_recorded_stack():
    pins = {}
    for line in (ROOT / "constraints.txt").read_text().splitlines():
        line = line.split("#")[0].strip()
        if line:
            name, version = line.split("==")
            pins[name.lower()] = version
    assert pins == stack.PINNED
    assert set(stack.PINNED) == set(stack.PACKAGES)


def test_installed_stack_is_the_pinned_one():
    """The README's commands install through constraints.txt, so the tests run on the pinned stack."""
    assert stack.differences(stack.PINNED) == {}


def test_bundled_suites_record_the_pinned_stack():
    names = bundled_suites()
    assert names
    for name in names:
        assert load_suite(BUNDLED_DIR / f"{name}.npz").meta["stack"] == stack.PINNED, name


def test_datasets_and_suites_record_their_stack_and_another_stack_warns_once(tmp_path):
    collect("maskdp/walker-walk-v0", "random", 1, 0.0, 0, tmp_path / "ep", progress=False)
    write_metadata(tmp_path / "ep", {"kind": "test"})
    assert json.loads((tmp_path / "ep" / "metadata.json").read_text())["stack"] == stack.current()

    suite = generate_goal_suite(read_episodes(tmp_path / "ep"), "walker", "walk", seed=0, n=4)
    path = suite.save(tmp_path / "s.npz")
    with warnings.catch_warnings():
        warnings.simplefilter("error", stack.StackMismatchWarning)
        assert load_suite(path).meta["stack"] == stack.current()  # same stack: silent

    other = {**stack.current(), "mujoco": "0.0.1"}
    suite.meta["stack"] = other
    with np.load(suite.save(tmp_path / "other.npz")) as z:  # save() keeps a recorded stack
        assert json.loads(str(z["meta"]))["stack"]["mujoco"] == "0.0.1"
    meta = {**json.loads((tmp_path / "ep" / "metadata.json").read_text()), "stack": other}
    (tmp_path / "ep" / "metadata.json").write_text(json.dumps(meta))
    stack._warned.clear()
    with pytest.warns(stack.StackMismatchWarning) as caught:
        load_suite(tmp_path / "other.npz")
        load_suite(tmp_path / "other.npz")
        read_metadata(tmp_path / "ep")
    assert len(caught) == 1  # once per process for the same pair of stacks
    message = str(caught[0].message)
    assert "mujoco 0.0.1" in message and f"mujoco {stack.current()['mujoco']}" in message


def test_ci_runs_the_readmes_test_command_in_a_fresh_venv():
    readme = (ROOT / "README.md").read_text()
    ci = (ROOT / ".ci" / "run").read_text()
    block = readme.split("Set up and run the tests", 1)[1].split("```bash\n", 1)[1].split("\n```", 1)[0].strip()
    assert block in ci.splitlines(), (block, ci)
    assert "python -m venv" in ci and "mktemp -d" in ci and "-c constraints.txt" in block
    assert "scripts/wheel_smoke.sh" in ci


def test_every_subcommand_is_in_the_readmes_command_table():
    import re

    from maskdp_zoo.cli import COMMANDS

    readme = (ROOT / "README.md").read_text()
    listed = set(re.findall(r"^\| `maskdp-zoo ([a-z-]+)", readme, flags=re.M))
    assert listed == set(COMMANDS), sorted(set(COMMANDS) ^ listed)
