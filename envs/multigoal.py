"""`maskdp/<domain>-<task>-multigoal-v0`: reach K goals in sequence, each by its own deadline.

Goal k has a deadline `budget[k]` steps after the start (offset + 5 in the protocol). The
states counted for goal k are those at steps deadline[k-1]+1 .. deadline[k] (steps 1..deadline[0]
for the first), and its score is the minimum L2 distance over them. The episode truncates at
the last deadline.
"""

from __future__ import annotations

import numpy as np
from gymnasium import spaces

from maskdp_envs.base import check_array
from maskdp_envs.suite_env import SuiteEnv, l2, pinch


class MultiGoalEnv(SuiteEnv):
    """Sequential multi-goal reaching with foresight of every remaining goal.

    Observation (Dict):
        observation, achieved_goal: the current flat observation;
        desired_goal: the current goal (the first whose deadline has not passed);
        goals: [K, D] all goals in order (so a planner can look ahead);
        time_left: [K] float32 steps until each goal's deadline, 0 once it has passed.

    Reward: -L2 to the goal the new state counts for. reset options: {"index": i} or
    {"physics": start_state, "goals": [K, D], "budgets": K increasing ints}, optionally with
    "domain" (where the start state came from; another domain is refused).

    info: distance, goal_index (the goal the state counted for), min_distances [K] (inf for
    goals not reached yet; final at truncation), mean_min_distance (at truncation), step,
    index, budgets, physics; for Jaco also pinch_distance (the hand's pinch site to the current
    goal's) and min_pinch_distances [K], the same minima for the pinch-site position alone.
    """

    kind = "multigoal"
    explicit_keys = ("goals", "budgets")

    def __init__(self, domain: str, task: str, suite=None, render_mode: str | None = None, order=None, **render_kwargs):
        super().__init__(domain, task, suite, render_mode, order, **render_kwargs)
        d = self.spec_info.obs_dim
        self.num_goals = int(self.suite.arrays["goal_obs"].shape[1])
        box = spaces.Box(-np.inf, np.inf, (d,), np.float32)
        self.observation_space = spaces.Dict(
            {
                "observation": box,
                "achieved_goal": box,
                "desired_goal": box,
                "goals": spaces.Box(-np.inf, np.inf, (self.num_goals, d), np.float32),
                "time_left": spaces.Box(0.0, np.inf, (self.num_goals,), np.float32),
            }
        )

    def _explicit_entry(self, options):
        k, d = self.num_goals, self.spec_info.obs_dim
        goals = check_array("goals", options["goals"], (k, d), f" ({k} flat observations of {self.spec_info.name})")
        budgets = self._check_budget("budgets", options["budgets"], (k,))
        if np.any(np.diff(budgets) <= 0):
            raise ValueError(f"reset option 'budgets' must be strictly increasing deadlines; got {budgets.tolist()}")
        return {
            "start_physics": options["physics"],
            "goal_obs": goals.astype(np.float32),
            "budget": budgets,
            "goal_physics": None,
        }

    def compute_reward(self, achieved_goal, desired_goal, info=None):
        return -l2(achieved_goal, desired_goal)

    def _current(self) -> int:
        """The goal the next state will count for (the last one once all have passed)."""
        return int(min(np.searchsorted(self._deadlines, self._t + 1), self.num_goals - 1))

    def _obs(self, obs):
        return {
            "observation": obs,
            "achieved_goal": obs.copy(),
            "desired_goal": self._goals[self._current()].copy(),
            "goals": self._goals.copy(),
            "time_left": np.maximum(self._deadlines - self._t, 0).astype(np.float32),
        }

    def _info(self, dist, goal_index, obs):
        info = {}
        if self.reports_pinch:
            d = pinch(obs, self._goals[goal_index])
            if self._t:
                self._min_pinch[goal_index] = min(self._min_pinch[goal_index], d)
            info = {"pinch_distance": d, "min_pinch_distances": self._min_pinch.copy()}
        info |= {
            "distance": float(dist),
            "goal_index": goal_index,
            "min_distances": self._mins.copy(),
            "step": self._t,
            "index": self._index,
            "budgets": self._deadlines.copy(),
            "physics": self.task_env.get_physics_state(),
        }
        if self._t >= self._deadlines[-1]:
            info["mean_min_distance"] = float(self._mins.mean())
        return info

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        entry, self._index = self._choose(options)
        obs = self._restore(entry)
        self._goals = np.asarray(entry["goal_obs"], np.float32)
        self._goal_physics = entry.get("goal_physics")
        self._deadlines = np.asarray(entry["budget"], np.int64)
        self._t, self._mins = 0, np.full(self.num_goals, np.inf)
        self._min_pinch = np.full(self.num_goals, np.inf)
        return self._obs(obs), self._info(l2(obs, self._goals[0]), 0, obs)

    def step(self, action):
        self._check_started()
        if self._t >= self._deadlines[-1]:
            raise RuntimeError("step() called after the last deadline; call reset()")
        k = self._current()
        obs, _ = self.task_env.advance(action)  # the task's reward is not this env's
        self._t += 1
        dist = l2(obs, self._goals[k])
        self._mins[k] = min(self._mins[k], float(dist))
        return self._obs(obs), float(-dist), False, bool(self._t >= self._deadlines[-1]), self._info(dist, k, obs)

    def _current_goal_physics(self):
        return None if self._goal_physics is None else self._goal_physics[self._current()]
