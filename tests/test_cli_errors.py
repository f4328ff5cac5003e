"""Every user error of the command line is one line, `maskdp-zoo <cmd>: error: ...`, exit
code 2, no traceback, and is refused before any work (nothing is written)."""

from __future__ import annotations

import pytest

from maskdp_zoo.cli import COMMANDS, main
from maskdp_zoo.hub import bundled_dir

M = ["--model", "maskdp-walker", "--task", "walker-walk"]
CASES = [
    # eval
    ["eval"],
    ["eval", "--model", "maskdp-walker"],
    ["eval", "--task", "walker-walk"],
    ["eval", "--model", "no-such-model", "--task", "walker-walk"],
    ["eval", "--model", "maskdp-walker", "--task", "walker-fly"],
    ["eval", "--model", "maskdp-walker", "--task", "walkerwalk"],
    ["eval", "--model", "maskdp-walker", "--task", "cheetah-run"],
    ["eval", *M, "--kind", "maze"],
    ["eval", *M, "--mode", "sideways"],
    ["eval", *M, "--seeds", "x"],
    ["eval", *M, "--seeds", "-1"],
    ["eval", *M, "--seeds", "7"],
    ["eval", *M, "--limit", "0"],
    ["eval", *M, "--limit", "abc"],
    ["eval", *M, "--start", "-2"],
    ["eval", *M, "--start", "100000"],
    ["eval", *M, "--kind", "prompt", "--horizon", "0"],
    ["eval", *M, "--kind", "prompt", "--horizon", "2000"],
    ["eval", *M, "--num-envs", "0"],
    ["eval", *M, "--num-envs", "1.5"],
    ["eval", *M, "--threads", "0"],
    ["eval", *M, "--threads", "many"],
    ["eval", *M, "--set", "[1]"],
    ["eval", *M, "--set", "{bad json"],
    ["eval", *M, "--set", '{"context": 8}'],
    ["eval", *M, "--set", '{"no_such_field": 1}'],
    ["eval", *M, "--set", '{"mode": 3}'],
    ["eval", "--model", "/no/such/dir", "--task", "walker-walk"],
    ["eval", *M, "--bogus"],
    # collect
    ["collect"],
    ["collect", "--task", "walker-walk"],
    ["collect", "--task", "walker-walk", "--dataset", "nope"],
    ["collect", "--task", "walker-walk", "--dataset", "heldout", "--out", "x"],
    ["collect", "--task", "walker-walk", "--policy", "/no/such/expert", "--episodes", "1", "--out", "x"],
    ["collect", "--task", "walker-walk", "--policy", "random", "--episodes", "0", "--out", "x"],
    ["collect", "--task", "walker-walk", "--policy", "random", "--episodes", "1", "--noise", "-1", "--out", "x"],
    ["collect", "--task", "walker-walk", "--policy", "random", "--episodes", "1", "--noise", "nan", "--out", "x"],
    ["collect", "--task", "walker-walk", "--policy", "random", "--episodes", "1"],
    ["collect", "--task", "walker-walk", "--policy", "random", "--episodes", "1", "--start-index", "-1", "--out", "x"],
    ["collect", "--task", "moon-walk", "--dataset", "heldout"],
    # suites
    ["suites"],
    ["suites", "--task", "walker-walk", "--episodes", "/no/such/dir"],
    ["suites", "--task", "walker-walk", "--seeds", "-1"],
    ["suites", "--task", "walker-walk", "--kinds", "maze"],
    ["suites", "--task", "walker-walk", "--reference", "oracle"],
    # video
    ["video"],
    ["video", *M, "--kind", "goal", "--out", "v.xyz"],
    ["video", *M, "--kind", "goal", "--out", "v.gif", "--index", "-1"],
    ["video", *M, "--kind", "goal", "--out", "v.gif", "--index", "99999"],
    ["video", *M, "--kind", "goal", "--out", "v.gif", "--width", "0"],
    ["video", *M, "--kind", "goal", "--out", "v.gif", "--height", "-5"],
    ["video", *M, "--kind", "prompt", "--out", "v.gif", "--horizon", "0"],
    ["video", *M, "--kind", "goal", "--out", "v.gif", "--suite", "/no/such/suite.npz"],
    ["video", "--model", "nope", "--task", "walker-walk", "--kind", "goal", "--out", "v.gif"],
    # benchmark
    ["benchmark", "--domain", "walker", "--limit", "-3"],
    ["benchmark", "--domain", "moon"],
    ["benchmark", "--seeds", "x"],
    ["benchmark", "--seeds", "9"],
    ["benchmark", "--num-envs", "0"],
    ["benchmark", "--jobs", "0"],
    ["benchmark", "--horizon", "-1"],
    ["benchmark", "--kind", "maze"],
    # demo
    ["demo", "--trials", "-1"],
    ["demo", "--trials", "0"],
    ["demo", "--episodes", "0"],
    ["demo", "--task", "moon-walk"],
    ["demo", "--seed", "x"],
    # train-zoo
    ["train-zoo"],
    ["train-zoo", "--domain", "walker", "--model", "maskdp", "--steps", "-5"],
    ["train-zoo", "--domain", "walker", "--model", "maskdp", "--batch-size", "0"],
    ["train-zoo", "--domain", "walker", "--model", "maskdp", "--lr", "-1"],
    ["train-zoo", "--domain", "walker", "--model", "maskdp", "--lr", "nan"],
    ["train-zoo", "--domain", "walker", "--model", "maskdp", "--scale", "huge"],
    ["train-zoo", "--domain", "walker", "--model", "maskdp", "--set", "[1]"],
    ["train-zoo", "--domain", "walker", "--model", "maskdp", "--set", '{"no_such": 1}'],
    ["train-zoo", "--domain", "walker", "--model", "maskdp", "--device", "tpu"],
    ["train-zoo", "--domain", "walker", "--model", "maskdp", "--snapshot-at", "x"],
    ["train-zoo", "--domain", "walker", "--model", "maskdp", "--episodes", "0"],
    # train-expert
    ["train-expert"],
    ["train-expert", "--task", "walker-fly"],
    ["demo", "--trials", "101"],
    ["train-expert", "--task", "walker-walk", "--export-dir", str(bundled_dir() / "td3-walker-walk")],
    ["train-expert", "--task", "walker-walk", "--steps", "0"],
    ["train-expert", "--task", "walker-walk", "--steps", "abc"],
    ["train-expert", "--task", "walker-walk", "--batch-size", "0"],
    ["train-expert", "--task", "walker-walk", "--discount", "2"],
    ["train-expert", "--task", "walker-walk", "--hidden-sizes", "a,b"],
    ["train-expert", "--task", "walker-walk", "--exploration-noise", "-1"],
    ["train-expert", "--task", "walker-walk", "--snapshot-at", "-5"],
    ["train-expert", "--task", "walker-walk", "--intrinsic", "rnd"],
    ["train-expert", "--task", "walker-walk", "--intrinsic", "curiosity"],
    ["train-expert", "--evaluate-only", "--export-dir", "/no/such/dir"],
    ["train-expert", "--evaluate-only", "--export-dir", "checkpoints/td3-walker-walk", "--episodes", "0"],
    # export
    ["export"],
    ["export", "--format", "d4rl", "--data", "x", "--id", "a/b-v0"],
    ["export", "--format", "minari", "--data", "/no/such/dir", "--id", "maskdp/x-v0"],
    ["export", "--format", "minari", "--data", "/no/such/dir", "--id", "no-namespace"],
    # finetune
    ["finetune"],
    ["finetune", "--task", "walker-walk"],
    ["finetune", "--task", "walker-walk", "--method", "dqn"],
    ["finetune", "--task", "walker-fly", "--method", "maskdp"],
    ["finetune", "--task", "walker", "--method", "maskdp"],
    ["finetune", "--task", "walker-walk", "--method", "maskdp", "--steps", "0"],
    ["finetune", "--task", "walker-walk", "--method", "maskdp", "--eval-every", "0"],
    ["finetune", "--task", "walker-walk", "--method", "maskdp", "--steps", "100", "--eval-every", "500"],
    ["finetune", "--task", "walker-walk", "--method", "maskdp", "--seed", "-1"],
    ["finetune", "--task", "walker-walk", "--method", "maskdp", "--data-root", "/no/such/dir"],
    # list / top level
    ["list", "--bogus"],
    ["nosuchcommand"],
]


