"""`maskdp/<domain>-<task>-v0`: a dm-control task as a Gymnasium env, built on shimmy.

The observation is one float32 vector in dm-control's own spec order (the order of
`flat_observation=True`, which ExoRL and MaskDP data use), not gymnasium's sorted-Dict
order.
"""

from __future__ import annotations

import hashlib
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from maskdp_envs.tasks import load_dm_env, task_spec

RESET_OPTIONS = ("physics", "domain")

# A stored state may sit a little outside a joint's range or inside the floor: MuJoCo's
# limits and contacts are soft. Over every state of the bundled suites the largest excess
# is 0.41 (walker, rad or m) and the deepest contact 0.063 m. These bounds catch a broken
# state, not a foreign one: most cheetah states (the same length as walker's) pass walker's
# check, so only the `domain` option tells them apart.
JOINT_SLACK = 0.6
MAX_PENETRATION = 0.15
QUAT_TOLERANCE = 1e-3


def check_array(name: str, value: Any, shape: tuple[int, ...], what: str = "") -> np.ndarray:
    """Return `value` as float64, or raise a ValueError saying which shape was expected."""
    try:
        raw = np.asarray(value)
    except (TypeError, ValueError) as err:  # ragged sequences
        raise ValueError(f"{name} must be a numeric array of shape {shape}{what}; got {type(value).__name__}") from err
    if raw.dtype.kind not in "fiu":  # strings, bools, complex, objects: nothing a number should be read from
        raise ValueError(
            f"{name} must be a numeric (float or integer) array of shape {shape}{what}; got dtype {raw.dtype}"
        )
    arr = raw.astype(np.float64)
    if arr.shape != shape:
        raise ValueError(f"{name} has shape {arr.shape}; expected {shape}{what}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} contains NaN or inf; expected finite values")
    return arr


def legacy_seed(seed: int):
    """A seed numpy's RandomState (dm-control's generator) takes: the seed itself below 2**32,
    as before; a larger one (Gymnasium takes any int >= 0) as SeedSequence's 4 words."""
    return int(seed) if int(seed) < 2**32 else np.random.SeedSequence(int(seed)).generate_state(4)


def check_options(options: dict | None, allowed: tuple[str, ...]) -> dict:
    if options is None:
        return {}
    if not isinstance(options, dict):
        raise ValueError(f"reset options must be a dict with keys among {list(allowed)}; got {type(options).__name__}")
    unknown = sorted(set(options) - set(allowed))
    if unknown:
        raise ValueError(f"unknown reset option(s) {unknown}; expected keys among {list(allowed)}")
    return options


def check_state_domain(domain: str | None, spec) -> None:
    """Refuse a physics state recorded in another domain (None: not known, nothing to check)."""
    if domain is not None and domain != spec.domain:
        raise ValueError(
            f"physics state was recorded in the {domain!r} domain; this env is {spec.name} (domain {spec.domain!r})"
        )


def implausibility(physics) -> str | None:
    """What makes the simulator's current state impossible for its model, or None."""
    model, data = physics.model, physics.data
    limited = np.flatnonzero(model.jnt_limited.astype(bool) & (model.jnt_type >= 2))  # slide, hinge
    if limited.size:
        q = data.qpos[model.jnt_qposadr[limited]]
        lo, hi = model.jnt_range[limited, 0], model.jnt_range[limited, 1]
        excess = np.maximum(lo - q, q - hi)
        worst = int(np.argmax(excess))
        if excess[worst] > JOINT_SLACK:
            j = int(limited[worst])
            return (
                f"joint {model.id2name(j, 'joint')!r} is at {q[worst]:.3f}, {excess[worst]:.3f} outside its range "
                f"[{lo[worst]:.3f}, {hi[worst]:.3f}] (allowed slack {JOINT_SLACK})"
            )
    for j in np.flatnonzero(model.jnt_type == 0):  # free joints: position, then a unit quaternion
        a = int(model.jnt_qposadr[j])
        norm = float(np.linalg.norm(data.qpos[a + 3 : a + 7]))
        if abs(norm - 1.0) > QUAT_TOLERANCE:
            return f"free joint {model.id2name(int(j), 'joint')!r} has a quaternion of norm {norm:.4f}; expected 1"
    if data.ncon:
        depth = -float(data.contact.dist[: data.ncon].min())
        if depth > MAX_PENETRATION:
            return f"a contact penetrates {depth:.3f} m (at most {MAX_PENETRATION} m expected)"
    return None


