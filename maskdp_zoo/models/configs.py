"""Model configs: dataclasses whose fields set sizes, context and acting behaviour.

`preset(model_type, name)` gives the two named scales:
- ``"zoo"``: sized for 2 CPU cores: width 64, 3 attention layers (Goal-MLP: 4 hidden layers
  of 256), up to about 245k parameters per model (each card gives its count); 40k steps at
  batch 64 take 60-120 min on one core (MaskDP and GPT slowest, Goal-MLP minutes);
  `TrainConfig.zoo(domain)` is the zoo's recipe (20k, 40k or 80k steps by domain);
- ``"paper"``: the NeurIPS 2022 sizes (width 256, context 64, 3+2 / 5 layers, 4 heads),
  with `TrainConfig` batch 384 and 400k steps, for people with GPUs.
"""

from __future__ import annotations

import dataclasses
import math
import numbers
import typing
from dataclasses import dataclass

import numpy as np

from maskdp_envs.tasks import check_domain_sizes

MASK_RATIOS = (0.15, 0.35, 0.55, 0.75, 0.95)


MODES = ("closed-loop", "open-loop")
LONG_QUERIES = ("interpolate", "window")
QUERY_WINDOWS = ("plan", "context")
LOSSES = ("total", "masked")


@dataclass
class ActingConfig:
    """How a trained model acts. Changing these needs no retraining, so they can be set at load:
    `MaskDP.from_pretrained(name, mode="open-loop", goal_slack=0)`; a model takes the fields it
    reads (`Policy.acting_fields`: MaskDP all, Goal-MLP and Goal-GPT `multigoal_slack`)."""

    mode: str = "closed-loop"
    """MaskDP: "closed-loop" re-plans every step; "open-loop" executes the plan and re-plans once
    it runs out."""
    goal_slack: int = 0
    """MaskDP, goal reaching: plan to reach the goal this many steps before its deadline."""
    multigoal_slack: int = 0
    """MaskDP, Goal-MLP, Goal-GPT, multi-goal: each goal is due this many steps before its
    deadline; once that step has passed, the policy moves on to the next goal."""
    long_queries: str = "interpolate"
    """MaskDP, multi-goal plans longer than the context: "interpolate" the position table (the
    paper), or "window": keep only the goals inside the context."""
    query_window: str = "plan"
    """MaskDP, goal queries: span the plan (the paper), or "context": fill the trained window, the
    steps past the last goal masked, as in pretraining."""
    goal_history: int = 0
    """MaskDP, goal and multi-goal: also show the episode's last this-many observed (state,
    action) pairs before the current state."""

    def __post_init__(self):
        _check_fields("acting", self)
        for name, allowed in (("mode", MODES), ("long_queries", LONG_QUERIES), ("query_window", QUERY_WINDOWS)):
            if getattr(self, name) not in allowed:
                raise ValueError(f"{name} must be one of {list(allowed)}; got {getattr(self, name)!r}")
        for name in ("goal_slack", "multigoal_slack", "goal_history"):
            if getattr(self, name) < 0:
                raise ValueError(f"{name} counts steps and must be >= 0; got {getattr(self, name)}")


ACTING_FIELDS = tuple(f.name for f in dataclasses.fields(ActingConfig))


