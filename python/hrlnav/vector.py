"""``hrlnav.VectorEnv``: N simulated worlds stepped in one call, as a Gymnasium ``VectorEnv``."""

from __future__ import annotations

from typing import Any, Optional, Sequence, Union

import gymnasium
import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode
from gymnasium.vector.utils import batch_space

from hrlnav._native import Latents, Sim
from hrlnav.config import config_text


def observation_space(sim: Sim) -> spaces.Dict:
    """One env's observation: the scan, its hit classes, the far and near grids, the executed
    velocity, the odometry since the episode's start and over the last step."""
    b, far, near = sim.beams, sim.far_size, sim.near_size
    v_min, v_max, omega_max = sim.limits
    step_xy, step_theta, since = sim.odometry_bounds
    f32 = np.float32
    return spaces.Dict(
        {
            # m; a beam without a return reads the lidar's maximum range.
            "ranges": spaces.Box(0.0, sim.range_max, (b,), f32),
            # 0 nothing, 1 a wall, 2 the target pole.
            "hits": spaces.Box(0, 2, (b,), np.uint8),
            # [occupancy (free 0, unknown 0.5, occupied 1), target (0 or 1)] x cells, robot frame.
            "far": spaces.Box(0.0, 1.0, (2, far, far), f32),
            "near": spaces.Box(0.0, 1.0, (2, near, near), f32),
            # (v m/s, omega rad/s) as executed.
            "velocity": spaces.Box(np.array([v_min, -omega_max], f32), np.array([v_max, omega_max], f32), dtype=f32),
            # (x m, y m, theta rad) of the robot in its pose at the episode's start: the steps'
            # odometry composed (with the configured odometry noise).
            "odometry": spaces.Box(np.array([-since, -since, -np.pi], f32), np.array([since, since, np.pi], f32), dtype=f32),
            # (dx m, dy m, dtheta rad) over the last step, in the robot's frame before it.
            "step_odometry": spaces.Box(np.array([-step_xy, -step_xy, -step_theta], f32), np.array([step_xy, step_xy, step_theta], f32), dtype=f32),
        }
    )


OBSERVATIONS = ("raw", "latent")


def features(sim: Sim, observation: str, latents: str, encoders: Optional[str]) -> Optional[Latents]:
    """The encoders behind ``observation="latent"`` (None for "raw"): the far latent alone
    (``latents="far"``) or the far and near ones (``"far+near"``), from the run folder
    ``encoders`` or the shipped VAEs."""
    if observation not in OBSERVATIONS:
        raise ValueError(f"observation must be one of {OBSERVATIONS}, not {observation!r}")
    if latents not in ("far", "far+near"):
        raise ValueError(f"latents must be far or far+near, not {latents!r}")
    if observation == "raw":
        if encoders is not None or latents != "far":
            raise ValueError("latents and encoders choose the features of observation='latent'")
        return None
    return Latents(sim, latents == "far+near", None if encoders is None else str(encoders))


def latent_space(latents: Latents) -> spaces.Box:
    """One env's ``observation="latent"``: ``[mu_far | v/v_max, omega/omega_max measured |
    v/v_max, omega/omega_max commanded | mu_near]`` (the paper's flat agent's inputs, and the
    middle layer's near latent with ``latents="far+near"``); unbounded, as the VAE's means are."""
    return spaces.Box(-np.inf, np.inf, (latents.dim,), np.float32)


def _autoreset_mode(mode: Union[str, AutoresetMode]) -> AutoresetMode:
    """``AutoresetMode`` of "next_step", "same_step" (or Gymnasium's own spellings)."""
    if isinstance(mode, AutoresetMode):
        return mode
    names = {"next_step": AutoresetMode.NEXT_STEP, "same_step": AutoresetMode.SAME_STEP, "disabled": AutoresetMode.DISABLED}
    by_value = {m.value: m for m in AutoresetMode}
    if mode in names:
        return names[mode]
    if mode in by_value:
        return by_value[mode]
    raise ValueError(f"autoreset_mode must be next_step or same_step, not {mode!r}")