class SuiteBackend:
    """How `DMControlEnv` drives a dm-control suite task (`dm_control.rl.control.Environment`);
    `maskdp_envs.jaco.JacoBackend` does the same for the composer-built Jaco task."""

    def __init__(self, dm):
        pass

    def seed(self, dm, seed: int) -> None:
        dm.task.random.seed(legacy_seed(seed))

    def scale_action(self, action: np.ndarray) -> np.ndarray:
        return np.clip(action, -1.0, 1.0)

    def get_state(self, dm) -> np.ndarray:
        return dm.physics.get_state().copy()

    def write_state(self, dm, state: np.ndarray) -> None:
        physics = dm.physics
        with physics.reset_context():
            physics.set_state(state)
            # Controls and the solver's warm start are not part of the state; clearing them
            # makes the restored observation (force/acceleration sensors included) independent
            # of whatever ran before.
            physics.data.ctrl[:] = 0.0
            physics.data.qacc_warmstart[:] = 0.0

    def observation(self, dm) -> dict:
        return dm.task.get_observation(dm.physics)

    def begin_episode(self, dm) -> None:
        """What `dm.reset()` does besides the task's initialisation: a fresh step count."""
        dm._reset_next_step = False
        dm._step_count = 0

    episode_model_fields: tuple[str, ...] = ()  # model arrays the task itself rewrites each episode

    def recycle(self, dm) -> None:
        dm.physics.reset()  # mj_resetData: qpos, qvel, act, ctrl, warm start as the model defines them
        dm.task._random = np.random.RandomState()  # an unseeded generator, as a fresh env's
        dm._reset_next_step = True

    def reward_at(self, dm, physics) -> float:
        """`dm`'s task reward in `physics` (a simulator of the same model)."""
        return float(dm.task.get_reward(physics))


def backend_for(domain: str, dm):
    if domain == "jaco":
        from maskdp_envs.jaco import JacoBackend

        return JacoBackend(dm)
    return SuiteBackend(dm)


# Compiling a MuJoCo model is most of the cost of making an env (about 0.1 s for walker). A
# closed env without rendering hands its dm-control simulator here, and the next env of the
# same task takes it, reset to the state a fresh one has (`recycle`), so an evaluation that
# makes 16 envs per suite compiles each task's model 16 times per process, not per suite.
_POOL: dict[tuple[str, str], list] = {}
POOL_SIZE = 32  # simulators kept per task


def model_fingerprint(physics, skip: tuple[str, ...] = ()) -> str:
    """sha256 over the compiled model's numeric arrays and options (textures aside, `skip`
    left out): what tells a simulator whose model a user edited (masses, gravity, friction,
    for domain randomisation) from a stock one. About 2 ms."""
    model = physics.model.ptr
    h = hashlib.sha256()
    for owner, prefix in ((model, ""), (model.opt, "opt.")):
        for name in dir(owner):
            if name.startswith("_") or name.startswith("tex_") or name in skip:
                continue
            value = getattr(owner, name)
            if isinstance(value, (np.ndarray, int, float)) and not isinstance(value, bool):
                h.update((prefix + name).encode())
                h.update(np.ascontiguousarray(value).tobytes())
    return h.hexdigest()


def _stock_fingerprint(domain: str, dm) -> str:
    return model_fingerprint(dm.physics, backend_for(domain, dm).episode_model_fields)


def _take_simulator(domain: str, task: str):
    pool = _POOL.get((domain, task))
    if not pool:
        dm = load_dm_env(domain, task)
        dm._maskdp_stock_model = _stock_fingerprint(domain, dm)  # checked before it is pooled again
        return dm
    dm = pool.pop()
    backend_for(domain, dm).recycle(dm)
    return dm


