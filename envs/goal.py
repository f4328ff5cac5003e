"""`maskdp/<domain>-<task>-goal-v0`: reach one goal observation within a step budget.

The metric is the paper's: the L2 distance between the full flat observation and the goal,
minimised over the states reached within the budget (steps 1..budget). Lower is better.
"""

from __future__ import annotations

import numpy as np
from gymnasium import spaces

from maskdp_envs.base import check_array
from maskdp_envs.suite_env import SuiteEnv, l2, pinch


class GoalReachingEnv(SuiteEnv):
    """GoalEnv-style single-goal reaching from a suite of start/goal pairs.

    Observation (Dict):
        observation, achieved_goal: the current flat observation (identical arrays);
        desired_goal: the goal, a full flat observation;
        time_left: [steps left in the budget] as float32, so a policy needs nothing else.

    Reward: -L2(achieved_goal, desired_goal); `compute_reward` gives the same on batches.
    The episode truncates when the budget is spent; it never terminates.

    reset options: {"index": i} or {"physics": start_state, "goal": goal_obs, "budget": int}, with
    optionally "domain" (where the start state came from; another domain is refused).

    info: distance (to the goal now), min_distance (the paper's metric so far), time_left,
    step, index (suite entry, None when explicit), budget, physics; for Jaco also
    pinch_distance and min_pinch_distance, the same for the hand's pinch-site position alone.
    """

    kind = "goal"
    explicit_keys = ("goal", "budget")

    def __init__(self, domain: str, task: str, suite=None, render_mode: str | None = None, order=None, **render_kwargs):
        super().__init__(domain, task, suite, render_mode, order, **render_kwargs)
        d = self.spec_info.obs_dim
        box = spaces.Box(-np.inf, np.inf, (d,), np.float32)
        self.max_budget = int(max(self.suite.arrays["budget"].max(), 1))
        self.observation_space = spaces.Dict(
            {
                "observation": box,
                "achieved_goal": box,
                "desired_goal": box,
                "time_left": spaces.Box(0.0, np.inf, (1,), np.float32),
            }
        )

    def _explicit_entry(self, options):
        goal = check_array(
            "goal", options["goal"], (self.spec_info.obs_dim,), f" (a flat observation of {self.spec_info.name})"
        )
        return {
            "start_physics": options["physics"],
            "goal_obs": goal.astype(np.float32),
            "budget": self._check_budget("budget", options["budget"]),
            "goal_physics": None,
        }

    def compute_reward(self, achieved_goal, desired_goal, info=None):
        return -l2(achieved_goal, desired_goal)

    def _obs(self, obs):
        return {
            "observation": obs,
            "achieved_goal": obs.copy(),
            "desired_goal": self._goal.copy(),
            "time_left": np.array([self._budget - self._t], np.float32),
        }

    def _info(self, dist, obs):
        extra = {}
        if self.reports_pinch:
            d = pinch(obs, self._goal)
            self._min_pinch = min(self._min_pinch, d) if self._t else np.inf
            extra = {"pinch_distance": d, "min_pinch_distance": float(self._min_pinch)}
        return {
            **extra,
            "distance": float(dist),
            "min_distance": float(self._min),
            "time_left": self._budget - self._t,
            "step": self._t,
            "index": self._index,
            "budget": self._budget,
            "physics": self.task_env.get_physics_state(),
        }

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        entry, self._index = self._choose(options)
        obs = self._restore(entry)
        self._goal = np.asarray(entry["goal_obs"], np.float32)
        self._goal_physics = entry.get("goal_physics")
        self._budget, self._t, self._min = int(entry["budget"]), 0, np.inf
        self._min_pinch = np.inf
        return self._obs(obs), self._info(l2(obs, self._goal), obs)

    def step(self, action):
        self._check_started()
        if self._t >= self._budget:
            raise RuntimeError("step() called after the budget ran out; call reset()")
        obs, _ = self.task_env.advance(action)  # the task's reward is not this env's
        self._t += 1
        dist = l2(obs, self._goal)
        self._min = min(self._min, float(dist))
        return self._obs(obs), float(-dist), False, self._t >= self._budget, self._info(dist, obs)

    def _current_goal_physics(self):
        return self._goal_physics