@dataclass
class ModelConfig:
    """What every model has: its data's dimensions, its sizes, and how it acts (`acting`).
    `domain`, `obs_dim` and `action_dim` come from the data (0 / "" until it is known)."""

    model_type: str = ""
    domain: str = ""
    obs_dim: int = 0
    action_dim: int = 0
    context: int = 32  # trained window length T, in steps
    width: int = 128
    heads: int = 4
    acting: ActingConfig = dataclasses.field(default_factory=ActingConfig)

    def __post_init__(self):
        if isinstance(self.acting, dict):
            self.acting = ActingConfig(**self.acting)
        _check_fields(self.model_type, self)
        for name in ("obs_dim", "action_dim"):
            if getattr(self, name) < 0:
                raise ValueError(f"{name} must be >= 0 (0: not known yet); got {getattr(self, name)}")
        depths = tuple(f.name for f in dataclasses.fields(self) if f.name.endswith("depth"))
        for name in ("context", "width", "heads") + depths:
            if getattr(self, name) < 1:
                raise ValueError(f"{name} must be >= 1; got {getattr(self, name)}")
        if self.width % self.heads:
            raise ValueError(f"width {self.width} must be a multiple of heads {self.heads}")
        if self.obs_dim and self.action_dim:  # known once the data is
            check_domain_sizes(self.domain, self.obs_dim, self.action_dim, f"{self.model_type} config")

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)

    def replace_acting(self, **fields) -> "ModelConfig":
        """A copy acting differently; only `ACTING_FIELDS` can change (the weights fix the rest)."""
        unknown = sorted(set(fields) - set(ACTING_FIELDS))
        if unknown:
            raise ValueError(
                f"{unknown} are not acting fields; only these can be set on a trained "
                f"{self.model_type}: {list(ACTING_FIELDS)}"
            )
        return dataclasses.replace(self, acting=dataclasses.replace(self.acting, **fields))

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
        legacy = sorted(set(data) & (set(ACTING_FIELDS) | set(REMOVED_FIELDS)))
        if legacy:
            raise ValueError(
                f"config has field(s) {legacy} at its top level: it was saved by an older maskdp-zoo. "
                "maskdp_zoo.hub.upgrade_checkpoint(<dir>) rewrites it (acting fields go under 'acting')"
            )
        for k, implied in ADDED_FIELDS.items():  # saved before the field existed: what the code did then
            if k in cls.__dataclass_fields__ and k not in data:
                data[k] = implied
        _check_keys(want, data, cls.__dataclass_fields__, require_all)
        acting = data.get("acting", {})
        if not isinstance(acting, dict):
            raise ValueError(f"config field 'acting' of {want} must be a JSON object; got {acting!r}")
        _check_keys(f"{want} acting", acting, ActingConfig.__dataclass_fields__, require_all)
        data["acting"] = ActingConfig(**acting)
        return cls(**{k: tuple(v) if isinstance(v, list) else v for k, v in data.items()})


def _check_keys(what: str, data: dict, known, require_all: bool) -> None:
    unknown = sorted(set(data) - set(known))
    if unknown:
        raise ValueError(f"config has unknown field(s) {unknown} for {what}; known: {sorted(known)}")
    missing = sorted(set(known) - set(data))
    if require_all and missing:
        raise ValueError(f"config lacks field(s) {missing} for {what}; a checkpoint records every field")


def _check_fields(what: str, config) -> None:
    """Each field's value has its annotated type (JSON has no tuples: lists count as tuples)."""
    hints = typing.get_type_hints(type(config))
    for f in dataclasses.fields(config):
        value, hint = getattr(config, f.name), hints[f.name]
        ok = {
            int: lambda v: isinstance(v, int) and not isinstance(v, bool),
            float: lambda v: isinstance(v, (int, float)) and not isinstance(v, bool),
            bool: lambda v: isinstance(v, bool),
            str: lambda v: isinstance(v, str),
            tuple: lambda v: isinstance(v, tuple),
        }.get(hint)
        if ok is not None and not ok(value):
            raise ValueError(
                f"config field {f.name!r} of {what} must be {hint.__name__}; got {value!r} ({type(value).__name__})"
            )


# Fields this version added, with the value every checkpoint saved before them implies (the
# only behaviour the code had then): such a checkpoint loads with that value.
ADDED_FIELDS = {
    "attention": "causal",
    "pretrained": "actor+critic",
    "decoder_blocks": 0,
    "decoder_window": 0,
    "trunk_lr_scale": 1.0,
    "actor_reads": "states",
}

# Fields older checkpoints have that this version dropped, with the only value it still
# supports: a checkpoint that used another value cannot be loaded faithfully.
REMOVED_FIELDS = {
    "ratio_per_sample": False,
    "mask_jointly": False,
    "pos_scale": 0.5,
    "position_encoding": "tokens",
    "action_free_rows": 0.0,
    "query_rows": 0.0,
}


@dataclass
class MaskDPConfig(ModelConfig):
    model_type: str = "maskdp"
    encoder_depth: int = 2
    decoder_depth: int = 1
    mask_ratios: tuple = MASK_RATIOS  # one is drawn per batch; states and actions are masked apart
    loss: str = "total"  # MSE over every token (the paper), or "masked": over the masked tokens only

    def __post_init__(self):
        ratios = self.mask_ratios
        if isinstance(ratios, (list, tuple, np.ndarray)):  # a list or array of numbers: plain floats
            flat = ratios.tolist() if isinstance(ratios, np.ndarray) else list(ratios)
            if not all(isinstance(r, numbers.Real) and not isinstance(r, bool) for r in flat):
                raise ValueError(f"mask_ratios must be a flat list of fractions in [0, 1); got {ratios!r}")
            self.mask_ratios = tuple(float(r) for r in flat)
        super().__post_init__()
        if self.loss not in LOSSES:
            raise ValueError(f"loss must be one of {list(LOSSES)}; got {self.loss!r}")
        if not self.mask_ratios or not all(0.0 <= r < 1.0 for r in self.mask_ratios):
            raise ValueError(f"mask_ratios must be fractions in [0, 1); got {self.mask_ratios}")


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