def as_actions(actions, num_envs: int, name: str = "actions") -> np.ndarray:
    """``actions`` as the simulator takes them, ``[num_envs, 2]`` float32, or a ValueError that
    names ``name``: numbers only, in that shape. NaN and infinities are refused by the
    simulator; finite values outside ``[-1, 1]`` are clipped to it (the action space's bounds,
    as Gymnasium's ``ClipAction`` would)."""
    try:
        a = np.asarray(actions, dtype=np.float32)
    except (TypeError, ValueError) as e:
        raise ValueError(f"{name} must be numbers, [{num_envs}, 2]: {e}") from None
    if a.size != num_envs * 2 or (a.ndim == 2 and a.shape != (num_envs, 2)) or a.ndim > 2:
        raise ValueError(f"{name} must be [{num_envs}, 2] (or {num_envs * 2} values), got shape {a.shape}")
    return np.ascontiguousarray(a.reshape(num_envs, 2))


def episode_info(final_info: dict, k: int) -> dict:
    """How the ``k``-th episode that ended in a step went, as one env's info."""
    return {key: value[k].item() for key, value in final_info.items()}


class VectorEnv(gymnasium.vector.VectorEnv):
    """``num_envs`` worlds of ``world`` ("rooms", "mazes" or "lab") from ``config`` (a TOML
    path, a dict of its sections, or None for the embedded defaults), sensed by ``backend``
    ("cpu", "gpu" or "auto": a hardware GPU if there is one).

    Actions are ``[num_envs, 2]`` in ``[-1, 1]``, mapped to ``(v, omega)`` between the robot's
    limits as the agents map theirs. The reward, ``terminated`` (target reached, or a
    collision) and ``truncated`` (the step limit) are the simulator's. ``reset(seed=s)``
    gives env ``i`` the world of seed ``s + i``, as the CLI does.

    ``autoreset_mode`` is "next_step" (Gymnasium's default: the step after an episode's end
    returns the new episode's first observation, reward 0, and ignores that env's action) or
    "same_step" (the new episode starts in the same step; the final observations and infos
    are in ``infos["final_obs"]`` and ``infos["final_info"]``). Either way the infos of the
    step that ends an episode say how it went: ``success``, ``collision``, ``timeout``,
    ``steps``, ``return``, ``path_length`` and ``shortest_path`` (m, NaN when not computed).

    ``observation="latent"`` gives, instead of the dict, one float32 array per env: the paper's
    features (``latent_space``), encoded in Rust by the frozen VAEs, the shipped ones or those
    of the run folder ``encoders``; ``latents="far+near"`` adds the near latent.

    ``step`` releases the GIL while the simulator runs. The observations ``ranges``, ``far``,
    ``near``, ``velocity`` and ``step_odometry`` are views of the simulator's own buffers, two
    of them used in turn: no copy, and valid until the step after next, so that an ``(obs,
    next_obs)`` pair holds across a step (as Gymnasium's ``copy=False``). Copy what you keep
    longer, or pass ``copy=True`` to receive copies.
    """

    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP, "render_modes": []}

    def __init__(
        self,
        num_envs: int,
        world: str = "mazes",
        config: Optional[Any] = None,
        seed: int = 0,
        backend: str = "auto",
        autoreset_mode: Union[str, AutoresetMode] = "next_step",
        copy: bool = False,
        observation: str = "raw",
        latents: str = "far",
        encoders: Optional[str] = None,
    ):
        mode = _autoreset_mode(autoreset_mode)
        if mode == AutoresetMode.DISABLED:
            raise ValueError("autoreset_mode must be next_step or same_step: the simulator always starts a new episode where one ends")
        text, origin = config_text(config)
        self._sim = Sim(num_envs, world, text, origin, backend)
        self.metadata = {**type(self).metadata, "autoreset_mode": mode}
        self.num_envs = num_envs
        self.world = self._sim.world
        self._latents = features(self._sim, observation, latents, encoders)
        self.observation = observation
        self.single_observation_space = observation_space(self._sim) if self._latents is None else latent_space(self._latents)
        self.single_action_space = spaces.Box(-1.0, 1.0, (2,), np.float32)
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        self.action_space = batch_space(self.single_action_space, num_envs)
        self.copy = copy
        self._next_seed = seed
        self._autoreset = np.zeros(num_envs, dtype=np.bool_)
        # Rows whose observation is an episode's first (for ``hrlnav.Policy.act``).
        self.episode_start = np.ones(num_envs, dtype=np.bool_)

    @property
    def backend(self) -> str:
        """The sensor backend in use ("cpu", or the GPU adapter)."""
        return self._sim.backend

    @property
    def config(self) -> str:
        """The whole config in use, as TOML."""
        return self._sim.config

    @property
    def max_episode_steps(self) -> int:
        return self._sim.max_steps

    def reset(self, *, seed: Optional[Union[int, Sequence[int]]] = None, options: Optional[dict] = None):
        """New episodes in every env: env ``i`` from ``seed + i``. Without a seed, the first
        reset uses the constructor's and each later one the next ``num_envs`` seeds."""
        if seed is not None and not isinstance(seed, (int, np.integer)):
            seeds = [int(s) for s in seed]
            if seeds != list(range(seeds[0], seeds[0] + self.num_envs)):
                raise ValueError("seeds must be consecutive, [s, s + 1, ..., s + num_envs - 1]: env i takes seed s + i")
            seed = seeds[0]
        super().reset(seed=None if seed is None else int(seed))
        first = self._next_seed if seed is None else int(seed)
        self._next_seed = first + self.num_envs
        obs = self._sim.reset(first)
        self._autoreset[:] = False
        self.episode_start[:] = True
        return self._copied(obs), {}

    def _copied(self, obs: dict):
        """What ``obs`` (the simulator's arrays) is handed out as: the features, or the dict
        (copied if asked)."""
        if self._latents is not None:
            return self._latents.observe(obs)
        return {k: v.copy() for k, v in obs.items()} if self.copy else obs

    def step(self, actions):
        actions = as_actions(actions, self.num_envs)
        mode = self.metadata["autoreset_mode"]
        holds = self._autoreset if mode == AutoresetMode.NEXT_STEP else None
        obs, reward, terminated, truncated, ended, final_obs, final_info = self._sim.step(actions, holds)
        infos: dict = {}
        if mode == AutoresetMode.NEXT_STEP:
            if len(ended):
                for key, value in obs.items():
                    value[ended] = final_obs[key]
                infos = self._batched(final_info, ended)
            self.episode_start = holds
            self._autoreset = np.logical_or(terminated, truncated)
        else:
            if len(ended):
                mask = np.zeros(self.num_envs, dtype=np.bool_)
                mask[ended] = True
                objects = np.full(self.num_envs, None, dtype=object)
                rows = self._latents.observe(final_obs) if self._latents is not None else None
                for k, i in enumerate(ended):
                    objects[i] = rows[k] if rows is not None else {key: value[k] for key, value in final_obs.items()}
                infos = {"final_obs": objects, "_final_obs": mask, "final_info": self._batched(final_info, ended), "_final_info": mask.copy()}
            self.episode_start = np.logical_or(terminated, truncated)
        return self._copied(obs), reward, terminated, truncated, infos

    def _batched(self, final_info: dict, ended: np.ndarray) -> dict:
        """The ended episodes' infos as Gymnasium batches them: ``info[key][i]`` with the
        mask ``info["_" + key]`` (what ``VectorEnv._add_info`` builds one env at a time)."""
        mask = np.zeros(self.num_envs, dtype=np.bool_)
        mask[ended] = True
        out: dict = {}
        for key, value in final_info.items():
            column = np.zeros(self.num_envs, dtype=value.dtype)
            column[ended] = value
            out[key], out["_" + key] = column, mask.copy()
        return out

    def close_extras(self, **kwargs):
        self._sim = None