class DMControlEnv(gym.Env):
    """A dm-control task with a flat float32 observation and physics-state resets.

    reset options:
        physics: a stored physics state (`info["physics"]` of an earlier step, or the
            `physics` array of an episode file) to start from instead of a random start.
            It must have this task's length and be plausible for this domain's model
            (joints within their ranges, free-joint quaternions of unit norm, no deep
            ground penetration), else a ValueError names what is wrong.
        domain: the domain the physics state was recorded in (an episode directory's or
            a suite's `domain`, or `env.unwrapped.spec_info.domain` of the env it came
            from). Give it where you have it: a length and a plausibility check cannot
            tell every walker state from a cheetah state (both are 18 long); a name can.

    info keys (reset and step):
        physics: float64 copy of the current physics state (qpos, qvel, act).
        discount: dm-control's discount of the step (1.0 in these tasks).
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 40}

    def __init__(
        self,
        domain: str,
        task: str,
        render_mode: str | None = None,
        render_width: int = 320,
        render_height: int = 240,
        camera_id: int = 0,
    ):
        from shimmy.dm_control_compatibility import DmControlCompatibilityV0

        self.spec_info = task_spec(domain, task)
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode {render_mode!r} is not supported; expected None or 'rgb_array'")
        self._pooled = render_mode is None
        self._closed = False
        self._dm = _take_simulator(domain, task) if self._pooled else load_dm_env(domain, task)
        self._shimmy = DmControlCompatibilityV0(
            self._dm,
            render_mode=render_mode,
            render_kwargs={"width": render_width, "height": render_height, "camera_id": camera_id},
        )
        self._backend = backend_for(domain, self._dm)
        self._keys = list(self._dm.observation_spec().keys())  # dm-control spec order
        self.render_mode = render_mode
        # shimmy writes control_timestep*1000 here; the right figure is steps per second.
        self.metadata = {**self.metadata, "render_fps": 1.0 / self._dm.control_timestep()}
        d = self.spec_info
        self.observation_space = spaces.Box(-np.inf, np.inf, (d.obs_dim,), np.float32)
        self.action_space = spaces.Box(-1.0, 1.0, (d.action_dim,), np.float32)

    @property
    def physics(self):
        """The dm-control Physics object (read it; don't step it behind the env's back)."""
        return self._dm.physics

    @property
    def dt(self) -> float:
        return self._dm.control_timestep()

    def _flatten(self, obs: dict) -> np.ndarray:
        return np.concatenate([np.asarray(obs[k], dtype=np.float64).ravel() for k in self._keys]).astype(np.float32)

    def _info(self, discount: float = 1.0) -> dict:
        return {"physics": self.get_physics_state(), "discount": float(discount)}

    def get_physics_state(self) -> np.ndarray:
        """float64 copy of the state a reset can restore: qpos, qvel, act (and, for Jaco, the
        target position)."""
        return self._backend.get_state(self._dm)

    def set_physics_state(self, state, domain: str | None = None) -> np.ndarray:
        """Restore a stored physics state; returns the observation the simulator gives there.

        `domain`, where given, must be this env's domain. A state that is implausible for
        this domain's model is refused, and the simulator is left as it was."""
        name = self.spec_info.name
        check_state_domain(domain, self.spec_info)
        state = check_array(
            "physics state", state, (self.spec_info.physics_dim,), f" for {name} ({self.spec_info.state_layout})"
        )
        physics = self._dm.physics
        before = self.get_physics_state()
        self._backend.write_state(self._dm, state)
        problem = implausibility(physics)
        if problem is not None:
            self._backend.write_state(self._dm, before)
            raise ValueError(
                f"physics state is not a plausible {self.spec_info.domain} state: {problem}. "
                "Is it from another domain of the same length?"
            )
        return self._flatten(self._backend.observation(self._dm))

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        self._check_open()
        options = check_options(options, RESET_OPTIONS)
        if options.get("physics") is not None:  # refuse a bad state before the episode is touched
            self.set_physics_state(options["physics"], options.get("domain"))
        elif options.get("domain") is not None:
            raise ValueError("reset option 'domain' names the domain of a 'physics' state; give 'physics' with it")
        super().reset(seed=seed)
        if seed is not None:
            self._backend.seed(self._dm, seed)
        if options.get("physics") is not None:
            # The stored state replaces whatever the task's episode initialisation would place
            # (Jaco's recompiled model and IK arm placement, quadruped's drop search): only the
            # episode's bookkeeping starts afresh. Same observations and rollouts as a full
            # reset followed by the restore (tests/test_envs_api.py), at a fraction of the cost.
            # The state was written and checked above; nothing since has touched the simulator.
            self._backend.begin_episode(self._dm)
            gym.Env.reset(self._shimmy, seed=seed)
            if seed is not None:
                self._shimmy.np_random = np.random.RandomState(seed=legacy_seed(seed))
            return self._flatten(self._backend.observation(self._dm)), self._info()
        obs, _ = self._shimmy.reset()
        return self._flatten(obs), self._info()

    def step(self, action):
        self._check_open()
        action = check_array("action", action, (self.spec_info.action_dim,), f" for {self.spec_info.name}")
        if self._dm._reset_next_step:  # dm-control's own step limit (or no reset yet)
            raise RuntimeError(
                f"step() called after the {self.spec_info.name} episode ended (dm-control's "
                f"{self.spec_info.episode_steps}-step limit) or before reset(); call reset()"
            )
        obs, reward, terminated, truncated, info = self._shimmy.step(self._backend.scale_action(action))
        return (
            self._flatten(obs),
            float(reward),
            bool(terminated),
            bool(truncated),
            self._info(info.get("timestep.discount", 1.0)),
        )

    def advance(self, action) -> tuple[np.ndarray, bool]:
        """`step` without the task's reward, for envs that score something else (the goal
        envs): returns (flat observation, whether dm-control's episode ended). The physics and
        observation are exactly `step`'s; what is skipped is the reward, shimmy's conversion
        of the time step and the info dict, about a third of a walker step's time."""
        self._check_open()
        action = check_array("action", action, (self.spec_info.action_dim,), f" for {self.spec_info.name}")
        dm = self._dm
        if not all(hasattr(dm, k) for k in ("_task", "_physics", "_n_sub_steps", "_step_count", "_step_limit")):
            obs, _, terminated, truncated, _ = self.step(action)  # another dm-control layout: the full step
            return obs, terminated or truncated
        if dm._reset_next_step:
            raise RuntimeError(
                f"step() called after the {self.spec_info.name} episode ended (dm-control's "
                f"{self.spec_info.episode_steps}-step limit) or before reset(); call reset()"
            )
        # dm_control.rl.control.Environment.step (the pinned dm-control), less get_reward
        dm._task.before_step(np.clip(action, -1.0, 1.0), dm._physics)
        dm._physics.step(dm._n_sub_steps)
        dm._task.after_step(dm._physics)
        obs = self._flatten(dm._task.get_observation(dm._physics))
        dm._step_count += 1
        ended = dm._step_count >= dm._step_limit or dm._task.get_termination(dm._physics) is not None
        if ended:
            dm._reset_next_step = True
        return obs, ended

    def _check_open(self) -> None:
        if self._closed:
            raise RuntimeError(f"this {self.spec_info.name} env was closed; make a new one")

    def render(self):
        self._check_open()
        if self.render_mode is None:
            gym.logger.warn("render() called with render_mode=None; pass render_mode='rgb_array'")
            return None
        return self._shimmy.render()

    def close(self):
        if self._closed:
            return
        self._closed = True
        domain = self.spec_info.domain
        pool = _POOL.setdefault((domain, self.spec_info.task), [])
        stock = self._pooled and _stock_fingerprint(domain, self._dm) == self._dm._maskdp_stock_model
        if stock and len(pool) < POOL_SIZE:  # a simulator whose model was edited is not handed on
            pool.append(self._dm)  # reused by the next env of this task (see `_take_simulator`)
        else:
            self._shimmy.close()
        self._dm = None
