"""Jaco arm reaching (the paper's appendix, "Additional Domain: Jaco"): dm-control's composer
task `manipulation.load("reach_site_features")`, seen through the same flat-vector API as
the suite domains.

- Observation: 45 float32 numbers, the task's features in this fixed order (`OBS_KEYS`):
  target position (3), arm joint positions as (sin, cos) pairs (12), arm joint torques (6),
  arm joint velocities (6), hand joint positions (3) and velocities (3), pinch-site
  position (3) and rotation matrix (9, row-major).
- Action: 9 numbers in [-1, 1], scaled to the arm's joint velocity limits (6) and the
  hand's finger velocity limits (3) of dm-control's action spec.
- Physics state: 21 numbers, qpos (9), qvel (9) and the target position (3). The target is a
  site the task places at reset; it is not part of MuJoCo's state, so a stored state carries
  it and a restore puts it back.
- Episodes last 250 steps (dm-control's 10 s at 0.04 s per step). The reward is 1 while the
  hand's tool-centre point is within 5 cm of the target, decaying smoothly outside, so the
  best an episode can earn is 250.
"""

from __future__ import annotations

import numpy as np

from maskdp_envs.base import SuiteBackend, legacy_seed

OBS_KEYS = (
    "target_position",
    "jaco_arm/joints_pos",
    "jaco_arm/joints_torque",
    "jaco_arm/joints_vel",
    "jaco_arm/jaco_hand/joints_pos",
    "jaco_arm/jaco_hand/joints_vel",
    "jaco_arm/jaco_hand/pinch_site_pos",
    "jaco_arm/jaco_hand/pinch_site_rmat",
)
PINCH_SLICE = slice(33, 36)  # the pinch-site position inside the flat observation
TARGET_SLICE = slice(0, 3)  # the target position inside the flat observation
EPISODE_STEPS = 250
MAX_RETURN = 250.0  # reward <= 1 per step


def load_jaco(seed: int | None = None):
    """The composer environment (its own action spec, Dict observation, 250-step episodes)."""
    from dm_control import manipulation

    env = manipulation.load("reach_site_features", seed=seed)
    keys = tuple(env.observation_spec())
    if keys != OBS_KEYS:  # pragma: no cover - guards against a changed dm-control task
        raise RuntimeError(f"dm-control's reach_site_features observations changed: {keys}")
    return env


class JacoBackend(SuiteBackend):
    """How `DMControlEnv` drives the composer environment: the suite's way, plus the target."""

    def __init__(self, dm):
        spec = dm.action_spec()
        if not np.allclose(spec.minimum, -spec.maximum):  # pragma: no cover
            raise RuntimeError("the Jaco action spec is no longer symmetric")
        self.action_scale = np.asarray(spec.maximum, dtype=np.float64)

    @staticmethod
    def _target(dm):
        return dm.physics.bind(dm.task._target)

    def seed(self, dm, seed: int) -> None:
        dm.random_state.seed(legacy_seed(seed))

    def scale_action(self, action: np.ndarray) -> np.ndarray:
        return np.clip(action, -1.0, 1.0) * self.action_scale

    def get_state(self, dm) -> np.ndarray:
        return np.concatenate([dm.physics.get_state(), np.asarray(self._target(dm).pos, dtype=np.float64)])

    def write_state(self, dm, state: np.ndarray) -> None:
        self._target(dm).pos = state[-3:]  # a model parameter; the restore's forward pass places it
        super().write_state(dm, state[:-3])

    def observation(self, dm) -> dict:
        """The task's observation of the simulator as it is now (after a restore)."""
        dm._observation_updater.reset(dm._physics_proxy, dm.random_state)
        return dm._observation_updater.get_observation()

    def begin_episode(self, dm) -> None:
        """What composer's reset does besides recompiling the model and the task's initialisation
        (the restore's reset context sets the simulator's time, and so the time limit, to 0;
        `observation` resets the observation updater)."""
        dm._reset_next_step = False

    episode_model_fields = ("site_pos", "site_sameframe")  # the target site, placed anew each episode

    def recycle(self, dm) -> None:
        dm.physics.reset()
        dm._random_state = np.random.RandomState()
        dm._reset_next_step = True


def pinch_distance(obs_a, obs_b) -> np.ndarray:
    """Distance between the pinch-site positions of two flat observations (or batches)."""
    a = np.asarray(obs_a, dtype=np.float64)[..., PINCH_SLICE]
    b = np.asarray(obs_b, dtype=np.float64)[..., PINCH_SLICE]
    return np.linalg.norm(a - b, axis=-1)