@pytest.mark.parametrize("argv", CASES, ids=" ".join)
def test_user_errors_are_one_line_and_exit_2(argv, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    try:
        code = main(argv)
    except SystemExit as err:  # argparse's own errors
        code = err.code
    err = capsys.readouterr().err
    assert code == 2, err
    lines = [line for line in err.strip().splitlines() if "warn" not in line.lower()]
    prefix = "maskdp-zoo: error: " if argv[0] not in COMMAND_NAMES else f"maskdp-zoo {argv[0]}: error: "
    assert len(lines) == 1 and lines[0].startswith(prefix), err
    assert "Traceback" not in err
    assert not list(tmp_path.iterdir())  # refused before any work


COMMAND_NAMES = set(COMMANDS)


def test_every_subcommand_is_covered():
    assert {argv[0] for argv in CASES} >= COMMAND_NAMES


NOWHERE = "/dev/null/out"  # under a file: no one can make this directory, root included
FT = ["finetune", "--task", "walker-walk", "--method", "mlp-td3", "--steps", "10", "--eval-every", "10"]
UNWRITABLE = [
    ["eval", *M, "--seeds", "0", "--limit", "2", "--out", NOWHERE],
    ["benchmark", "--domain", "walker", "--small", "--out", NOWHERE],
    ["collect", "--task", "walker-walk", "--episodes", "1", "--out", NOWHERE],
    ["collect", "--task", "walker-walk", "--dataset", "heldout", "--episodes", "1", "--root", NOWHERE],
    ["suites", "--task", "walker-walk", "--seeds", "0", "--out", NOWHERE],
    ["video", *M, "--out", NOWHERE + "/v.gif"],
    [*FT, "--run-root", NOWHERE],
    [*FT, "--results-root", NOWHERE],
    [*FT, "--export", NOWHERE],
    ["train-zoo", "--domain", "walker", "--model", "maskdp", "--steps", "1", "--run-root", NOWHERE],
    ["train-zoo", "--domain", "walker", "--model", "maskdp", "--steps", "1", "--export-root", NOWHERE],
    ["train-expert", "--task", "walker-walk", "--steps", "1", "--run-dir", NOWHERE],
    ["train-expert", "--task", "walker-walk", "--steps", "1", "--export-dir", NOWHERE],
    ["train-expert", "--task", "walker-walk", "--steps", "1", "--record-episodes", NOWHERE],
    ["train-expert", "--compose-righting", "a", "--from", "b", "--export-dir", NOWHERE],
    ["export", "--format", "minari", "--data", "data", "--id", "maskdp/x-v0", "--root", NOWHERE],
]


@pytest.mark.parametrize("argv", UNWRITABLE, ids=" ".join)
def test_an_unwritable_output_is_refused_before_any_work(argv, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("MASKDP_ZOO_DATA", str(tmp_path / "datasets"))
    (tmp_path / "data").mkdir()  # what export reads: only its metadata.json is looked at first
    (tmp_path / "data" / "metadata.json").write_text("{}")
    assert main(argv) == 2
    err = capsys.readouterr().err
    lines = [line for line in err.strip().splitlines() if "warn" not in line.lower()]
    assert len(lines) == 1 and NOWHERE in lines[0] and ": cannot write there (Not a directory)" in lines[0], err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["data"]  # nothing made, nothing run


def test_every_output_option_is_checked():
    assert {argv[0] for argv in UNWRITABLE} == COMMAND_NAMES - {"demo", "list"}  # demo writes to a temporary dir
