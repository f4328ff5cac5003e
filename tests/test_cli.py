"""Every subcommand has a useful --help; bad arguments are refused with a clear message."""

from __future__ import annotations

import json

import pytest

from maskdp_zoo.cli import COMMANDS, main


@pytest.mark.parametrize("command", sorted(COMMANDS))
def test_help(command, capsys):
    with pytest.raises(SystemExit) as exit_:
        main([command, "--help"])
    assert exit_.value.code == 0
    out = capsys.readouterr().out
    assert f"maskdp-zoo {command}" in out and len(out) > 200


def test_unknown_task_is_refused(capsys):
    with pytest.raises(SystemExit) as exit_:
        main(["collect", "--task", "dog-walk", "--out", "x"])
    assert exit_.value.code == 2
    assert "unknown domain 'dog': expected one of ['cheetah', 'jaco', 'quadruped', 'walker']" in capsys.readouterr().err


def test_unknown_model_lists_what_is_available():
    with pytest.raises(ValueError, match="unknown model 'maskdp-nowhere'.*Available bundled models"):
        main(["eval", "--model", "maskdp-nowhere", "--task", "walker-walk", "--seeds", "0", "--debug"])


def test_eval_set_overrides_acting_fields(tmp_path, capsys):
    assert (
        main(
            [
                "eval",
                "--model",
                "maskdp-walker",
                "--task",
                "walker-stand",
                "--seeds",
                "0",
                "--limit",
                "2",
                "--set",
                '{"goal_slack": 0, "mode": "open-loop"}',
                "--out",
                str(tmp_path),
            ]
        )
        == 0
    )
    assert 'maskdp-walker {"goal_slack": 0, "mode": "open-loop"}' in capsys.readouterr().out
    with pytest.raises(SystemExit, match="--set needs a JSON object"):
        main(["eval", "--model", "maskdp-walker", "--task", "walker-stand", "--set", "[1]", "--debug"])
    with pytest.raises(ValueError, match="goal_slak"):
        main(
            [
                "eval",
                "--model",
                "maskdp-walker",
                "--task",
                "walker-stand",
                "--seeds",
                "0",
                "--set",
                '{"goal_slak": 0}',
                "--debug",
            ]
        )


def test_eval_start_scores_a_later_slice_of_the_suite(tmp_path):
    def scores(*extra):
        out = tmp_path / "_".join(extra or ("all",))
        assert (
            main(["eval", "--model", "random", "--task", "walker-stand", "--seeds", "0", "--out", str(out), *extra])
            == 0
        )
        (js,) = out.glob("*.json")
        return json.loads(js.read_text())[0]

    whole, tail = scores("--limit", "3"), scores("--start", "1", "--limit", "2")
    assert tail["start"] == 1 and tail["per_seed"]["0"]["episodes"] == 2 and whole["per_seed"]["0"]["episodes"] == 3
    with pytest.raises(ValueError, match="start must index an entry"):
        main(["eval", "--model", "random", "--task", "walker-stand", "--seeds", "0", "--start", "100000", "--debug"])


def test_snapshot_steps_and_conflicting_fields_get_clear_errors(tmp_path, capsys):
    with pytest.raises(SystemExit):
        main(["train-zoo", "--domain", "walker", "--snapshot-at", "5k,10k"])
    assert "expected comma-separated step counts such as 5000,10000; got '5k,10k'" in capsys.readouterr().err
    with pytest.raises(ValueError, match="random policy has no config fields"):
        main(
            [
                "eval",
                "--model",
                "random",
                "--task",
                "walker-stand",
                "--seeds",
                "0",
                "--set",
                '{"goal_slack": 0}',
                "--debug",
            ]
        )
    assert (
        main(
            [
                "eval",
                "--model",
                "maskdp-walker",
                "--task",
                "walker-stand",
                "--seeds",
                "0",
                "--limit",
                "1",
                "--mode",
                "closed-loop",
                "--set",
                '{"mode": "open-loop"}',
                "--out",
                str(tmp_path),
            ]
        )
        == 0
    )


