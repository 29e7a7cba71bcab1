"""``HighwayVectorEnv``: N highway environments stepped in Rust across threads.

Each ``step`` is one call into Rust, which steps every environment on a thread pool and writes
the rows into preallocated numpy buffers: no Python runs per environment. Autoreset is
gymnasium's NEXT_STEP: the step after an episode ends resets that environment (its action is
ignored; reward 0, not terminated, not truncated; ``infos["_autoreset"]`` marks it).
Trajectories depend only on the seeds, never on the thread count.
"""

from __future__ import annotations

from typing import Any, Mapping, Optional, Sequence, Union

import numpy as np
from gymnasium import spaces
from gymnasium.vector import VectorEnv
from gymnasium.vector.utils import batch_space

from . import _OBS_SPACE, _dlguard

try:  # gymnasium >= 1.1
    from gymnasium.vector import AutoresetMode

    _NEXT_STEP: Any = AutoresetMode.NEXT_STEP
except ImportError:  # pragma: no cover
    _NEXT_STEP = "NextStep"

__all__ = ["HighwayVectorEnv"]


def _actions(actions, num_envs: int, n: int) -> np.ndarray:
    if (
        type(actions) is np.ndarray
        and actions.dtype == np.int64
        and actions.shape == (num_envs,)
        and actions.flags.c_contiguous
    ):
        return actions  # the common case, checked in Rust (range) without a copy
    a = np.asarray(actions)
    if a.dtype.kind not in "iu":
        raise TypeError(
            f"actions must be integer indices of Discrete({n}), got an array of dtype {a.dtype}"
        )
    if a.shape != (num_envs,):
        raise ValueError(f"expected {num_envs} actions (one per environment), got shape {a.shape}")
    if a.dtype != np.int64 or not a.flags.c_contiguous:
        a = np.ascontiguousarray(a, dtype=np.int64)
    return a


def _seeds(seed, num_envs: int) -> Optional[list]:
    if seed is None:
        return None
    if isinstance(seed, (int, np.integer)):
        if seed < 0:
            raise ValueError(f"seed must be a non-negative integer, got {seed}")
        return [int(seed) + i for i in range(num_envs)]
    seeds = [int(s) for s in seed]
    if len(seeds) != num_envs:
        raise ValueError(f"expected {num_envs} seeds (one per environment), got {len(seeds)}")
    if any(s < 0 for s in seeds):
        raise ValueError("seeds must be non-negative integers")
    return seeds


class HighwayVectorEnv(VectorEnv):
    """``num_envs`` copies of :class:`dlguard.HighwayEnv` (same ``config`` and ``preset``).

    Args:
        num_envs: the number of environments.
        config: a highway-env config dict, as for :class:`dlguard.HighwayEnv`.
        preset: the base configuration, as for :class:`dlguard.HighwayEnv`.
        threads: worker threads (0: one per core, at most ``num_envs``). The calling thread is
            one of them; the others keep spinning for 200 µs after each ``step`` (so that the
            next call finds them awake) and then sleep until it comes.
        copy: return copies of the buffers (default) instead of the buffers themselves (the
            observations, rewards, flags and ``infos`` arrays), which the next ``step``
            overwrites.

    ``reset(seed=s)`` seeds environment ``i`` with ``s + i`` (or ``seed=[s0, s1, ...]``).
    ``infos`` holds ``speed`` and ``crashed`` arrays (with gymnasium's ``_speed``/``_crashed``
    masks) and ``_autoreset``.
    """

    metadata = {"autoreset_mode": _NEXT_STEP, "render_modes": []}

    def __init__(
        self,
        num_envs: int,
        config: Optional[Mapping[str, Any]] = None,
        *,
        preset: str = "dlguard/Highway-v0",
        threads: int = 0,
        copy: bool = True,
    ) -> None:
        self._core = _dlguard.VectorEnv(int(num_envs), preset, config, int(threads), False)
        self.num_envs = int(num_envs)
        self.copy = copy
        self.single_observation_space = _OBS_SPACE
        self.single_action_space = spaces.Discrete(self._core.n_actions)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        (
            self._obs,
            self._reward,
            self._terminated,
            self._truncated,
            self._speed,
            self._crashed,
            self._reset,
            _final,
        ) = self._core.buffers()
        self._mask = np.ones(self.num_envs, dtype=bool)
        self.render_mode = None

    @property
    def threads(self) -> int:
        """The worker threads stepping the environments."""
        return self._core.threads

    def reset(
        self,
        *,
        seed: Union[int, Sequence[int], None] = None,
        options: Optional[Mapping[str, Any]] = None,
    ):
        if options:
            raise ValueError(f"unsupported reset option(s) {sorted(options)}")
        seeds = _seeds(seed, self.num_envs)
        if seed is not None:
            super().reset(seed=seeds[0] if seeds else None)
        self._core.reset_all(seeds)
        obs = self._obs.copy() if self.copy else self._obs
        return obs, {}

    def step(self, actions):
        a = _actions(actions, self.num_envs, self.single_action_space.n)
        self._core.step(a)
        c = self.copy
        infos = {
            "speed": self._speed.copy() if c else self._speed,
            "_speed": self._mask,
            "crashed": self._crashed.copy() if c else self._crashed,
            "_crashed": self._mask,
            "_autoreset": self._reset.copy() if c else self._reset,
        }
        return (
            self._obs.copy() if c else self._obs,
            self._reward.copy() if c else self._reward,
            self._terminated.copy() if c else self._terminated,
            self._truncated.copy() if c else self._truncated,
            infos,
        )

    def close_extras(self, **kwargs) -> None:
        pass
