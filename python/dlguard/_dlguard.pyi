"""Type stubs of the Rust extension module (crates/python/src/py.rs)."""

from typing import Any, Mapping, Optional, Sequence, Tuple

import numpy as np
import numpy.typing as npt

__version__: str

def presets_list() -> list[str]: ...
def verify(
    net: str,
    vnnlib: Optional[str] = ...,
    spec: Optional[str] = ...,
    fixed: Optional[str] = ...,
    mapping: Optional[str] = ...,
    all_regions: bool = ...,
    timeout: float = ...,
    threads: int = ...,
    scores: bool = ...,
    setting: Optional[str] = ...,
    smt_timeout: float = ...,
    max_gap: float = ...,
    no_smt: bool = ...,
    shard: Optional[str] = ...,
) -> Tuple[str, str, int]: ...
def merge(parts: Sequence[Tuple[str, str]]) -> Tuple[str, str, int]: ...
def prove(path: Optional[str] = ..., entries: Sequence[str] = ..., timeout: float = ...) -> Tuple[str, int]: ...

class Env:
    n_actions: int
    time: float
    def __init__(self, preset: str = ..., config: Optional[Mapping[str, Any]] = ...) -> None: ...
    def config_json(self) -> str: ...
    def reset(self, seed: Optional[int] = ..., observation: Any = ...) -> npt.NDArray[np.float32]: ...
    def step(self, action: Any) -> Tuple[npt.NDArray[np.float32], float, bool, bool, dict]: ...
    def cars(self) -> list[Tuple[float, float, bool]]: ...

class VectorEnv:
    num_envs: int
    threads: int
    n_actions: int
    def __init__(
        self,
        num_envs: int,
        preset: str = ...,
        config: Optional[Mapping[str, Any]] = ...,
        threads: int = ...,
        same_step: bool = ...,
    ) -> None: ...
    def buffers(self) -> Tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]: ...
    def reset_all(self, seeds: Optional[Sequence[int]] = ...) -> None: ...
    def step(self, actions: npt.NDArray[np.int64]) -> None: ...

class Guard:
    def __init__(
        self,
        kind: str,
        model: str = ...,
        bmin: float = ...,
        invariant_speeds: Tuple[float, float] = ...,
        euler_margin: Optional[int] = ...,
    ) -> None: ...
    def decide(self, action: Any, obs: Any, q: Optional[Tuple[float, float, float]] = ...) -> Tuple[int, bool]: ...
    def allowed(self, obs: Any) -> Optional[Tuple[bool, bool, bool]]: ...
    def inside_invariant(self, obs: Any) -> bool: ...

class Network:
    def __init__(self, path: str) -> None: ...
    def q_values(self, obs: Any) -> Tuple[float, float, float]: ...
    def act(self, obs: Any) -> int: ...
