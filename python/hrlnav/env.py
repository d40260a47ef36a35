"""One world as a Gymnasium ``Env`` (``gymnasium.make("hrlnav/Mazes-v0")``)."""

from __future__ import annotations

from typing import Any, Optional

import gymnasium
import numpy as np
from gymnasium import spaces

from hrlnav._native import Sim
from hrlnav.config import config_text
from hrlnav.vector import as_actions, episode_info, features, latent_space, observation_space


class NavEnv(gymnasium.Env):
    """One world of ``world`` from ``config`` (as ``hrlnav.VectorEnv``'s): the same
    observations, actions, rewards and episode ends. ``reset(seed=s)`` draws the world of
    seed ``s``; ``reset()`` one from the env's own random stream. ``observation``, ``latents``
    and ``encoders`` choose the raw dict or the paper's features, as ``hrlnav.VectorEnv``'s."""

    metadata = {"render_modes": []}

    def __init__(
        self,
        world: str = "mazes",
        config: Optional[Any] = None,
        backend: str = "cpu",
        observation: str = "raw",
        latents: str = "far",
        encoders: Optional[str] = None,
    ):
        text, origin = config_text(config)
        self._sim = Sim(1, world, text, origin, backend)
        self.world = self._sim.world
        self._latents = features(self._sim, observation, latents, encoders)
        self.observation_space = observation_space(self._sim) if self._latents is None else latent_space(self._latents)
        self.action_space = spaces.Box(-1.0, 1.0, (2,), np.float32)

    def reset(self, *, seed: Optional[int] = None, options: Optional[dict] = None):
        super().reset(seed=seed)
        world_seed = int(seed) if seed is not None else int(self.np_random.integers(0, 2**62))
        return self._one(self._sim.reset(world_seed)), {}

    def _one(self, obs: dict):
        """The first (only) row of the simulator's arrays ``obs``, as this env hands it out."""
        if self._latents is not None:
            return self._latents.observe(obs)[0]
        return {key: value[0].copy() for key, value in obs.items()}

    def step(self, action):
        action = as_actions(action, 1, "action")
        obs, reward, terminated, truncated, ended, final_obs, final_info = self._sim.step(action)
        if len(ended):
            obs, info = final_obs, episode_info(final_info, 0)
        else:
            info = {}
        return self._one(obs), float(reward[0]), bool(terminated[0]), bool(truncated[0]), info
