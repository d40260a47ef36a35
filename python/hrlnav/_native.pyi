"""Type stubs of the native module (python/src/lib.rs)."""

from typing import Optional, Tuple

import numpy as np
import numpy.typing as npt

class Sim:
    """``num_envs`` envs of the simulator, autoresetting in the same step."""

    config: str
    world: str
    num_envs: int
    beams: int
    far_size: int
    near_size: int
    range_max: float
    limits: Tuple[float, float, float]
    odometry_bounds: Tuple[float, float, float]
    max_steps: int
    backend: str
    def __init__(self, num_envs: int, world: Optional[str] = None, config: Optional[str] = None, origin: str = "<config>", backend: str = "auto") -> None: ...
    def reset(self, seed: int) -> dict[str, np.ndarray]: ...
    def step(
        self, actions: npt.NDArray[np.float32], holds: Optional[npt.NDArray[np.bool_]] = None
    ) -> Tuple[dict[str, np.ndarray], np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, np.ndarray], dict[str, np.ndarray]]: ...

class Policy:
    """A trained agent of a run folder, acting as ``hrlnav eval`` does."""

    config: str
    agent: str
    @staticmethod
    def load(run: str) -> "Policy": ...
    def act(self, obs: dict[str, np.ndarray], episode_start: Optional[npt.NDArray[np.bool_]] = None) -> np.ndarray: ...