def test_parsing_the_command_line_does_not_import_torch():
    import subprocess
    import sys

    code = "import sys; from maskdp_zoo.cli import build_parser; build_parser(); print('torch' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "False"  # so --help and usage errors answer at once


def test_version_an_empty_list_and_no_third_party_noise(tmp_path, monkeypatch, capsys):
    import subprocess
    import sys

    from maskdp_zoo import __version__
    from maskdp_zoo.cli import main

    with pytest.raises(SystemExit) as done:
        main(["--version"])
    assert done.value.code == 0 and capsys.readouterr().out.strip() == f"maskdp-zoo {__version__}"
    monkeypatch.setenv("MASKDP_ZOO_CHECKPOINTS", str(tmp_path))
    assert main(["list"]) == 1 and "set MASKDP_ZOO_CHECKPOINTS" in capsys.readouterr().err
    argv = ["eval", "--model", "maskdp-cheetah", "--task", "cheetah-run", "--kind", "goal", "--limit", "1"]
    run = subprocess.run(
        [sys.executable, "-m", "maskdp_zoo.cli", *argv, "--seeds", "0", "--out", str(tmp_path / "out")],
        capture_output=True,
        text=True,
        env={k: v for k, v in __import__("os").environ.items() if k != "MASKDP_ZOO_CHECKPOINTS"},
    )
    assert run.returncode == 0, run.stderr
    assert "settotalmass" not in run.stderr  # absl's deprecation note, once per cheetah env, is dropped


def test_eval_json_prints_exactly_the_results_file(tmp_path, capsys):
    argv = ["eval", "--model", "random", "--task", "walker-stand", "--seeds", "0", "--limit", "2"]
    argv += ["--out", str(tmp_path)]
    assert main([*argv, "--json"]) == 0
    out = capsys.readouterr().out
    printed = json.loads(out)
    assert printed == json.loads((tmp_path / "random-walker-stand.json").read_text())
    assert printed[0]["kind"] == "goal" and "intervals" in printed[0]


def test_eval_writes_a_bundled_models_card_and_refuses_what_it_cannot(tmp_path, monkeypatch, capsys):
    import shutil

    from maskdp_zoo.hub import bundled_dir

    shutil.copytree(bundled_dir() / "goal-mlp-walker", tmp_path / "goal-mlp-walker")
    monkeypatch.setenv("MASKDP_ZOO_CHECKPOINTS", str(tmp_path))
    args = ["eval", "--model", "goal-mlp-walker", "--task", "walker-stand", "--seeds", "0", "--limit", "3"]
    assert main([*args, "--out", str(tmp_path / "out"), "--update-cards"]) == 0
    card = (tmp_path / "goal-mlp-walker" / "README.md").read_text()
    assert "Printed by `maskdp-zoo eval --model goal-mlp-walker --task walker-stand" in card
    rows = json.loads((tmp_path / "goal-mlp-walker" / "results.json").read_text())
    assert [(r["task"], r["kind"], r["limit"]) for r in rows if r["command"].startswith("maskdp-zoo eval")] == [
        ("walker-stand", "goal", 3)
    ]
    capsys.readouterr()
    assert main([*args, "--update-cards", "--set", '{"goal_slack": 0}']) == 2
    assert "no --set" in capsys.readouterr().err
    assert main(["eval", "--model", "random", "--task", "walker-stand", "--update-cards"]) == 2
    assert "give a bundled --model" in capsys.readouterr().err


