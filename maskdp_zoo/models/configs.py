"""Model configs: dataclasses whose fields set sizes, context and acting behaviour.

`preset(model_type, name)` gives the two named scales:
- ``"zoo"``: sized for 2 CPU cores: width 64, 3 attention layers, 150-210k parameters per
  model; 40k steps at batch 64 take 60-120 min on one core (MaskDP and GPT slowest,
  Goal-MLP minutes), and the zoo trains 40k or 80k per domain (`zoo.train.ZOO_STEPS`);
- ``"paper"``: the NeurIPS 2022 sizes (width 256, context 64, 3+2 / 5 layers, 4 heads),
  with `TrainConfig` batch 384 and 400k steps, for people with GPUs.
"""

from __future__ import annotations

import dataclasses
import typing
from dataclasses import dataclass

MASK_RATIOS = (0.15, 0.35, 0.55, 0.75, 0.95)


@dataclass
class ModelConfig:
    """Fields every model has. `domain`, `obs_dim`, `action_dim` come from the data."""

    model_type: str = ""
    domain: str = ""
    obs_dim: int = 0
    action_dim: int = 0
    context: int = 32  # trained window length T, in steps
    width: int = 128
    heads: int = 4
    goal_slack: int = 0  # acting: plan to reach a goal this many steps before its deadline
    multigoal_slack: int = 0  # acting, multi-goal: each goal is due this many steps before its deadline;
    # once that step has passed, the policy moves on to the next goal

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, data: dict, require_all: bool = False) -> "ModelConfig":
        """Build from a config.json dict. Another model_type, unknown fields and values of the
        wrong type are errors; with `require_all` (loading a checkpoint) so are missing fields,
        since a default would silently change how the checkpoint acts."""
        if not isinstance(data, dict):
            raise ValueError(f"a config must be a JSON object of fields; got {type(data).__name__}")
        data = dict(data)
        want = cls.__dataclass_fields__["model_type"].default
        if data.get("model_type") != want:
            raise ValueError(
                f"config is for model_type {data.get('model_type')!r}; expected {want!r} "
                f"(use maskdp_zoo.from_pretrained to pick the class from the config)"
            )
        unknown = sorted(set(data) - set(cls.__dataclass_fields__))
        if unknown:
            raise ValueError(
                f"config has unknown field(s) {unknown} for {want}; known: {sorted(cls.__dataclass_fields__)}"
            )
        missing = sorted(set(cls.__dataclass_fields__) - set(data))
        if require_all and missing:
            raise ValueError(
                f"config lacks field(s) {missing} for {want}. A checkpoint saved before a field existed "
                "is upgraded explicitly: maskdp_zoo.hub.upgrade_checkpoint(<dir>) writes the values it "
                f"acted with then ({ {k: LEGACY_VALUES.get(k, '?') for k in missing} })"
            )
        hints = typing.get_type_hints(cls)
        for k, v in list(data.items()):
            if isinstance(v, list):
                v = data[k] = tuple(v)
            _check_type(want, k, v, hints[k])
        return cls(**data)


# What a checkpoint that predates a field acted or trained with (its default when it was added).
LEGACY_VALUES = {"query_rows": 0.0}


def _check_type(model_type: str, name: str, value, hint) -> None:
    ok = {
        int: lambda v: isinstance(v, int) and not isinstance(v, bool),
        float: lambda v: isinstance(v, (int, float)) and not isinstance(v, bool),
        bool: lambda v: isinstance(v, bool),
        str: lambda v: isinstance(v, str),
        tuple: lambda v: isinstance(v, tuple),
    }.get(hint)
    if ok is not None and not ok(value):
        raise ValueError(
            f"config field {name!r} of {model_type} must be {hint.__name__}; got {value!r} ({type(value).__name__})"
        )


@dataclass
class MaskDPConfig(ModelConfig):
    model_type: str = "maskdp"
    encoder_depth: int = 2
    decoder_depth: int = 1
    mask_ratios: tuple = MASK_RATIOS
    ratio_per_sample: bool = False  # one mask ratio per row instead of per batch
    mask_jointly: bool = False  # mask all 2T tokens as one set (official code) instead of s and a apart
    pos_scale: float = 0.5  # the official code halves the sin-cos table
    position_encoding: str = "tokens"  # sin-cos over the 2T tokens (paper), or "timesteps" (s_t, a_t share one)
    loss: str = "total"  # MSE over every token (paper), or "masked": over the masked tokens only
    action_free_rows: float = 0.0  # probability that a row also masks all its actions, as goal queries do
    query_rows: float = 0.0  # probability that a row is masked like an acting query instead (a shown
    # history, the current state, 0-2 goals); 0 = random masking only (paper)
    mode: str = "closed-loop"  # acting: "closed-loop" re-plans every step, "open-loop" executes the plan
    long_queries: str = "interpolate"  # acting: multi-goal plans beyond the context: "interpolate" or "window"
    query_window: str = "plan"  # acting: a goal query spans the plan (paper) or, "context", the trained
    # window with the steps past the last goal masked, as in pretraining
    goal_history: int = 0  # acting, goal and multi-goal: also show the last this-many observed
    # (state, action) pairs of the episode before the current state