OBJECTIVES = ("td3", "td3+bc", "bc")
NETWORKS = ("transformer", "mlp")
INITS = ("maskdp", "gpt", "scratch")
ATTENTIONS = ("causal", "bidirectional")
PRETRAINED_TRUNKS = ("actor+critic", "actor")
ACTOR_READS = ("states", "states+actions")


@dataclass
class OfflineTD3Config(ModelConfig):
    """An actor-critic finetuned for one task by offline RL (the paper's Sec. 3, "MaskDP for
    offline RL"). `network="transformer"`: causal-attention trunks, initialised from a
    pretrained MaskDP encoder, a pretrained GPT, or at random (`init`); the actor reads the
    last `context` states, the twin critics the last `context` (state, action) pairs.
    `network="mlp"`: the 2x`width` MLPs of TD3 on the current state only (context 1)."""

    model_type: str = "offline-td3"
    task: str = ""
    network: str = "transformer"
    init: str = "scratch"
    source: str = ""  # the pretrained checkpoint the trunks started from ("" for scratch and MLPs)
    context: int = 1  # steps in each window; 1, the official code's, returned the most (docs/offline_rl.md)
    width: int = 64
    depth: int = 2
    attention: str = "causal"
    """"causal": the paper's switch from bidirectional attention; "bidirectional": the trunk
    keeps the attention a MaskDP encoder was pretrained with. Windows end at the current step,
    so neither sees the future; padding is masked out."""
    decoder_blocks: int = 0
    """0: the trunk is the encoder (MaskDP's, or GPT's transformer), the paper's; > 0: MaskDP's
    decoder blocks follow it, and the actor reads the action slot MaskDP inpaints."""
    decoder_window: int = 0
    """0: the decoder sees the window's steps only; N >= `context`: it sees N steps, the
    window's and then mask tokens, bidirectionally, as MaskDP's decoder saw its pretraining
    windows (needs `decoder_blocks` > 0; at most the source's context)."""
    pretrained: str = "actor+critic"
    """Which trunks start from `source`: "actor+critic" (the paper's), or "actor" (the critic's
    trunk at random, as scratch's). Unused where `init` is "scratch"."""
    actor_reads: str = "states"
    """"states": the actor reads the window's states (the paper's); "states+actions": also the
    actions taken at the window's earlier steps, as MaskDP's closed-loop acting sees them (the
    current step's action, the one it chooses, stays hidden)."""
    trunk_lr_scale: float = 1.0
    """The trunks' learning rate over the heads' (`parameter_groups`): the embeddings,
    transformer, decoder and mask token of the actor and critic. 1 trains everything alike."""
    objective: str = "td3"
    """"td3": offline TD3; "td3+bc": TD3 with TD3+BC's behaviour-cloning term (Fujimoto & Gu,
    2021); "bc": behaviour cloning of the data's actions, no critic."""
    bc_alpha: float = 2.5  # TD3+BC: lambda = bc_alpha / mean |Q|
    discount: float = 0.99
    tau: float = 0.005
    policy_noise: float = 0.2
    noise_clip: float = 0.5
    policy_delay: int = 2

    def __post_init__(self):
        super().__post_init__()
        for name, allowed in (
            ("network", NETWORKS),
            ("init", INITS),
            ("objective", OBJECTIVES),
            ("attention", ATTENTIONS),
            ("pretrained", PRETRAINED_TRUNKS),
            ("actor_reads", ACTOR_READS),
        ):
            if getattr(self, name) not in allowed:
                raise ValueError(f"{name} must be one of {list(allowed)}; got {getattr(self, name)!r}")
        if self.network == "mlp" and (self.init != "scratch" or self.context != 1):
            raise ValueError(
                f"an MLP actor-critic starts from scratch with context 1; got init={self.init!r}, "
                f"context={self.context}"
            )
        if self.decoder_blocks < 0 or (self.decoder_blocks and self.network != "transformer"):
            raise ValueError(f"decoder_blocks must be >= 0, and 0 for an MLP; got {self.decoder_blocks}")
        if self.decoder_window and (self.decoder_window < self.context or not self.decoder_blocks):
            raise ValueError(
                f"decoder_window must be 0, or at least context ({self.context}) with decoder_blocks > 0; "
                f"got decoder_window={self.decoder_window}, decoder_blocks={self.decoder_blocks}"
            )
        if self.actor_reads != "states" and (self.network != "transformer" or self.decoder_window):
            raise ValueError(
                f"actor_reads={self.actor_reads!r} needs a transformer actor without decoder_window; got "
                f"network={self.network!r}, decoder_window={self.decoder_window}"
            )
        if not self.trunk_lr_scale > 0 or (self.network == "mlp" and self.trunk_lr_scale != 1.0):
            raise ValueError(f"trunk_lr_scale must be > 0, and 1 for an MLP (no trunk); got {self.trunk_lr_scale}")
        if not 0.0 < self.discount <= 1.0 or not 0.0 < self.tau <= 1.0:
            raise ValueError(f"discount and tau must lie in (0, 1]; got {self.discount}, {self.tau}")
        if self.policy_delay < 1 or self.policy_noise < 0 or self.noise_clip < 0 or self.bc_alpha < 0:
            raise ValueError(
                "need policy_delay >= 1 and policy_noise, noise_clip, bc_alpha >= 0; got "
                f"{self.policy_delay}, {self.policy_noise}, {self.noise_clip}, {self.bc_alpha}"
            )


