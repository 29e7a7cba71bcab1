"""``HighwayVecEnv``: the Rust vector environment as a Stable-Baselines3 ``VecEnv``.

SB3 does not take gymnasium's ``VectorEnv``; this is the same Rust stepping with SB3's
conventions: done = terminated or truncated, the environment is reset in the step that ends
its episode, and ``infos[i]["terminal_observation"]`` holds the episode's last observation
(``"TimeLimit.truncated"`` says whether it was cut by the time limit). stable-baselines3 is
imported when this module is, so ``import dlguard`` works without it.
"""

from __future__ import annotations

from typing import Any, List, Mapping, Optional, Sequence

import numpy as np
from gymnasium import spaces

try:
    from stable_baselines3.common.vec_env import VecEnv
except ImportError as e:  # pragma: no cover
    raise ImportError(
        "dlguard.sb3 needs stable-baselines3: pip install stable-baselines3"
    ) from e

from . import _OBS_SPACE, _dlguard
from .vector import _actions

__all__ = ["HighwayVecEnv"]


class HighwayVecEnv(VecEnv):
    """``num_envs`` highway environments for SB3 (``config``, ``preset`` and ``threads`` as for
    :class:`dlguard.vector.HighwayVectorEnv`)."""

    def __init__(
        self,
        num_envs: int = 1,
        config: Optional[Mapping[str, Any]] = None,
        *,
        preset: str = "dlguard/Highway-v0",
        threads: int = 0,
    ) -> None:
        self._core = _dlguard.VectorEnv(int(num_envs), preset, config, int(threads), True)
        super().__init__(int(num_envs), _OBS_SPACE, spaces.Discrete(self._core.n_actions))
        (
            self._obs,
            self._reward,
            self._terminated,
            self._truncated,
            self._speed,
            self._crashed,
            self._reset,
            self._final,
        ) = self._core.buffers()
        self._actions: Optional[np.ndarray] = None
        self._seeds_next: Optional[List[int]] = None

    def seed(self, seed: Optional[int] = None) -> Sequence[Optional[int]]:
        """Seeds the next ``reset``: environment ``i`` gets ``seed + i``."""
        if seed is None:
            self._seeds_next = None
            return [None] * self.num_envs
        self._seeds_next = [int(seed) + i for i in range(self.num_envs)]
        return list(self._seeds_next)

    def reset(self):
        seeds = self._seeds_next
        if seeds is None and getattr(self, "_seeds", None):
            # SB3 >= 2.2 stores VecEnv.seed() in self._seeds.
            seeds = [None if s is None else int(s) for s in self._seeds]
            seeds = None if any(s is None for s in seeds) else seeds
        self._core.reset_all(seeds)
        self._seeds_next = None
        if hasattr(self, "_reset_seeds"):
            self._reset_seeds()
        return self._obs.copy()

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = _actions(actions, self.num_envs, self.action_space.n)

    def step_wait(self):
        self._core.step(self._actions)
        done = self._terminated | self._truncated
        speed, crashed = self._speed.tolist(), self._crashed.tolist()
        infos = [{"speed": s, "crashed": c} for s, c in zip(speed, crashed)]
        for i in np.flatnonzero(done):
            infos[i]["terminal_observation"] = self._final[i].copy()
            infos[i]["TimeLimit.truncated"] = bool(self._truncated[i] and not self._terminated[i])
        return self._obs.copy(), self._reward.astype(np.float32), done, infos

    def close(self) -> None:
        pass

    def get_attr(self, attr_name: str, indices=None) -> List[Any]:
        idx = self._get_indices(indices)
        if attr_name == "render_mode":
            return [None for _ in idx]
        return [getattr(self, attr_name) for _ in idx]

    def set_attr(self, attr_name: str, value: Any, indices=None) -> None:
        setattr(self, attr_name, value)

    def env_method(self, method_name: str, *method_args, indices=None, **method_kwargs) -> List[Any]:
        raise NotImplementedError("the environments live in Rust and have no Python methods")

    def env_is_wrapped(self, wrapper_class, indices=None) -> List[bool]:
        return [False for _ in self._get_indices(indices)]
