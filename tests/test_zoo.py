"""The zoo pipeline end to end at a tiny scale: experts -> datasets -> four models -> suites ->
benchmark tables and charts -> a video."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch
from safetensors.torch import load_file

import maskdp_envs.suite as suite_mod
import maskdp_zoo
from maskdp_envs import kernels
from maskdp_zoo.cli import main as cli
from maskdp_zoo.evaluation.plots import all_charts
from maskdp_zoo.evaluation.report import write
from maskdp_zoo.evaluation.video import record
from maskdp_zoo.experts.export import export_actor
from maskdp_zoo.experts.td3 import Actor
from maskdp_zoo.zoo.benchmark import run_benchmark
from maskdp_zoo.zoo.train import MODEL_TYPES, train_zoo_model


@pytest.fixture(scope="module")
def zoo(tmp_path_factory):
    root = tmp_path_factory.mktemp("zoo")
    mp = pytest.MonkeyPatch()
    mp.setenv("MASKDP_ZOO_CHECKPOINTS", str(root / "checkpoints"))
    mp.setenv("MASKDP_ZOO_DATA", str(root / "data"))
    mp.setattr(suite_mod, "BUNDLED_DIR", root / "suites")
    torch.manual_seed(0)
    for task in ("run", "run_backward"):
        export_actor(Actor(17, 6), root / "checkpoints" / f"td3-cheetah-{task}", {"domain": "cheetah", "task": task})
    for model_type in MODEL_TYPES:
        train_zoo_model(
            model_type,
            "cheetah",
            steps=20,
            batch_size=8,
            lr=1e-3,
            scale="tiny",
            episodes=1,
            run_root=root / "runs",
            progress=False,
        )
    assert cli(["collect", "--task", "cheetah", "--dataset", "heldout", "--episodes", "1"]) == 0
    assert cli(["suites", "--task", "cheetah", "--seeds", "0", "--overwrite-bundled"]) == 0
    yield root
    mp.undo()


def test_zoo_checkpoints_are_fp16_with_cards_and_load_by_name(zoo):
    names = {m["name"] for m in maskdp_zoo.list_models()}
    assert {"maskdp-cheetah", "goal-mlp-cheetah", "goal-gpt-cheetah", "gpt-cheetah"} <= names
    w = load_file(str(zoo / "checkpoints" / "maskdp-cheetah" / "model.safetensors"))
    assert w["model.state_embed.weight"].dtype == torch.float16
    card = (zoo / "checkpoints" / "maskdp-cheetah" / "README.md").read_text()
    assert "cheetah-run, cheetah-run_backward" in card and "20 steps, batch 8" in card
    assert kernels.cpu_isa() in card.split("; CPU kernels: ")[1].splitlines()[0]  # the code path of these weights
    assert json.loads((zoo / "checkpoints" / "gpt-cheetah" / "training.json").read_text())["steps"] == 20
    assert type(maskdp_zoo.from_pretrained("goal-gpt-cheetah")).__name__ == "GoalGPT"


def test_benchmark_writes_tables_and_charts(zoo, tmp_path):
    bench = run_benchmark(
        ("cheetah",), seeds=(0,), limit=2, num_envs=2, horizons=(20,), progress=False, log=lambda *_: None
    )
    methods = {(r["kind"], r["method"]) for r in bench["results"]}
    assert ("goal", "MaskDP (closed)") in methods and ("multigoal", "Goal-GPT") in methods
    assert ("prompt", "GPT") in methods and ("prompt", "MaskDP (open)") in methods
    assert bench["missing"] == []
    js, md = write(bench["results"], tmp_path)
    text = md.read_text()
    assert "| cheetah-run_backward | Goal-MLP |" in text and "Skill prompting" in text
    charts = all_charts(bench["results"], tmp_path)
    stems = ["single_goal", "multi_goal", "prompt_20"]  # bars, rliable intervals, performance profiles
    assert sorted(p.name for p in charts) == sorted(
        f"{s}{x}.png" for s in stems for x in ("", "_intervals", "_profile")
    )
    assert all(p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" for p in charts)


def test_video_is_written_at_the_env_fps(zoo, tmp_path):
    policy = maskdp_zoo.from_pretrained("maskdp-cheetah")
    info = record(policy, "cheetah", "run", "goal", tmp_path / "v.gif", index=0, width=64, height=48)
    assert info["fps"] == pytest.approx(100.0) and info["shape"] == [48, 128, 3]  # scene | goal
    suite = suite_mod.load_suite(zoo / "suites" / "cheetah-run-goal-s0.npz")
    assert info["frames"] == suite.arrays["budget"][0] + 1
    import imageio.v2 as imageio
    from PIL import Image

    frames = imageio.mimread(tmp_path / "v.gif")
    assert len(frames) == (info["frames"] + 1) // 2 and np.asarray(frames[0]).shape[:2] == (48, 128)  # every 2nd
    with Image.open(tmp_path / "v.gif") as gif:  # plays in real time: frames / fps, to within one GIF frame
        durations = []
        for k in range(gif.n_frames):
            gif.seek(k)
            durations.append(gif.info["duration"])
    assert set(durations) == {20} and abs(sum(durations) / 1000 - info["frames"] / 100.0) <= 0.02
    with pytest.raises(ValueError, match=".gif or .mp4"):
        record(policy, "cheetah", "run", "goal", tmp_path / "v.avi")


def test_gif_frame_choice_plays_in_real_time():
    from maskdp_zoo.evaluation.video import gif_frames

    for fps, step, delay in ((40, 2, 5), (100, 2, 2), (50, 1, 2)):  # walker, cheetah, quadruped
        picked, d = gif_frames(201, fps)
        assert d == delay and picked == list(range(0, 201, step))
    picked, d = gif_frames(300, 66.6667)  # no exact step: frames picked by time
    assert d == 2 and abs(len(picked) * d / 100 - 300 / 66.6667) <= 0.02


def test_benchmark_update_cards_writes_each_models_results_and_command(zoo, tmp_path):
    argv = [
        "benchmark",
        "--domain",
        "cheetah",
        "--kind",
        "goal",
        "--seeds",
        "0",
        "--limit",
        "2",
        "--num-envs",
        "2",
        "--out",
        str(tmp_path),
        "--no-plots",
        "--update-cards",
    ]
    assert cli(argv) == 0
    card = (zoo / "checkpoints" / "goal-mlp-cheetah" / "README.md").read_text()
    assert "## Training" in card and "20 steps, batch 8" in card  # the rest of the card is kept
    assert f"Printed by `maskdp-zoo {' '.join(argv)}`" in card
    results = card.split("## Results")[1]
    assert "| cheetah-run | Goal-MLP | " in card and "| MaskDP" not in results  # its own rows only
    # ... and its calls against the other methods of the run, by interval
    rows = json.loads((zoo / "checkpoints" / "goal-mlp-cheetah" / "results.json").read_text())
    assert set(rows[0]["calls"]) == {"MaskDP (closed)", "MaskDP (open)", "Goal-GPT"}
    said = {"better": "better than", "worse": "worse than", "overlap": "overlaps"}[rows[0]["calls"]["Goal-GPT"]]
    assert f"{rows[0]['task']}: Goal-MLP " in results and f"{said} Goal-GPT" in results
    assert card.count("## Results") == 1 and "Not measured yet" not in card
    maskdp_card = (zoo / "checkpoints" / "maskdp-cheetah" / "README.md").read_text()
    assert "| cheetah-run_backward | MaskDP (open) | " in maskdp_card
    # a second command measuring another kind adds its rows; the goal rows and their command stay
    argv2 = argv[: argv.index("--kind") + 1] + ["prompt"] + argv[argv.index("--kind") + 2 :]
    assert cli(argv2) == 0
    maskdp_card = (zoo / "checkpoints" / "maskdp-cheetah" / "README.md").read_text()
    assert (
        f"Printed by `maskdp-zoo {' '.join(argv)}`" in maskdp_card
        and f"Printed by `maskdp-zoo {' '.join(argv2)}`" in maskdp_card
    )
    assert "| cheetah-run_backward | MaskDP (open) | " in maskdp_card and "Skill prompting" in maskdp_card
    rows = json.loads((zoo / "checkpoints" / "maskdp-cheetah" / "results.json").read_text())
    assert {r["kind"] for r in rows} == {"goal", "prompt"} and len(rows) == len(
        {(r["kind"], r["task"], r["method"], r["horizon"]) for r in rows}
    )


def test_a_retrained_models_card_drops_the_results_of_its_old_weights(zoo, tmp_path):
    from maskdp_zoo.zoo.cards import update_cards

    folder = tmp_path / "goal-mlp-cheetah"
    kw = dict(
        batch_size=8, lr=1e-3, scale="tiny", episodes=1, run_root=tmp_path / "runs", export_root=folder, progress=False
    )
    train_zoo_model("goal-mlp", "cheetah", steps=10, **kw)
    row = {
        "model": "goal-mlp-cheetah",
        "kind": "goal",
        "task": "cheetah-run",
        "method": "Goal-MLP",
        "horizon": None,
        "seeds": [0],
        "limit": 2,
        "per_seed": {"0": {"distance": 3.0, "episodes": 2}},
        "summary": {"distance": {"mean": 3.0, "std": 0.0}},
    }
    update_cards([row], "first command", root=tmp_path)
    (folder / "training.json").unlink()  # forces a re-export of the same weights: their results stay
    train_zoo_model("goal-mlp", "cheetah", steps=10, **kw)
    assert "first command" in (folder / "README.md").read_text()
    train_zoo_model("goal-mlp", "cheetah", steps=25, **kw)  # trained on: new weights in the same folder
    assert "first command" not in (folder / "README.md").read_text()
    update_cards([{**row, "task": "cheetah-run_backward"}], "second command", root=tmp_path)
    rows = json.loads((folder / "results.json").read_text())
    assert [r["command"] for r in rows] == ["second command"]  # the old weights' row is gone
    card = (folder / "README.md").read_text()
    assert "first command" not in card and "second command" in card


def test_a_card_drops_the_results_of_acting_fields_its_config_no_longer_has(zoo, tmp_path):
    from maskdp_zoo.zoo.cards import render_card, update_cards

    folder = tmp_path / "maskdp-cheetah"
    train_zoo_model(
        "maskdp",
        "cheetah",
        steps=10,
        batch_size=8,
        lr=1e-3,
        scale="tiny",
        episodes=1,
        run_root=tmp_path / "runs",
        export_root=folder,
        progress=False,
    )
    row = {
        "model": "maskdp-cheetah",
        "kind": "goal",
        "task": "cheetah-run",
        "method": "MaskDP (closed)",
        "horizon": None,
        "seeds": [0],
        "limit": 2,
        "per_seed": {"0": {"distance": 3.0, "episodes": 2}},
        "summary": {"distance": {"mean": 3.0, "std": 0.0}},
    }
    update_cards([row], "first command", root=tmp_path)
    card = (folder / "README.md").read_text()
    assert 'Printed by `first command`, acting with {"goal_history": 0, "goal_slack": 0' in card
    config = json.loads((folder / "config.json").read_text())
    config["acting"]["goal_history"] = 4  # acts differently now
    (folder / "config.json").write_text(json.dumps(config))
    render_card(folder)
    assert "first command" not in (folder / "README.md").read_text()
    assert "Not measured yet" in (folder / "README.md").read_text()
    assert json.loads((folder / "results.json").read_text())[0]["acting"]["goal_history"] == 0  # kept on file
    update_cards([{**row, "task": "cheetah-run_backward"}], "second command", root=tmp_path)
    card = (folder / "README.md").read_text()
    assert "first command" not in card and '"goal_history": 4' in card


def test_replace_section_keeps_the_sections_after_results():
    from maskdp_zoo.zoo.cards import replace_section

    card = "# m\n\n## Training\n\nx\n\n## Results\n\nold\n\n## License\n\nMIT\n"
    new = replace_section(card, "## Results\n\nnew\n")
    assert new == "# m\n\n## Training\n\nx\n\n## Results\n\nnew\n\n## License\n\nMIT\n"
    assert replace_section("# m\n", "## Results\n\nnew\n") == "# m\n\n## Results\n\nnew\n"


def test_rerunning_a_finished_model_keeps_its_export_and_card(zoo, tmp_path):
    import shutil

    from maskdp_zoo.zoo.train import already_exported

    out = tmp_path / "gpt-cheetah"
    shutil.copytree(zoo / "checkpoints" / "gpt-cheetah", out)
    card = out / "README.md"
    card.write_text(card.read_text() + "\nmeasured since\n")
    weights = (out / "model.safetensors").read_bytes()
    again = train_zoo_model(
        "gpt",
        "cheetah",
        steps=20,
        batch_size=8,
        lr=1e-3,
        scale="tiny",
        episodes=1,
        run_root=zoo / "runs",
        export_root=out,
        progress=False,
    )
    assert (
        again == out
        and card.read_text().endswith("measured since\n")
        and (out / "model.safetensors").read_bytes() == weights
    )
    config = json.loads((out / "config.json").read_text())
    trained_on = json.loads((out / "training.json").read_text())["data"]
    assert set(trained_on) == {"cheetah-run", "cheetah-run_backward"}
    recipe = dict(steps=20, batch_size=8, lr=1e-3, seed=0, scale="tiny", data=trained_on)
    assert already_exported(out, config, **recipe)
    rebuilt = {**trained_on, "cheetah-run": "0" * 64}  # that task's data was rebuilt (on a new expert, say)
    assert not already_exported(out, config, **{**recipe, "data": rebuilt})
    assert not already_exported(out, config, **{**recipe, "data": {}})
    assert not already_exported(out, config, **{**recipe, "steps": 40})  # a longer budget trains on
    assert not already_exported(out, {**config, "width": 64}, **recipe)  # another config retrains
    legacy = {k: v for k, v in json.loads((out / "training.json").read_text()).items() if k != "data"}
    (out / "training.json").write_text(json.dumps(legacy))  # an export that does not say what it was trained on
    assert not already_exported(out, config, **recipe)
    mdp = json.loads((zoo / "checkpoints" / "maskdp-cheetah" / "config.json").read_text())
    shutil.copytree(zoo / "checkpoints" / "maskdp-cheetah", tmp_path / "maskdp-cheetah")
    (tmp_path / "maskdp-cheetah" / "config.json").write_text(
        json.dumps({k: v for k, v in mdp.items() if k != "query_window"})
    )
    training = json.loads((tmp_path / "maskdp-cheetah" / "training.json").read_text())
    (tmp_path / "maskdp-cheetah" / "training.json").write_text(json.dumps({**training, **recipe}))
    assert already_exported(tmp_path / "maskdp-cheetah", {**mdp, "goal_slack": 7}, **recipe)  # acting fields and
    # fields added since (at their defaults) need no retraining
    assert not already_exported(tmp_path / "nothing-here", config, **recipe)


def test_the_same_seed_trains_the_same_weights(zoo, tmp_path):
    from safetensors.torch import load_file

    outs = [
        train_zoo_model(
            "goal-mlp",
            "cheetah",
            steps=5,
            batch_size=8,
            lr=1e-3,
            scale="tiny",
            episodes=1,
            run_root=tmp_path / f"runs{i}",
            export_root=tmp_path / f"out{i}",
            progress=False,
        )
        for i in range(2)
    ]  # the second starts from another global RNG state: the seed must decide
    a, b = (load_file(o / "model.safetensors") for o in outs)
    assert a.keys() == b.keys() and all(torch.equal(a[k], b[k]) for k in a)


def test_benchmark_skips_a_domain_without_zoo_models(zoo):
    logs = []
    bench = run_benchmark(("walker",), kinds=("goal",), seeds=(0,), limit=1, progress=False, log=logs.append)
    assert (
        bench["results"] == []
        and "maskdp-walker" in bench["missing"]
        and logs == ["walker: no zoo model bundled; skipped"]
    )


def test_train_zoo_cli_trains_on_the_named_device_and_exports_to_the_cpu(zoo, tmp_path, capsys):
    argv = [
        "train-zoo",
        "--domain",
        "cheetah",
        "--model",
        "goal-mlp",
        "--scale",
        "tiny",
        "--steps",
        "20",
        "--batch-size",
        "8",
        "--lr",
        "2e-3",
        "--episodes",
        "1",
        "--run-root",
        str(tmp_path),
        "--device",
        "cpu",
    ]
    assert cli(argv) == 2  # it would replace the bundled model
    assert "replaces the bundled goal-mlp-cheetah; pass --export-root" in capsys.readouterr().err
    assert cli([*argv, "--overwrite-bundled"]) == 0
    training = json.loads((zoo / "checkpoints" / "goal-mlp-cheetah" / "training.json").read_text())
    assert training["device"] == "cpu" and training["lr"] == 2e-3
    assert type(maskdp_zoo.from_pretrained("goal-mlp-cheetah")).__name__ == "GoalMLP"


def test_train_zoo_on_two_processes_trains_the_weights_of_one(zoo, tmp_path):
    argv = ["train-zoo", "--domain", "cheetah", "--model", "goal-mlp", "gpt", "--scale", "tiny", "--steps", "12"]
    argv += ["--batch-size", "8", "--episodes", "1"]
    for jobs in (1, 2):
        roots = ["--run-root", str(tmp_path / f"runs{jobs}"), "--export-root", str(tmp_path / f"out{jobs}")]
        assert cli([*argv, *roots, "--jobs", str(jobs)]) == 0
    for name in ("goal-mlp-cheetah", "gpt-cheetah"):
        one, two = (load_file(tmp_path / f"out{j}" / name / "model.safetensors") for j in (1, 2))
        assert one.keys() == two.keys() and all(torch.equal(one[k], two[k]) for k in one)
        logs = [(tmp_path / f"runs{j}" / name / "log.csv").read_text().splitlines() for j in (1, 2)]
        assert [row.rsplit(",", 1)[0] for row in logs[0]] == [row.rsplit(",", 1)[0] for row in logs[1]]


def test_train_zoo_cli_defaults_to_the_domains_zoo_budget(zoo, tmp_path, monkeypatch):
    import maskdp_zoo.zoo.train as zoo_train

    monkeypatch.setitem(zoo_train.ZOO_STEPS, "cheetah", 7)  # the real budget is tens of thousands of steps
    argv = [
        "train-zoo",
        "--domain",
        "cheetah",
        "--model",
        "goal-mlp",
        "--scale",
        "tiny",
        "--batch-size",
        "8",
        "--episodes",
        "1",
        "--run-root",
        str(tmp_path / "r"),
        "--export-root",
        str(tmp_path / "x"),
    ]
    assert cli(argv) == 0
    assert json.loads((tmp_path / "x" / "goal-mlp-cheetah" / "training.json").read_text())["steps"] == 7


def test_train_zoo_set_trains_a_variant_apart_from_the_zoo(zoo, tmp_path):
    argv = [
        "train-zoo",
        "--domain",
        "cheetah",
        "--model",
        "maskdp",
        "--scale",
        "tiny",
        "--steps",
        "10",
        "--batch-size",
        "8",
        "--episodes",
        "1",
        "--set",
        '{"loss": "masked"}',
    ]
    for extra in ([], ["--export-root", str(tmp_path / "x")], ["--run-root", str(tmp_path / "r")]):
        with pytest.raises(SystemExit, match="own --run-root"):  # it would resume or replace the zoo's model
            cli(argv + extra + ["--debug"])
    with pytest.raises(SystemExit, match="name one with --model"):
        cli(
            argv[:4]
            + ["maskdp", "gpt"]
            + argv[5:]
            + ["--run-root", str(tmp_path / "r"), "--export-root", "x", "--debug"]
        )
    assert cli(argv + ["--run-root", str(tmp_path / "r"), "--export-root", str(tmp_path / "x")]) == 0
    config = json.loads((tmp_path / "x" / "maskdp-cheetah" / "config.json").read_text())
    assert config["loss"] == "masked"
    assert json.loads((zoo / "checkpoints" / "maskdp-cheetah" / "config.json").read_text())["loss"] == "total"


def test_a_resumed_models_card_gives_the_wall_time_of_all_its_calls(zoo, tmp_path):
    kw = dict(batch_size=8, lr=1e-3, scale="tiny", episodes=1, run_root=tmp_path / "runs", progress=False)
    first = train_zoo_model("goal-mlp", "cheetah", steps=10, export_root=tmp_path / "a", **kw)
    second = train_zoo_model("goal-mlp", "cheetah", steps=20, export_root=tmp_path / "b", **kw)  # resumes at 10
    t1, t2 = (json.loads((d / "training.json").read_text()) for d in (first, second))
    assert t2["final_log"]["step"] == 20
    w1, w2 = t1["final_log"]["wall_time_s"], t2["final_log"]["wall_time_s"]
    assert w2 > w1 > 0 and t2["wall_time_s_total"] == round(w2, 1)  # the second call adds to the first's time
    assert "in all, summed over resumed calls" in (second / "README.md").read_text().replace("\n", " ")
    with pytest.raises(ValueError, match=r"trained with another recipe \(run, this call\): \{'lr': \(0.001, 0.05\)\}"):
        train_zoo_model("goal-mlp", "cheetah", steps=20, export_root=tmp_path / "c", **{**kw, "lr": 0.05})
    assert not (tmp_path / "c").exists()  # refused before anything is trained or exported


def test_a_run_begun_before_seeding_says_its_initial_weights_were_not_seeded(zoo, tmp_path):
    kw = dict(batch_size=8, lr=1e-3, scale="tiny", episodes=1, run_root=tmp_path / "runs", progress=False)
    out = train_zoo_model("goal-mlp", "cheetah", steps=10, export_root=tmp_path / "a", **kw)
    assert "initial weights: drawn from seed 0" in (out / "README.md").read_text()
    # as in a run saved before runs recorded their initial seed:
    (tmp_path / "runs" / "goal-mlp-cheetah" / "init.json").unlink()
    out = train_zoo_model("goal-mlp", "cheetah", steps=20, export_root=tmp_path / "b", **kw)
    assert "initial weights: not seeded" in (out / "README.md").read_text()
    assert json.loads((out / "training.json").read_text())["initial_weights_seeded"] is False


def test_mp4_without_ffmpeg_names_the_extra(tmp_path, monkeypatch):
    import importlib.util

    real = importlib.util.find_spec
    monkeypatch.setattr(
        importlib.util, "find_spec", lambda name, *a: None if name == "imageio_ffmpeg" else real(name, *a)
    )
    with pytest.raises(ValueError, match=r"pip install 'maskdp-zoo\[video\]'"):
        record(None, "cheetah", "run", "goal", tmp_path / "v.mp4")
    assert not list(tmp_path.iterdir())  # refused before any rollout


def test_models_of_other_pretraining_data_carry_it_and_their_size_in_the_name():
    from maskdp_zoo.models.configs import preset
    from maskdp_zoo.zoo.train import zoo_name

    assert zoo_name("maskdp", "walker") == zoo_name("maskdp", "walker", "near-expert", "paper") == "maskdp-walker"
    assert zoo_name("maskdp", "walker", "mixed", "zoo") == "maskdp-mixed-small-walker"
    assert zoo_name("goal-gpt", "quadruped", "mixed", "large") == "goal-gpt-mixed-large-quadruped"
    small, large = preset("maskdp", "zoo"), preset("maskdp", "large")
    assert small.encoder_depth + small.decoder_depth == 3 and large.encoder_depth + large.decoder_depth == 5
    assert (preset("goal-gpt", "zoo").depth, preset("goal-gpt", "large").depth) == (3, 5)
    assert large.acting == small.acting and large.width == small.width


def test_a_missing_domain_lists_only_the_models_its_kinds_use_and_unscored_horizons_get_no_chart(tmp_path):
    from maskdp_zoo.evaluation.plots import all_charts
    from maskdp_zoo.zoo.benchmark import plan

    _, missing = plan(("cheetah",), ("goal",), (60,), {"maskdp-walker"})
    assert missing == ["goal-gpt-cheetah", "goal-mlp-cheetah", "maskdp-cheetah"]  # no gpt-cheetah: goal only
    unscored = {"kind": "prompt", "horizon": 30, "task": "walker-walk", "method": "m", "summary": {"return": {}}}
    assert all_charts([unscored], tmp_path) == [] and not list(tmp_path.glob("*.png"))
