"""``hrlnav.sb3.VecEnv``: the simulator as a Stable-Baselines3 ``VecEnv`` (same-step autoreset,
the final observation in ``infos[i]["terminal_observation"]``)."""

from __future__ import annotations

from typing import Any, Optional, Sequence

import numpy as np
from gymnasium import spaces
from stable_baselines3.common.vec_env.base_vec_env import VecEnv as _SB3VecEnv

from hrlnav.vector import VectorEnv


class VecEnv(_SB3VecEnv):
    """``num_envs`` worlds as ``hrlnav.VectorEnv``'s, for SB3's algorithms. ``keys`` keeps only
    those observations (e.g. ``("far", "velocity")`` for the paper's flat agent); all by
    default. ``infos[i]`` of a step that ends an episode holds ``terminal_observation``,
    ``TimeLimit.truncated``, ``is_success`` and how the episode went."""

    def __init__(self, num_envs: int, keys: Optional[Sequence[str]] = None, **kwargs: Any):
        """``kwargs`` are ``hrlnav.VectorEnv``'s (``world``, ``config``, ``seed``, ``backend``,
        ``observation``, ``latents``, ``encoders``)."""
        self.venv = VectorEnv(num_envs, autoreset_mode="same_step", **kwargs)
        full = self.venv.single_observation_space
        if not isinstance(full, spaces.Dict):
            # observation="latent": one array, nothing to choose from.
            if keys is not None:
                raise ValueError("keys choose among the raw observations; observation='latent' is one array")
            self.keys = None
            super().__init__(num_envs, full, self.venv.single_action_space)
            self._actions: Optional[np.ndarray] = None
            return
        self.keys = list(keys) if keys is not None else list(full.spaces)
        missing = [k for k in self.keys if k not in full.spaces]
        if missing:
            raise ValueError(f"keys {missing} are not observations; they are {list(full.spaces)}")
        observation_space = spaces.Dict({k: full.spaces[k] for k in self.keys})
        super().__init__(num_envs, observation_space, self.venv.single_action_space)
        self._actions: Optional[np.ndarray] = None

    def _keep(self, obs):
        return obs if self.keys is None else {k: obs[k] for k in self.keys}

    def reset(self):
        seed = self._seeds[0] if self._seeds and self._seeds[0] is not None else None
        obs, _ = self.venv.reset(seed=seed)
        self._reset_seeds()
        return self._keep(obs)

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = actions

    def step_wait(self):
        obs, reward, terminated, truncated, infos = self.venv.step(self._actions)
        dones = np.logical_or(terminated, truncated)
        out = [{} for _ in range(self.num_envs)]
        for i in np.flatnonzero(dones):
            final = infos["final_obs"][i]
            episode = {k: v[i].item() for k, v in infos["final_info"].items() if not k.startswith("_")}
            out[i] = {
                "terminal_observation": self._keep(final),
                "TimeLimit.truncated": bool(truncated[i] and not terminated[i]),
                "is_success": bool(episode["success"]),
                **episode,
            }
        return self._keep(obs), reward.astype(np.float32), dones, out

    def close(self) -> None:
        self.venv.close()

    def get_attr(self, attr_name: str, indices=None):
        return [getattr(self.venv, attr_name) for _ in self._get_indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices=None) -> None:
        setattr(self.venv, attr_name, value)

    def env_method(self, method_name: str, *method_args, indices=None, **method_kwargs):
        return [getattr(self.venv, method_name)(*method_args, **method_kwargs) for _ in self._get_indices(indices)]

    def env_is_wrapped(self, wrapper_class, indices=None):
        return [False for _ in self._get_indices(indices)]

    def _get_indices(self, indices):
        if indices is None:
            return range(self.num_envs)
        if isinstance(indices, int):
            return [indices]
        return indices
