"""The bundled zoo keeps its promise of equal compute: every model of a domain was trained
with the same recipe, the one `maskdp-zoo train-zoo` uses by default for that domain."""

from __future__ import annotations

import json

import pytest

from maskdp_envs.tasks import ZOO_DOMAINS
from maskdp_zoo.hub import bundled_dir
from maskdp_zoo.zoo.train import MODEL_TYPES, ZOO_STEPS, zoo_name


@pytest.mark.parametrize("domain", ZOO_DOMAINS)
def test_every_model_of_a_domain_has_the_domains_zoo_recipe(domain):
    recipes = {}
    for model_type in MODEL_TYPES:
        training = json.loads((bundled_dir() / zoo_name(model_type, domain) / "training.json").read_text())
        recipes[model_type] = {k: training[k] for k in ("steps", "batch_size", "lr", "seed", "scale")}
    assert all(r == recipes["maskdp"] for r in recipes.values()), recipes
    assert recipes["maskdp"]["steps"] == ZOO_STEPS[domain], (recipes["maskdp"], ZOO_STEPS[domain])
    assert recipes["maskdp"]["scale"] == "zoo"


@pytest.mark.parametrize("scale,depths", [("zoo", (2, 1)), ("large", (3, 2))])
def test_the_bundled_mixed_data_models_are_the_maskdp_arms_of_the_size_study(scale, depths):
    from maskdp_zoo import from_pretrained
    from maskdp_zoo.zoo.scaling import ScalingRecipe

    recipe = ScalingRecipe()
    folder = recipe.pretrained_dir("maskdp", scale)
    policy = from_pretrained(folder.name)
    assert (policy.config.encoder_depth, policy.config.decoder_depth, policy.config.width) == (*depths, 64)
    training = json.loads((folder / "training.json").read_text())
    assert (training["steps"], training["batch_size"], training["lr"], training["seed"]) == (
        recipe.pretrain_steps,
        recipe.batch_size,
        recipe.lr,
        recipe.seed,
    )
    card = (folder / "README.md").read_text()
    assert "data: mixed episodes of walker-stand, walker-walk, walker-run" in card and "--data mixed" in card
    assert "Not measured yet" not in card  # its zero-shot results, with their commands
    for task in ("walker-stand", "walker-walk", "walker-run"):
        assert f"--model {folder.name} --task {task} --kind goal multigoal" in card