def _files(folder):
    return {p.relative_to(folder): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def test_suites_never_replace_the_bundled_ones_unless_asked(tmp_path, monkeypatch, capsys):
    import maskdp_envs.suite as suite_mod

    bundled = tmp_path / "bundled"  # a stand-in for envs/suites, holding a copy of a real suite
    bundled.mkdir()
    (bundled / "walker-walk-goal-s0.npz").write_bytes((suite_mod.BUNDLED_DIR / "walker-walk-goal-s0.npz").read_bytes())
    monkeypatch.setattr(suite_mod, "BUNDLED_DIR", bundled)
    monkeypatch.chdir(tmp_path)
    eps = tmp_path / "eps"
    assert main(["collect", "--task", "walker-walk", "--episodes", "1", "--out", str(eps)]) == 0
    before = _files(bundled)
    suites = ["suites", "--task", "walker-walk", "--episodes", str(eps), "--seeds", "0", "--kinds", "goal"]
    assert main(suites) == 0  # by default into results/suites, not the bundle
    assert _files(bundled) == before and (tmp_path / "results/suites/walker-walk-goal-s0.npz").is_file()
    capsys.readouterr()
    assert main([*suites, "--out", str(bundled)]) == 2  # over a bundled suite: only when asked
    assert "--overwrite-bundled" in capsys.readouterr().err and _files(bundled) == before
    assert main([*suites, "--overwrite-bundled", "--out", str(tmp_path / "elsewhere")]) == 2
    assert main([*suites, "--overwrite-bundled"]) == 0
    assert _files(bundled) != before
    # and a user evaluates on the suites they built
    capsys.readouterr()
    argv = ["eval", "--model", "random", "--task", "walker-walk", "--seeds", "0", "--limit", "2"]
    assert main([*argv, "--suite-dir", "results/suites", "--out", str(tmp_path / "ev")]) == 0
    assert "; suites from results/suites" in capsys.readouterr().out


def test_evaluate_only_measures_and_compares_and_writes_only_with_update_card(tmp_path, capsys):
    import shutil

    from maskdp_zoo.hub import bundled_dir

    expert = tmp_path / "td3-walker-walk"
    shutil.copytree(bundled_dir() / "td3-walker-walk", expert)
    before = _files(expert)
    argv = ["train-expert", "--evaluate-only", "--export-dir", str(expert), "--episodes", "1", "--seed", "0"]
    assert main(argv) == 0
    out = capsys.readouterr().out
    assert "mean return 984.1 ± 0.0 over 1 deterministic" in out
    assert "the card states 932.3 ± 29.0 over 10 episodes (seeds 0..9); pass --episodes 10 --seed 0" in out
    assert _files(expert) == before  # a check changes nothing
    assert main([*argv, "--update-card"]) == 0
    assert json.loads((expert / "config.json").read_text())["eval_episodes"] == 1
    assert "**984.1 ± 0.0**" in (expert / "README.md").read_text()
    capsys.readouterr()
    assert main(argv) == 0
    assert "the card states 984.1 ± 0.0 over 1 episode (seeds 0..0): the same returns" in capsys.readouterr().out
    assert main(["train-expert", "--task", "walker-walk", "--update-card"]) == 2
    assert "add --evaluate-only" in capsys.readouterr().err


def test_collect_takes_a_bundled_expert_by_name(tmp_path, capsys):
    out = tmp_path / "ww"
    argv = ["collect", "--task", "walker-walk", "--policy", "td3-walker-walk", "--episodes", "1", "--out", str(out)]
    assert main(argv) == 0
    assert json.loads((out / "metadata.json").read_text())["policy"] == "td3-walker-walk"
    assert len(list(out.glob("episode_*.npz"))) == 1


def test_collect_continues_its_own_collection_and_refuses_to_mix_another(tmp_path, capsys):
    out = tmp_path / "ww"
    argv = ["collect", "--task", "walker-walk", "--episodes", "1", "--out", str(out)]
    assert main(argv) == 0
    assert main([*argv, "--start-index", "1"]) == 0  # the same collection, more episodes
    assert json.loads((out / "metadata.json").read_text())["episodes"] == 2
    before = sorted(p.name for p in out.iterdir())
    assert main([*argv, "--policy", "td3-walker-walk"]) == 2
    assert "already holds 2 episodes of another collection" in capsys.readouterr().err
    assert main([*argv, "--noise", "0.1"]) == 2
    assert sorted(p.name for p in out.iterdir()) == before


def test_a_collection_stopped_part_way_is_continued_by_the_same_command(tmp_path, monkeypatch, capsys):
    import maskdp_zoo.data as data

    out = tmp_path / "ww"
    argv = ["collect", "--task", "walker-walk", "--episodes", "2", "--out", str(out)]
    real = data.collect

    def stopped_after_one(env, policy, episodes, *args, **kwargs):
        real(env, policy, 1, *args, **kwargs)
        raise KeyboardInterrupt

    monkeypatch.setattr(data, "collect", stopped_after_one)
    assert main(argv) == 130
    assert json.loads((out / "metadata.json").read_text())["policy"] == "random"  # recorded before the episodes
    monkeypatch.setattr(data, "collect", real)
    assert main(argv) == 0
    assert json.loads((out / "metadata.json").read_text())["episodes"] == 2 == len(list(out.glob("episode_*.npz")))


def test_eval_reports_the_entries_it_evaluated(tmp_path, capsys):
    argv = ["eval", "--model", "random", "--task", "walker-stand", "--seeds", "0", "--out", str(tmp_path)]
    assert main([*argv, "--start", "299", "--limit", "2"]) == 0  # the goal suite has 300 entries: 1 is left
    out = capsys.readouterr().out
    assert "; entries 299-299 (1 per suite)" in out and "first 2 entries" not in out
    assert main([*argv, "--limit", "2"]) == 0
    assert "; first 2 entries per suite" in capsys.readouterr().out


def test_an_error_starts_on_its_own_line_after_a_progress_bar(tmp_path, capsys, monkeypatch):
    from maskdp_zoo.policies.baselines import GoalMLP

    def failing(self, obs, kind):
        raise ValueError("a failure inside the rollout")

    monkeypatch.setattr(GoalMLP, "_act_batch", failing)
    argv = ["eval", "--model", "goal-mlp-walker", "--task", "walker-walk", "--kind", "goal", "--seeds", "0"]
    assert main([*argv, "--limit", "2", "--out", str(tmp_path)]) == 2  # fails inside the first rollout
    err = capsys.readouterr().err
    at = err.index("maskdp-zoo eval: error: a failure inside the rollout")
    assert "0/2" in err[:at] and err[at - 1] in "\r\n", repr(err)


def test_a_model_is_refused_before_any_rollout_in_an_env_kind_it_cannot_act_in(tmp_path, capsys):
    argv = ["eval", "--model", "goal-mlp-walker", "--task", "walker-walk", "--kind", "prompt", "--seeds", "0"]
    assert main([*argv, "--limit", "2", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "maskdp-zoo eval: error: GoalMLP acts in ['goal', 'multigoal'] envs, not in a prompt env" in err
    assert "0/2" not in err


def test_benchmark_targets_count_the_tasks_benchmarked():
    from maskdp_zoo.evaluation.report import targets

    def rows(tasks, wins):
        return [
            {"kind": "goal", "task": t, "method": m, "summary": {"distance": {"mean": d, "std": 0.0}}}
            for i, t in enumerate(tasks)
            for m, d in (("MaskDP (closed)", 1.0 if i < wins else 3.0), ("Goal-MLP", 2.0), ("Goal-GPT", 2.0))
        ]

    eight = [f"walker-t{i}" for i in range(8)]
    text = targets(rows(eight, 5))
    assert "in 5 of 8 tasks: walker-t0, walker-t1" in text and "(target: at least 6 of 8 tasks, 5/7 of them)" in text
    assert "(target: at least 5 of 7 tasks, 5/7 of them)" in targets(rows(eight[:7], 5))
    assert "(target: at least 3 of 3 tasks, 5/7 of them)" in targets(rows(eight[:3], 3))


def test_list_names_an_unreadable_checkpoint_and_lists_the_others(tmp_path, monkeypatch, capsys):
    import shutil

    from maskdp_zoo.hub import bundled_dir

    shutil.copytree(bundled_dir() / "maskdp-walker", tmp_path / "maskdp-walker")
    (tmp_path / "broken").mkdir()
    (tmp_path / "broken" / "config.json").write_text("[1, 2]")
    monkeypatch.setenv("MASKDP_ZOO_CHECKPOINTS", str(tmp_path))
    assert main(["list"]) == 1
    captured = capsys.readouterr()
    assert "broken         unreadable: broken/config.json holds a JSON list" in captured.out
    assert "maskdp-walker  maskdp  walker" in captured.out
    assert "1 checkpoint(s) could not be read: broken" in captured.err


def test_list_answers_without_importing_torch():
    """The bundled checkpoints are read from their config.json files: `maskdp-zoo list` skips
    torch's import, about a second and a half of every other command's start."""
    import subprocess
    import sys

    code = "import sys; from maskdp_zoo.cli import main; assert main(['list']) == 0; assert 'torch' not in sys.modules"
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
    assert "maskdp-walker" in run.stdout


def test_eval_json_updates_cards_names_a_folder_by_its_name_and_checks_every_suite_first(tmp_path, monkeypatch, capsys):
    import shutil

    from maskdp_zoo.hub import bundled_dir

    shutil.copytree(bundled_dir() / "goal-mlp-walker", tmp_path / "goal-mlp-walker")
    monkeypatch.setenv("MASKDP_ZOO_CHECKPOINTS", str(tmp_path))
    args = ["eval", "--model", "goal-mlp-walker", "--task", "walker-stand", "--seeds", "0", "--limit", "2"]
    assert main([*args, "--out", str(tmp_path / "out"), "--json", "--update-cards"]) == 0
    assert "updated" in capsys.readouterr().err
    assert (tmp_path / "goal-mlp-walker" / "results.json").exists()
    monkeypatch.chdir(tmp_path)
    folder = ["eval", "--model", "./goal-mlp-walker/", "--task", "walker-stand", "--seeds", "0", "--limit", "1"]
    assert main([*folder, "--out", "named"]) == 0
    assert sorted(p.name for p in (tmp_path / "named").iterdir()) == [
        "goal-mlp-walker-walker-stand.json",
        "goal-mlp-walker-walker-stand.md",
    ]
    capsys.readouterr()
    assert main([*args[:-4], "--seeds", "0", "7", "--out", "x"]) == 2
    err = capsys.readouterr().err
    assert "no suite walker-stand-goal-s7 in the bundle" in err and "--suite-dir" in err
    assert main([*args, "--kind", "goal", "goal"]) == 2
    assert "--kind lists goal more than once" in capsys.readouterr().err


def test_benchmark_removes_charts_of_an_earlier_run_and_a_closed_pipe_is_quiet(tmp_path, monkeypatch, capsys):
    import sys

    from maskdp_zoo.commands.benchmark import stale_charts

    (tmp_path / "single_goal.png").write_bytes(b"old")
    (tmp_path / "prompt_20_profile.png").write_bytes(b"old")
    (tmp_path / "mine.png").write_bytes(b"a user's own file")
    drawn = [tmp_path / "single_goal.png"]
    assert stale_charts(tmp_path, drawn) == [tmp_path / "prompt_20_profile.png"]

    class ClosedPipe:  # stdout of `maskdp-zoo list | head -1` once head has exited
        def write(self, text):
            raise BrokenPipeError(32, "Broken pipe")

        def flush(self):
            pass

    monkeypatch.setattr(sys, "stdout", ClosedPipe())
    assert main(["list", "--json"]) == 1
    assert capsys.readouterr().err == ""
