"""`maskdp/<domain>-<task>-prompt-v0`: continue a skill from a prompt of observed steps.

The episode starts from a stored state; the observation carries the C state-action pairs
that preceded it in a held-out episode. The reward is the task's own; the episode truncates
after `horizon` steps (the paper scores 20, 40 and 60).
"""

from __future__ import annotations

import numpy as np
from gymnasium import spaces

from maskdp_envs.base import check_array
from maskdp_envs.suite_env import SuiteEnv


class PromptEnv(SuiteEnv):
    """Skill prompting.

    Observation (Dict):
        observation: the current flat observation;
        prompt_observations: [C, D] the states before the start, oldest first;
        prompt_actions: [C, A] the action taken in each of them;
        time_left: [steps left before truncation] as float32.

    reset options: {"index": i} or {"physics", "prompt_observations", "prompt_actions"},
    optionally with "domain" (where the start state came from; another domain is refused).

    info: return (task reward summed so far), step, index, horizon, physics and, when the
    suite holds it for this horizon, reference_return (the suite's reference over the same
    steps: in the bundled suites, the deterministic expert's return from the same start).
    """

    kind = "prompt"
    explicit_keys = ("prompt_observations", "prompt_actions")

    def __init__(
        self,
        domain: str,
        task: str,
        suite=None,
        horizon: int = 60,
        render_mode: str | None = None,
        order=None,
        **render_kwargs,
    ):
        super().__init__(domain, task, suite, render_mode, order, **render_kwargs)
        if isinstance(horizon, bool) or not isinstance(horizon, (int, np.integer)) or horizon < 1:
            raise ValueError(f"horizon must be a positive int (the paper uses 20, 40, 60); got {horizon!r}")
        limit = self.spec_info.episode_steps
        if horizon > limit:
            raise ValueError(
                f"horizon {horizon} runs past the task's {limit}-step limit; the longest possible is {limit}"
            )
        self.horizon = int(horizon)
        self.context = int(self.suite.arrays["prompt_obs"].shape[1])
        d, a = self.spec_info.obs_dim, self.spec_info.action_dim
        self.observation_space = spaces.Dict(
            {
                "observation": spaces.Box(-np.inf, np.inf, (d,), np.float32),
                "prompt_observations": spaces.Box(-np.inf, np.inf, (self.context, d), np.float32),
                "prompt_actions": spaces.Box(-1.0, 1.0, (self.context, a), np.float32),
                "time_left": spaces.Box(0.0, np.inf, (1,), np.float32),
            }
        )

    def _explicit_entry(self, options):
        c, d, a = self.context, self.spec_info.obs_dim, self.spec_info.action_dim
        po = check_array("prompt_observations", options["prompt_observations"], (c, d))
        pa = check_array("prompt_actions", options["prompt_actions"], (c, a))
        if np.any(np.abs(pa) > 1):
            raise ValueError("reset option 'prompt_actions' must lie in [-1, 1]")
        return {
            "start_physics": options["physics"],
            "prompt_obs": po.astype(np.float32),
            "prompt_action": pa.astype(np.float32),
        }

    def _reference(self, entry):
        if "reference_return" in entry and self.horizon in self.suite.horizons:
            return float(entry["reference_return"][self.suite.horizons.index(self.horizon)])
        return None

    def _obs(self, obs):
        return {
            "observation": obs,
            "prompt_observations": self._prompt_obs.copy(),
            "prompt_actions": self._prompt_act.copy(),
            "time_left": np.array([self.horizon - self._t], np.float32),
        }

    def _info(self):
        info = {
            "return": self._return,
            "step": self._t,
            "index": self._index,
            "horizon": self.horizon,
            "physics": self.task_env.get_physics_state(),
        }
        if self._ref is not None:
            info["reference_return"] = self._ref
        return info

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        entry, self._index = self._choose(options)
        obs = self._restore(entry)
        self._prompt_obs = np.asarray(entry["prompt_obs"], np.float32)
        self._prompt_act = np.asarray(entry["prompt_action"], np.float32)
        self._ref = self._reference(entry)
        self._t, self._return = 0, 0.0
        return self._obs(obs), self._info()

    def step(self, action):
        self._check_started()
        if self._t >= self.horizon:
            raise RuntimeError("step() called after the horizon; call reset()")
        obs, reward, _, _, _ = self.task_env.step(action)
        self._t += 1
        self._return += reward
        return self._obs(obs), reward, False, self._t >= self.horizon, self._info()