@dataclass
class GoalMLPConfig(ModelConfig):
    model_type: str = "goal-mlp"
    width: int = 512
    depth: int = 4


@dataclass
class GoalGPTConfig(ModelConfig):
    model_type: str = "goal-gpt"
    depth: int = 3


@dataclass
class GPTConfig(ModelConfig):
    model_type: str = "gpt"
    depth: int = 3


# Fields that only shape acting: changing them needs no retraining.
ACTING_FIELDS = ("mode", "goal_slack", "multigoal_slack", "long_queries", "query_window", "goal_history")

CONFIGS = {c.model_type: c for c in (MaskDPConfig(), GoalMLPConfig(), GoalGPTConfig(), GPTConfig())}
CONFIG_CLASSES = {k: type(v) for k, v in CONFIGS.items()}

_PRESETS = {
    # Acting: goal_slack=3: the suites give every method the data's gap + 3 steps; MaskDP plans to
    # the gap itself, as the official code does, and keeps the 3 steps as margin (same budget for
    # all). query_window="context": a goal query fills the trained window, as every pretraining
    # window does, instead of a shorter sequence the model never saw (README: "Acting choices").
    # multigoal_slack=5, for every goal-conditioned model: the multi-goal suites set each deadline
    # 5 steps after the goal's own step, so each goal is pursued until its own step and then the
    # next one (same rule, same budget for all). long_queries="window": at context 32 a 5-goal
    # plan (60 steps) does not fit, and the goals inside the window beat interpolated positions.
    # goal_history=16: a goal query also shows the episode's last 16 (state, action) pairs, as
    # Goal-GPT reads its history; it helps 11 of 14 reaching cells (README: "Acting choices").
    # loss="masked" (zoo only; the paper preset keeps the paper's "total"): the official code's
    # other loss, over the masked tokens only; at the zoo's scale it trains a better MaskDP in
    # every domain (README: "Known gap").
    "zoo": {
        "maskdp": dict(
            width=64,
            context=32,
            encoder_depth=2,
            decoder_depth=1,
            heads=4,
            goal_slack=3,
            query_window="context",
            multigoal_slack=5,
            long_queries="window",
            goal_history=16,
            loss="masked",
        ),
        "goal-mlp": dict(width=256, depth=4, context=32, multigoal_slack=5),
        "goal-gpt": dict(width=64, context=32, depth=3, heads=4, multigoal_slack=5),
        "gpt": dict(width=64, context=32, depth=3, heads=4),
    },
    "paper": {
        "maskdp": dict(
            width=256,
            context=64,
            encoder_depth=3,
            decoder_depth=2,
            heads=4,
            goal_slack=3,
            query_window="context",
            multigoal_slack=5,
            goal_history=16,
        ),
        "goal-mlp": dict(width=1024, depth=5, context=64, multigoal_slack=5),
        "goal-gpt": dict(width=256, context=64, depth=5, heads=4, multigoal_slack=5),
        "gpt": dict(width=256, context=64, depth=5, heads=4),
    },
    "tiny": {
        "maskdp": dict(width=32, context=16, encoder_depth=1, decoder_depth=1, heads=2),
        "goal-mlp": dict(width=64, depth=2, context=16),
        "goal-gpt": dict(width=32, context=16, depth=1, heads=2),
        "gpt": dict(width=32, context=16, depth=1, heads=2),
    },
}


def preset(model_type: str, name: str = "zoo", **fields) -> ModelConfig:
    """A config of the named scale ("zoo", "paper", "tiny"), with `fields` overriding."""
    if model_type not in CONFIG_CLASSES:
        raise ValueError(f"unknown model_type {model_type!r}; expected one of {sorted(CONFIG_CLASSES)}")
    if name not in _PRESETS:
        raise ValueError(f"unknown preset {name!r}; expected one of {sorted(_PRESETS)}")
    return CONFIG_CLASSES[model_type](**{**_PRESETS[name][model_type], **fields})


@dataclass
class TrainConfig:
    """What `fit` needs besides the model. `paper()` is the NeurIPS 2022 recipe."""

    steps: int = 20_000
    batch_size: int = 64
    lr: float = 1e-4
    betas: tuple = (0.9, 0.999)
    weight_decay: float = 0.0
    seed: int = 0
    log_every: int = 100
    checkpoint_every: int = 1000
    keep_checkpoints: int = 2

    @classmethod
    def paper(cls, **fields) -> "TrainConfig":
        return cls(**{"steps": 400_000, "batch_size": 384, "lr": 1e-4, **fields})


__all__ = [
    "ModelConfig",
    "MaskDPConfig",
    "GoalMLPConfig",
    "GoalGPTConfig",
    "GPTConfig",
    "TrainConfig",
    "preset",
    "CONFIG_CLASSES",
    "MASK_RATIOS",
    "ACTING_FIELDS",
]