CONFIGS = {c.model_type: c for c in (MaskDPConfig(), GoalMLPConfig(), GoalGPTConfig(), GPTConfig())}
CONFIG_CLASSES = {k: type(v) for k, v in CONFIGS.items()}

_PRESETS = {
    # Acting: goal_slack=3: the suites give every method the data's gap + 3 steps; MaskDP plans to
    # the gap itself, as the official code does, and keeps the 3 steps as margin (same budget for
    # all). query_window="context": a goal query fills the trained window, as every pretraining
    # window does, instead of a shorter sequence the model never saw (docs/experiments.md, "Acting choices").
    # multigoal_slack=5, for every goal-conditioned model: the multi-goal suites set each deadline
    # 5 steps after the goal's own step, so each goal is pursued until its own step and then the
    # next one (same rule, same budget for all). long_queries="window": at context 32 a 5-goal
    # plan (60 steps) does not fit, and the goals inside the window beat interpolated positions.
    # goal_history=16: a goal query also shows the episode's last 16 (state, action) pairs, as
    # Goal-GPT reads its history; it helps 11 of 14 reaching cells (docs/experiments.md, "Acting choices").
    # loss="masked" (zoo only; the paper preset keeps the paper's "total"): the official code's
    # other loss, over the masked tokens only; at the zoo's scale it trains a better MaskDP in
    # every domain (docs/experiments.md, "Known gap").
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
        "offline-td3": dict(width=64, context=1, depth=2, heads=4),  # MaskDP's zoo encoder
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
        "goal-mlp": dict(width=1024, depth=4, context=64, multigoal_slack=5),  # + the output: 5 linear layers
        "goal-gpt": dict(width=256, context=64, depth=5, heads=4, multigoal_slack=5),
        "gpt": dict(width=256, context=64, depth=5, heads=4),
        "offline-td3": dict(width=256, context=1, depth=3, heads=4),  # MaskDP's paper encoder
    },
    "tiny": {
        "maskdp": dict(width=32, context=16, encoder_depth=1, decoder_depth=1, heads=2),
        "goal-mlp": dict(width=64, depth=2, context=16),
        "goal-gpt": dict(width=32, context=16, depth=1, heads=2),
        "gpt": dict(width=32, context=16, depth=1, heads=2),
        "offline-td3": dict(width=32, context=3, depth=1, heads=2),
    },
}
# "large": the zoo's preset with the paper's "large" depth, 5 attention layers (the zoo preset is
# the "small" one, 3), for the model-size comparison on one domain; nothing else differs.
_LARGE_DEPTHS = {
    "maskdp": dict(encoder_depth=3, decoder_depth=2),
    "goal-mlp": dict(depth=6),
    "goal-gpt": dict(depth=5),
    "gpt": dict(depth=5),
    "offline-td3": dict(depth=3),
}
_PRESETS["large"] = {m: {**fields, **_LARGE_DEPTHS[m]} for m, fields in _PRESETS["zoo"].items()}
# every config class `preset` builds: the zoo's four (CONFIG_CLASSES) and the offline-RL finetune
PRESET_CLASSES = {**CONFIG_CLASSES, "offline-td3": OfflineTD3Config}


