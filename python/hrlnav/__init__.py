"""hrlnav from Python: the batched lidar simulator as a Gymnasium ``VectorEnv`` (and as a
single env, and as a Stable-Baselines3 ``VecEnv``), and the agents trained by ``hrlnav train``.

>>> import hrlnav
>>> envs = hrlnav.VectorEnv(1024, world="mazes")
>>> obs, infos = envs.reset(seed=0)
>>> obs, rewards, terminated, truncated, infos = envs.step(envs.action_space.sample())
"""

import gymnasium

from hrlnav._native import Policy as _NativePolicy
from hrlnav.config import config_text
from hrlnav.env import NavEnv
from hrlnav.vector import VectorEnv

__all__ = ["NavEnv", "Policy", "VectorEnv", "config_text"]


class Policy:
    """A trained agent from a run folder (``hrlnav train --out DIR``), behind the safety filter
    its run chose, acting as ``hrlnav eval`` does.

    ``config`` is the simulator config ``hrlnav eval`` runs it in (its run's, without the
    curriculum), for ``VectorEnv(config=policy.config)``.
    """

    def __init__(self, native: _NativePolicy):
        self._native = native

    @staticmethod
    def load(run: str) -> "Policy":
        """The agent of run folder ``run`` (e.g. ``"results/hrl/rooms"``)."""
        return Policy(_NativePolicy.load(str(run)))

    @property
    def config(self) -> str:
        return self._native.config

    @property
    def agent(self) -> str:
        """``"hrl"`` or ``"flat"``."""
        return self._native.agent

    def act(self, obs: dict, episode_start=None):
        """Actions ``[N, 2]`` in ``[-1, 1]`` for a ``VectorEnv``'s observations ``obs``;
        ``episode_start[i]`` says that row ``i`` is an episode's first observation
        (``VectorEnv.episode_start``; every row at the first call)."""
        return self._native.act(obs, episode_start)


def _register() -> None:
    for world in ("rooms", "mazes", "lab"):
        name = f"hrlnav/{world.capitalize()}-v0"
        if name not in gymnasium.registry:
            gymnasium.register(
                id=name,
                entry_point="hrlnav.env:NavEnv",
                vector_entry_point="hrlnav.vector:VectorEnv",
                kwargs={"world": world},
            )


_register()
