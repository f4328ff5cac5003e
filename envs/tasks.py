"""The eight dm-control tasks of MaskDP and how to build them.

`cheetah run_backward` is not part of dm-control: as in the MaskDP authors' code it is
the cheetah run reward with the speed sign flipped. Both cheetah tasks use a ground
plane of twice the stock length (centred on the origin) so that long runs in either
direction stay on the rendered floor; MuJoCo planes collide as infinite planes, so the
dynamics are the stock ones. `jaco reach` is dm-control's composer task
`manipulation.load("reach_site_features")` (see `maskdp_envs.jaco`).
"""

from __future__ import annotations

import logging
import warnings
from dataclasses import dataclass

import numpy as np

TASKS: dict[str, tuple[str, ...]] = {
    "walker": ("stand", "walk", "run"),
    "cheetah": ("run", "run_backward"),
    "quadruped": ("walk", "run"),
    "jaco": ("reach",),
}
# The domains with bundled experts, datasets, suites and zoo models: what `benchmark`, `train-zoo`
# and the README's tables cover by default.
ZOO_DOMAINS: tuple[str, ...] = ("walker", "cheetah", "quadruped", "jaco")


@dataclass(frozen=True)
class TaskSpec:
    """Measured sizes of one task (see shared REFERENCE.md)."""

    domain: str
    task: str
    obs_dim: int
    action_dim: int
    physics_dim: int
    control_timestep: float
    episode_steps: int = 1000

    @property
    def name(self) -> str:
        return f"{self.domain}-{self.task}"

    @property
    def state_layout(self) -> str:
        """What a stored physics state holds, in order."""
        return "qpos, qvel, target position" if self.domain == "jaco" else "qpos, qvel, act"


_SIZES = {
    "walker": (24, 6, 18, 0.025, 1000),
    "cheetah": (17, 6, 18, 0.01, 1000),
    "quadruped": (78, 12, 57, 0.02, 1000),
    "jaco": (45, 9, 21, 0.04, 250),
}


def check_task(domain: str, task: str) -> None:
    """Raise a ValueError naming what is available if (domain, task) is not one of ours."""
    if domain not in TASKS:
        raise ValueError(f"unknown domain {domain!r}: expected one of {sorted(TASKS)}")
    if task not in TASKS[domain]:
        raise ValueError(f"unknown task {task!r} for domain {domain!r}: expected one of {list(TASKS[domain])}")


def task_spec(domain: str, task: str) -> TaskSpec:
    check_task(domain, task)
    return TaskSpec(domain, task, *_SIZES[domain])


def check_domain_sizes(domain: str, obs_dim: int, action_dim: int, where: str, what: str = "model") -> None:
    """Raise a ValueError if `domain` is one of ours and (obs_dim, action_dim) are not its sizes
    (a config of another domain's model, or naming the wrong domain); other domains pass."""
    if domain in TASKS:
        want = _SIZES[domain][:2]
        if (obs_dim, action_dim) != want:
            raise ValueError(
                f"{where}: a {domain} {what} has obs_dim {want[0]} and action_dim {want[1]}; "
                f"this one says {obs_dim} and {action_dim} (another domain's sizes?)"
            )


def all_tasks() -> list[tuple[str, str]]:
    return [(d, t) for d, ts in TASKS.items() for t in ts]


def _cheetah_env(task: str, random, environment_kwargs):
    from dm_control.rl import control
    from dm_control.suite import cheetah
    from dm_control.utils import rewards

    xml, assets = cheetah.get_model_and_assets()
    xml = xml.decode() if isinstance(xml, bytes) else xml
    stock = 'pos="98 0 0" size="100 .8 .5"'
    if stock not in xml:  # pragma: no cover - guards against a changed dm-control asset
        raise RuntimeError("dm-control's cheetah.xml changed; cannot lengthen the ground plane")
    xml = xml.replace(stock, 'pos="0 0 0" size="200 .8 .5"')
    physics = cheetah.Physics.from_xml_string(xml, assets)

    class CheetahBackward(cheetah.Cheetah):
        """Cheetah run, rewarded for speed in the -x direction."""

        def get_reward(self, physics):
            return rewards.tolerance(
                -physics.speed(),
                bounds=(cheetah._RUN_SPEED, float("inf")),
                margin=cheetah._RUN_SPEED,
                value_at_margin=0,
                sigmoid="linear",
            )

    task_cls = CheetahBackward if task == "run_backward" else cheetah.Cheetah
    return control.Environment(
        physics, task_cls(random=random), time_limit=cheetah._DEFAULT_TIME_LIMIT, **(environment_kwargs or {})
    )


EPISODE_STEPS = 1000  # dm-control's time limit of the suite tasks, in env steps (action repeat 1); Jaco: 250


class _DropSetTotalMass(logging.Filter):
    def filter(self, record: logging.LogRecord) -> bool:
        return "settotalmass" not in record.getMessage()


def quiet_settotalmass() -> None:
    """Drop the one third-party warning this package cannot fix: dm-control's cheetah and
    quadruped models use MuJoCo's deprecated `settotalmass`, which absl logs once per model
    compiled. Only that message is dropped (idempotent)."""
    absl = logging.getLogger("absl")
    if any(isinstance(f, _DropSetTotalMass) for f in absl.filters):
        return  # done already (every cheetah or quadruped env made calls this)
    absl.addFilter(_DropSetTotalMass())
    warnings.filterwarnings("ignore", message=".*settotalmass.*")


def load_dm_env(domain: str, task: str, seed: int | None = None, environment_kwargs: dict | None = None):
    """Build the dm-control environment for one of our tasks (action repeat 1, its own step
    limit). Jaco's is a composer environment and takes no `environment_kwargs`."""
    check_task(domain, task)
    if domain in ("cheetah", "quadruped"):
        quiet_settotalmass()
    if domain == "jaco":
        from maskdp_envs.jaco import load_jaco

        if environment_kwargs:
            raise ValueError(f"the Jaco composer task takes no environment_kwargs; got {sorted(environment_kwargs)}")
        return load_jaco(seed)
    random = np.random.RandomState(seed)
    if domain == "cheetah":
        return _cheetah_env(task, random, environment_kwargs)
    from dm_control import suite

    return suite.load(domain, task, task_kwargs={"random": random}, environment_kwargs=environment_kwargs)
