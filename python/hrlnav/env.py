"""One world as a Gymnasium ``Env`` (``gymnasium.make("hrlnav/Mazes-v0")``)."""

from __future__ import annotations

from typing import Any, Optional

import gymnasium
import numpy as np
from gymnasium import spaces

from hrlnav._native import Sim
from hrlnav.config import config_text
from hrlnav.vector import episode_info, observation_space


class NavEnv(gymnasium.Env):
    """One world of ``world`` from ``config`` (as ``hrlnav.VectorEnv``'s): the same
    observations, actions, rewards and episode ends. ``reset(seed=s)`` draws the world of
    seed ``s``; ``reset()`` one from the env's own random stream."""

    metadata = {"render_modes": []}

    def __init__(self, world: str = "mazes", config: Optional[Any] = None, backend: str = "cpu"):
        text, origin = config_text(config)
        self._sim = Sim(1, world, text, origin, backend)
        self.world = self._sim.world
        self.observation_space = observation_space(self._sim)
        self.action_space = spaces.Box(-1.0, 1.0, (2,), np.float32)

    def reset(self, *, seed: Optional[int] = None, options: Optional[dict] = None):
        super().reset(seed=seed)
        world_seed = int(seed) if seed is not None else int(self.np_random.integers(0, 2**62))
        obs = self._sim.reset(world_seed)
        return {key: value[0].copy() for key, value in obs.items()}, {}

    def step(self, action):
        action = np.ascontiguousarray(action, dtype=np.float32).reshape(1, 2)
        obs, reward, terminated, truncated, ended, final_obs, final_info = self._sim.step(action)
        if len(ended):
            obs, info = final_obs, episode_info(final_info, 0)
        else:
            info = {}
        return {key: value[0].copy() for key, value in obs.items()}, float(reward[0]), bool(terminated[0]), bool(truncated[0]), info
