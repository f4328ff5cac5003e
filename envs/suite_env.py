"""Shared machinery of the goal, multigoal and prompt envs: an inner task env, a suite,
and the choice of suite entry at reset."""

from __future__ import annotations

import gymnasium as gym
import numpy as np

from maskdp_envs.base import DMControlEnv, check_array, check_options, check_state_domain
from maskdp_envs.suite import resolve_suite

RENDER_KWARGS = ("render_width", "render_height", "camera_id")  # passed on to the task env


class SuiteEnv(gym.Env):
    """Base class. Subclasses set `kind`, `explicit_keys` and implement `_start(entry)`.

    reset(seed=s) picks suite entry `np_random.integers(len(suite))`, so the same seed gives
    the same entry; `options={"index": i}` picks entry i; `options` holding all of
    `explicit_keys` (and "physics") describes an entry directly. With `order=[i, j, ...]`,
    a reset without options visits those entries in turn (cycling), which is how a vector
    env with autoreset walks through a suite deterministically.
    """

    kind = ""
    explicit_keys: tuple[str, ...] = ()
    _t: int | None = None  # steps into the episode; None before the first reset
    metadata = {"render_modes": ["rgb_array"], "render_fps": 40}  # fps set per task in __init__

    def __init__(self, domain: str, task: str, suite=None, render_mode: str | None = None, order=None, **render_kwargs):
        unknown = sorted(set(render_kwargs) - set(RENDER_KWARGS))
        if unknown:
            raise TypeError(
                f"{type(self).__name__} got unknown keyword argument(s) {unknown}; it takes suite, render_mode, "
                f"order and the rendering arguments {list(RENDER_KWARGS)}"
            )
        self.task_env = DMControlEnv(domain, task, render_mode=render_mode, **render_kwargs)
        self.spec_info = self.task_env.spec_info
        self.reports_pinch = self.spec_info.domain == "jaco"  # an arm: where the hand is, too
        self.suite = resolve_suite(suite, domain, task, self.kind)
        self.render_mode = render_mode
        self.metadata = {
            **self.metadata,
            "render_modes": ["rgb_array"],
            "render_fps": self.task_env.metadata["render_fps"],
        }
        self.action_space = self.task_env.action_space
        self._render_kwargs = render_kwargs
        self._goal_renderer: DMControlEnv | None = None
        self._order = None if order is None else self._check_order(order)
        self._next = 0

    def _check_order(self, order) -> list[int]:
        """`order`: a non-empty list of entry numbers (ints; never rounded) in [0, len(suite))."""
        n = len(self.suite)
        entries = list(order) if isinstance(order, (list, tuple, range, np.ndarray)) else None
        if not entries or not all(isinstance(i, (int, np.integer)) and not isinstance(i, bool) for i in entries):
            raise ValueError(f"order must be a non-empty list of int entries in [0, {n}); got {order!r}")
        bad = [int(i) for i in entries if not 0 <= i < n]
        if bad:
            raise ValueError(f"order must be a non-empty list of entries in [0, {n}); bad: {bad}")
        return [int(i) for i in entries]

    def _check_started(self) -> None:
        if self._t is None:
            raise RuntimeError(
                f"step() called before reset() on {self.spec.id if self.spec else type(self).__name__}; "
                "call reset() first"
            )

    # -- entry choice
    def _choose(self, options: dict | None) -> tuple[dict, int | None]:
        allowed = ("index", "physics", "domain") + self.explicit_keys
        options = {k: v for k, v in check_options(options, allowed).items() if v is not None}  # None: not given
        if options.get("domain") is not None:
            if "physics" not in options:
                raise ValueError("reset option 'domain' names the domain of a 'physics' state; give 'physics' with it")
            check_state_domain(options["domain"], self.spec_info)
        explicit = [k for k in ("physics",) + self.explicit_keys if k in options]
        if "index" in options and explicit:
            raise ValueError(f"reset options: give either 'index' or {['physics', *self.explicit_keys]}, not both")
        if explicit:
            missing = [k for k in ("physics",) + self.explicit_keys if k not in options]
            if missing:
                raise ValueError(
                    f"reset options describe an entry explicitly but lack {missing}; "
                    f"expected all of {['physics', *self.explicit_keys]}"
                )
            return self._explicit_entry(options), None
        if "index" in options:
            index = options["index"]
            if isinstance(index, bool) or not isinstance(index, (int, np.integer)):
                raise ValueError(f"reset option 'index' must be an int in [0, {len(self.suite)}); got {index!r}")
        elif self._order is not None:
            index = self._order[self._next % len(self._order)]
            self._next += 1
        else:
            index = int(self.np_random.integers(len(self.suite)))
        return self.suite.entry(index), int(index)

    def _explicit_entry(self, options: dict) -> dict:
        raise NotImplementedError

    def _check_budget(self, name: str, value, shape=()) -> np.ndarray:
        """Step counts in [1, the task's step limit]: an episode cannot outlast the simulator's."""
        arr = np.asarray(value)
        limit = self.spec_info.episode_steps
        if arr.shape != shape or not np.issubdtype(arr.dtype, np.integer) or np.any(arr < 1) or np.any(arr > limit):
            raise ValueError(
                f"reset option {name!r} must be int(s) of shape {shape} in [1, {limit}] ({self.spec_info.name}'s "
                f"step limit); got {value!r}"
            )
        return arr.astype(np.int64)

    def _restore(self, entry: dict) -> np.ndarray:
        """Reset the simulator to the entry's start state; returns the simulator's own observation."""
        physics = check_array(
            "physics", entry["start_physics"], (self.spec_info.physics_dim,), f" for {self.spec_info.name}"
        )
        obs, _ = self.task_env.reset(options={"physics": physics})
        return obs

    # -- rendering
    def _render_goal(self, goal_physics) -> np.ndarray:
        """Render a goal state in a separate simulator, so the rollout's physics is never touched."""
        if self._goal_renderer is None:
            self._goal_renderer = DMControlEnv(
                self.spec_info.domain, self.spec_info.task, render_mode="rgb_array", **self._render_kwargs
            )
            self._goal_renderer.reset(seed=0)
        self._goal_renderer.set_physics_state(goal_physics)
        return self._goal_renderer.render()

    def render(self):
        """The current frame; where the current goal's physics is known, the goal frame beside it."""
        if self.render_mode is None:
            gym.logger.warn("render() called with render_mode=None; pass render_mode='rgb_array'")
            return None
        frame = self.task_env.render()
        goal_physics = self._current_goal_physics()
        if goal_physics is None:
            return frame
        goal = self._render_goal(goal_physics)
        return np.concatenate([frame, (0.5 * goal + 0.5 * 255).astype(np.uint8)], axis=1)

    def _current_goal_physics(self):
        return None

    def close(self):
        self.task_env.close()
        if self._goal_renderer is not None:
            self._goal_renderer.close()


def pinch(a, b) -> float:
    """Jaco: the distance between the pinch-site positions of two flat observations."""
    from maskdp_envs.jaco import pinch_distance

    return float(pinch_distance(a, b))


def l2(a, b) -> np.ndarray:
    """L2 distance over the last axis; works on single vectors and batches."""
    return np.linalg.norm(np.asarray(a, dtype=np.float64) - np.asarray(b, dtype=np.float64), axis=-1)
