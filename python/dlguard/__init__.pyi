from os import PathLike
from typing import Any, Mapping, Optional, Sequence, Tuple, Union

import gymnasium as gym
import numpy as np
import numpy.typing as npt

__version__: str
PRESETS: tuple

_Path = Union[str, PathLike]

class HighwayEnv(gym.Env[npt.NDArray[np.float32], int]):
    preset: str
    config: dict
    render_mode: Optional[str]
    def __init__(
        self,
        config: Optional[Mapping[str, Any]] = ...,
        render_mode: Optional[str] = ...,
        preset: str = ...,
    ) -> None: ...
    @property
    def sim_config(self) -> dict: ...
    @property
    def time(self) -> float: ...
    def reset(
        self, *, seed: Optional[int] = ..., options: Optional[Mapping[str, Any]] = ...
    ) -> Tuple[npt.NDArray[np.float32], dict]: ...
    def step(self, action: Any) -> Tuple[npt.NDArray[np.float32], float, bool, bool, dict]: ...
    def cars(self) -> list[Tuple[float, float, bool]]: ...
    def render(self) -> Optional[npt.NDArray[np.uint8]]: ...

class _GuardWrapper(gym.ActionWrapper):
    interventions: int
    def __init__(
        self,
        env: gym.Env,
        model: _Path = ...,
        bmin: float = ...,
        invariant_speeds: Sequence[float] = ...,
        euler_margin: bool = ...,
    ) -> None: ...
    def action(self, action: Any) -> int: ...
    def allowed_actions(self, obs: Any = ...) -> Optional[Tuple[bool, bool, bool]]: ...
    def inside_invariant(self, obs: Any = ...) -> bool: ...

class ShieldWrapper(_GuardWrapper): ...
class MonitorWrapper(_GuardWrapper): ...

def verify(
    net: _Path,
    vnnlib: Optional[_Path] = ...,
    spec: Optional[_Path] = ...,
    fixed: Optional[_Path] = ...,
    mapping: Optional[_Path] = ...,
    all_regions: bool = ...,
    timeout: float = ...,
    threads: int = ...,
    scores: bool = ...,
    setting: Union[str, Mapping[str, Any], None] = ...,
    smt_timeout: float = ...,
    max_gap: float = ...,
    no_smt: bool = ...,
    shard: Optional[str] = ...,
) -> dict: ...
def merge(parts: Sequence[Tuple[str, str]]) -> dict: ...
def prove(path: _Path = ..., entry: Union[str, Sequence[str], None] = ..., timeout: float = ...) -> dict: ...

class QNetwork:
    def __init__(self, path: _Path) -> None: ...
    def q_values(self, obs: Any) -> Tuple[float, float, float]: ...
    def act(self, obs: Any) -> int: ...
