"""`TD3Config`: every TD3 hyperparameter with what it does (torch-free, so the command line
can show them without importing torch)."""

from __future__ import annotations

from dataclasses import dataclass, fields

TRAIN_STARTS = ("any", "upside-down")


@dataclass
class TD3Config:
    """TD3 hyperparameters. Defaults follow the paper, except `n_step` (3, as DrQ-v2 and
    ExoRL use on dm-control; it learns these tasks markedly faster than 1-step targets)."""

    hidden_sizes: tuple[int, ...] = (256, 256)
    """Widths of the hidden ReLU layers of the actor and of each critic."""
    actor_lr: float = 3e-4
    """Adam learning rate of the actor."""
    critic_lr: float = 3e-4
    """Adam learning rate of the twin critics."""
    batch_size: int = 256
    """Transitions per gradient step."""
    discount: float = 0.99
    """Per-step discount gamma."""
    n_step: int = 3
    """Length of the reward sum in the critic target: y = sum_k gamma^k r_k + gamma^n Q'(s_n, a').
    1 gives the paper's one-step target."""
    tau: float = 0.005
    """Polyak rate of the target networks: theta' <- (1 - tau) theta' + tau theta."""
    policy_noise: float = 0.2
    """Std of the Gaussian noise added to the target action (target policy smoothing)."""
    noise_clip: float = 0.5
    """That noise is clipped to [-noise_clip, noise_clip]."""
    policy_delay: int = 2
    """The actor and the target networks are updated once per this many critic updates."""
    exploration_noise: float = 0.2
    """Std of the Gaussian noise added to the actor's action while collecting data."""
    exploration_noise_start: float | None = None
    """If set, the exploration std starts here and falls linearly to `exploration_noise` over
    `exploration_decay_steps` env steps (DrQ-v2's schedule); None keeps it constant."""
    exploration_decay_steps: int = 0
    """Env steps over which the exploration std decays (with `exploration_noise_start`)."""
    learning_starts: int = 5000
    """Steps of uniformly random actions before the first update (a fresh run only)."""
    buffer_size: int = 1_000_000
    """Replay capacity in transitions (oldest overwritten first)."""
    refill_steps: int = 5000
    """On resume (the buffer is not checkpointed) this many steps of the current policy
    with exploration noise refill the buffer before training continues; they do not count
    toward the step total."""
    episode_steps: int = 1000
    """Training and periodic-evaluation episodes are cut (truncated) after this many steps;
    1000 is the tasks' own length. Smaller only for quick tests."""
    train_episode_steps: int | None = None
    """Training episodes only are cut after this many steps (None: `episode_steps`); periodic
    and final evaluations keep their length. Shorter training episodes restart more often from
    the task's own random initial states, so more of the data is what follows a start (for
    quadruped, half of all starts are upside down and must be righted first). A cut is a
    truncation: its last transitions bootstrap."""
    train_starts: str = "any"
    """Where training episodes start. "any": the task's own random initial states. "upside-down"
    (quadruped): only those with the torso's z-axis pointing down (torso_upright <= 0), drawn
    by redrawing the task's own reset until one is, so that every training episode must first
    right the body (half of the task's starts are such). Evaluations keep the task's own starts."""
    eval_episodes: int = 5
    """Deterministic episodes per periodic evaluation."""
    final_eval_episodes: int = 10
    """Deterministic 1000-step episodes of the final measurement written to the model card."""
    update_every: int = 1
    """One TD3 update every this many env steps (1: one per step, the default; ExoRL's
    explorers use 2). Larger values collect data faster at a lower update-to-data ratio."""
    intrinsic: str = "none"
    """"rnd": learn from Random Network Distillation's exploration reward instead of the task's
    (an explorer whose episodes make task-free data); needs n_step 1."""

    def check(self) -> "TD3Config":
        if not self.hidden_sizes or any(int(h) <= 0 for h in self.hidden_sizes):
            raise ValueError(f"hidden_sizes must be positive widths; got {self.hidden_sizes}")
        for name in (
            "batch_size",
            "n_step",
            "policy_delay",
            "update_every",
            "buffer_size",
            "episode_steps",
            "eval_episodes",
            "final_eval_episodes",
        ):
            if int(getattr(self, name)) < 1:
                raise ValueError(f"{name} must be >= 1; got {getattr(self, name)}")
        if self.train_episode_steps is not None and int(self.train_episode_steps) < 1:
            raise ValueError(f"train_episode_steps must be >= 1 (or None); got {self.train_episode_steps}")
        if self.exploration_noise_start is not None and not self.exploration_noise_start >= 0.0:
            raise ValueError(f"exploration_noise_start must be >= 0; got {self.exploration_noise_start}")
        if not self.exploration_noise >= 0.0:
            raise ValueError(f"exploration_noise must be >= 0; got {self.exploration_noise}")
        for name in ("learning_starts", "refill_steps", "exploration_decay_steps"):
            if int(getattr(self, name)) < 0:
                raise ValueError(f"{name} must be >= 0; got {getattr(self, name)}")
        if self.train_starts not in TRAIN_STARTS:
            raise ValueError(f"train_starts must be one of {list(TRAIN_STARTS)}; got {self.train_starts!r}")
        if self.intrinsic not in ("none", "rnd"):
            raise ValueError(f"intrinsic must be 'none' or 'rnd'; got {self.intrinsic!r}")
        if self.intrinsic == "rnd" and int(self.n_step) != 1:
            raise ValueError("intrinsic='rnd' computes each reward at update time and needs n_step=1")
        if not 0.0 < self.discount <= 1.0:
            raise ValueError(f"discount must be in (0, 1]; got {self.discount}")
        if not 0.0 < self.tau <= 1.0:
            raise ValueError(f"tau must be in (0, 1]; got {self.tau}")
        self.hidden_sizes = tuple(int(h) for h in self.hidden_sizes)
        return self

    def training_episode_steps(self) -> int:
        """Where training episodes are cut: `train_episode_steps`, else `episode_steps`."""
        return int(self.episode_steps if self.train_episode_steps is None else self.train_episode_steps)

    def exploration_std(self, step: int) -> float:
        """The exploration noise std at env step `step`."""
        if self.exploration_noise_start is None or step >= self.exploration_decay_steps:
            return float(self.exploration_noise)
        frac = step / self.exploration_decay_steps
        return float(self.exploration_noise_start + frac * (self.exploration_noise - self.exploration_noise_start))

    def to_dict(self) -> dict:
        d = {f.name: getattr(self, f.name) for f in fields(self)}
        d["hidden_sizes"] = list(self.hidden_sizes)
        return d

    @classmethod
    def from_dict(cls, d: dict) -> "TD3Config":
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(d) - known)
        if unknown:
            raise ValueError(f"unknown TD3 hyperparameter(s) {unknown}")
        d = dict(d)
        if "hidden_sizes" in d:
            d["hidden_sizes"] = tuple(d["hidden_sizes"])
        return cls(**d).check()


def config_field_docs() -> dict[str, str]:
    """{field name: its docstring} of TD3Config, read from this file's source."""
    import ast
    import inspect

    tree = ast.parse(inspect.getsource(TD3Config))
    body = tree.body[0].body
    docs = {}
    for node, nxt in zip(body, body[1:]):
        if isinstance(node, ast.AnnAssign) and isinstance(nxt, ast.Expr) and isinstance(nxt.value, ast.Constant):
            docs[node.target.id] = " ".join(str(nxt.value.value).split())
    return docs
