"""The model-size study end to end at toy scale: four arms pretrained on mixed data, finetuned
on near-expert data with snapshots, scored at every step, summarised with the paper's claims."""

from __future__ import annotations

import json

from maskdp_zoo import from_pretrained
from maskdp_zoo.fileio import read_csv
from maskdp_zoo.zoo.scaling import ARMS, ScalingRecipe, claims, run, summarise


def test_the_study_runs_resumes_and_checks_the_claims(tmp_path):
    recipe = ScalingRecipe(
        pretrain_steps=6,
        finetune_steps=4,
        snapshot_at=(),
        kinds=("goal",),
        episodes=1,
        limit=1,
        data_root=str(tmp_path / "data"),
        work_root=str(tmp_path / "runs"),
        results_root=str(tmp_path / "results"),
        bundle_root=str(tmp_path / "checkpoints"),
        cache_root=str(tmp_path / "cache"),
        config_fields={"width": 16, "context": 16},
    )
    out = run(recipe, progress=False)
    rows = read_csv(tmp_path / "results" / "walker" / "scores.csv")
    assert len(rows) == 4 * 2 * 3  # arms x steps (0, 4) x tasks
    assert set(out["table"]["goal"]) == set(ARMS)
    assert all(sorted(curve) == [0, 4] for curve in out["table"]["goal"].values())
    assert set(out["claims"].values()) <= {True, False} and len(out["claims"]) == 4
    # MaskDP's pretrained models are bundled under their zoo names, Goal-GPT's kept in the cache
    small = from_pretrained(tmp_path / "checkpoints" / "maskdp-mixed-small-walker")
    assert small.config.encoder_depth + small.config.decoder_depth == 3
    large = tmp_path / "checkpoints" / "maskdp-mixed-large-walker"
    assert json.loads((large / "config.json").read_text())["encoder_depth"] == 3
    assert (tmp_path / "cache" / "goal-gpt-mixed-large-walker" / "config.json").exists()
    card = (recipe.finetune_dir("maskdp", "large") / "final" / "README.md").read_text()
    assert "maskdp-mixed-large-walker" in card  # the finetuned card names its source
    # a second call trains and scores nothing new
    assert run(recipe, progress=False) == out and len(read_csv(tmp_path / "results" / "walker" / "scores.csv")) == 24
    assert summarise(recipe) == out


def test_claims_compare_sizes_at_step_zero_and_at_the_last_step():
    table = {
        "goal": {
            ("maskdp", "zoo"): {0: 10.0, 100: 8.0},
            ("maskdp", "large"): {0: 9.0, 100: 8.5},
            ("goal-gpt", "zoo"): {0: 10.0, 100: 9.0},
            ("goal-gpt", "large"): {0: 9.9, 100: 9.0},
        }
    }
    c = claims(table)
    assert c["MaskDP large below small, goal, zero-shot"] is True
    assert c["MaskDP large below small, goal, finetuned"] is False
    assert c["MaskDP gains more from size than Goal-GPT, goal, zero-shot"] is True  # 10% against 1%
    assert c["MaskDP gains more from size than Goal-GPT, goal, finetuned"] is False
    table["goal"][("maskdp", "zoo")] = {0: 10.0}  # zero-shot only: nothing finetuned to compare
    assert claims(table)["MaskDP large below small, goal, finetuned"] is None
    del table["goal"][("goal-gpt", "large")]
    assert claims(table)["MaskDP gains more from size than Goal-GPT, goal, zero-shot"] is None