def preset(model_type: str, name: str = "zoo", **fields) -> ModelConfig:
    """A config of the named scale ("zoo", "large", "paper", "tiny"), with `fields` overriding; acting
    fields (`ACTING_FIELDS`) may be given flat, e.g. `preset("maskdp", "tiny", goal_history=4)`."""
    if model_type not in PRESET_CLASSES:
        raise ValueError(f"unknown model_type {model_type!r}; expected one of {sorted(PRESET_CLASSES)}")
    if name not in _PRESETS:
        raise ValueError(f"unknown preset {name!r}; expected one of {sorted(_PRESETS)}")
    merged = {**_PRESETS[name][model_type], **fields}
    acting = dataclasses.asdict(merged.pop("acting", ActingConfig()))
    acting.update({k: merged.pop(k) for k in ACTING_FIELDS if k in merged})
    cls = PRESET_CLASSES[model_type]
    unknown = sorted(set(merged) - set(cls.__dataclass_fields__))
    if unknown:
        raise ValueError(f"unknown field(s) {unknown} for {model_type}; known: {sorted(cls.__dataclass_fields__)}")
    return cls(**merged, acting=ActingConfig(**acting))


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

    def __post_init__(self):
        """Each field's type and range, with plain Python numbers kept (numpy ones converted)."""
        for name in ("steps", "batch_size", "seed", "log_every", "checkpoint_every", "keep_checkpoints"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, numbers.Integral):
                raise ValueError(f"{name} must be an int; got {value!r} ({type(value).__name__})")
            setattr(self, name, int(value))
        for name in ("lr", "weight_decay"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, numbers.Real) or not 0.0 <= float(value) < math.inf:
                raise ValueError(f"{name} must be a finite number >= 0; got {value!r}")
            setattr(self, name, float(value))
        betas = self.betas
        if not (
            isinstance(betas, (tuple, list))
            and len(betas) == 2
            and all(isinstance(b, numbers.Real) and not isinstance(b, bool) and 0.0 <= b < 1.0 for b in betas)
        ):
            raise ValueError(f"betas must be Adam's two decay rates, each in [0, 1); got {betas!r}")
        self.betas = tuple(float(b) for b in betas)
        if self.steps < 0 or self.seed < 0:
            raise ValueError(f"steps and seed must be >= 0; got steps={self.steps}, seed={self.seed}")
        low = {k: getattr(self, k) for k in ("batch_size", "log_every", "checkpoint_every", "keep_checkpoints")}
        if min(low.values()) < 1:
            raise ValueError(f"batch_size, log_every, checkpoint_every and keep_checkpoints must be >= 1; got {low}")

    @classmethod
    def paper(cls, **fields) -> "TrainConfig":
        return cls(**{"steps": 400_000, "batch_size": 384, "lr": 1e-4, **fields})

    @classmethod
    def zoo(cls, domain: str, **fields) -> "TrainConfig":
        """The bundled zoo's recipe for `domain` (with the "zoo" preset): `ZOO_STEPS[domain]`
        steps at batch 64, Adam lr 1e-3, seed 0, the same for every model of the domain.
        `maskdp-zoo train-zoo` and scripts/train_zoo.sh take their defaults from here."""
        if domain not in ZOO_STEPS:
            raise ValueError(f"no zoo recipe for domain {domain!r}; expected one of {sorted(ZOO_STEPS)}")
        return cls(**{"steps": ZOO_STEPS[domain], "batch_size": 64, "lr": 1e-3, "seed": 0, **fields})


# The zoo's training budget per domain. Walker was continued to 80k steps to work on its
# single-goal near misses (learning curves in docs/experiments.md); cheetah and quadruped
# are at 40k. Jaco has one task and 250-step episodes (reaching horizons of a few dozen
# steps); its zoo is trained at 20k, with the 10k snapshot scored beside it (docs/jaco.md).
ZOO_STEPS = {"walker": 80_000, "cheetah": 40_000, "quadruped": 40_000, "jaco": 20_000}


__all__ = [
    "ActingConfig",
    "ModelConfig",
    "MaskDPConfig",
    "GoalMLPConfig",
    "GoalGPTConfig",
    "GPTConfig",
    "TrainConfig",
    "ZOO_STEPS",
    "preset",
    "CONFIG_CLASSES",
    "OfflineTD3Config",
    "MASK_RATIOS",
    "ACTING_FIELDS",
]
