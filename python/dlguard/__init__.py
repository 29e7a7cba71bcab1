"""dlguard for Python: provably safe neural highway control.

Everything runs in Rust (the ``dlguard`` workspace); this package only passes values through.

* :class:`HighwayEnv` -- a ``gymnasium.Env``: highway-env 1.12.1's single-lane highway, bit for bit,
  thousands of times faster; highway-env's config dict (unknown or unsupported keys raise
  ``ValueError`` naming the key); ``reset(options={"observation": obs})`` seeds the scene from an
  observation as the ABZ'25 artifact does.
* :class:`dlguard.vector.HighwayVectorEnv` -- a ``gymnasium.vector.VectorEnv`` stepping all
  environments in Rust across threads (NEXT_STEP autoreset); :class:`dlguard.sb3.HighwayVecEnv`
  for Stable-Baselines3.
* :class:`ShieldWrapper` / :class:`MonitorWrapper` -- the JSC shield and the VeriPhy-style
  monitor, synthesised by ModelPlex from the dL model as ``dlguard evaluate`` does.
* :func:`verify` / :func:`prove` -- the exact NN verifier and the dL prover, answering with the
  JSON of ``dlguard verify --json`` / ``dlguard prove --json``.

Registered gymnasium ids: ``dlguard/Highway-v0`` (the paper's set-up: 4 IDM cars,
DiscreteAction [-5, 5], the ABZ reward), ``dlguard/HighwayBraking-v0`` (the artifact's braking
traffic) and ``dlguard/HighwayTraining-v0`` (the improved regime's training traffic: every
other car starts an emergency brake with probability 0.15 per control round).
"""

from __future__ import annotations

import json
import os
from typing import Any, Mapping, Optional, Sequence, Tuple, Union

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from . import _dlguard

__all__ = [
    "HighwayEnv",
    "ShieldWrapper",
    "MonitorWrapper",
    "verify",
    "merge",
    "prove",
    "QNetwork",
    "PRESETS",
    "__version__",
]

__version__: str = _dlguard.__version__

#: The environment presets (``preset=`` of :class:`HighwayEnv`).
PRESETS: tuple = tuple(_dlguard.presets_list())

_OBS_SPACE = spaces.Box(low=-1.0, high=1.0, shape=(5, 5), dtype=np.float32)


class HighwayEnv(gym.Env):
    """highway-env's single-lane highway, simulated in Rust.

    Args:
        config: a highway-env config dict, applied onto ``preset`` (e.g. ``{"vehicles_count":
            10, "simulation_frequency": 5}``). Every key is simulated, ignored because it only
            affects rendering, or refused with a ``ValueError`` naming it.
        render_mode: ``None`` or ``"rgb_array"`` (a simple top-down image).
        preset: the base configuration: ``"dlguard/Highway-v0"`` (default),
            ``"dlguard/HighwayBraking-v0"``, ``"dlguard/HighwayTraining-v0"``, or highway-env's
            ``"highway-v0"`` / ``"highway-fast-v0"`` on one lane.

    Observations are highway-env's 5x5 Kinematics observation (presence, x, y, vx, vy;
    normalised, relative to the ego) as float32; actions are ``Discrete(3)`` (brake, idle,
    accelerate) unless the config asks for another action type. ``info`` is highway-env's:
    ``speed``, ``crashed``, ``action`` and the reward components ``rewards``.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 1}

    def __init__(
        self,
        config: Optional[Mapping[str, Any]] = None,
        render_mode: Optional[str] = None,
        preset: str = "dlguard/Highway-v0",
    ) -> None:
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        self._core = _dlguard.Env(preset, config)
        self.preset = preset
        self.config = dict(config or {})
        self.render_mode = render_mode
        self.observation_space = _OBS_SPACE
        self.action_space = spaces.Discrete(self._core.n_actions)
        self._frequency = json.loads(self._core.config_json())["policy_frequency"]
        self.metadata = dict(self.metadata, render_fps=self._frequency)

    @property
    def sim_config(self) -> dict:
        """The simulator configuration this environment runs (as ``dlguard sim trace`` reports it)."""
        return json.loads(self._core.config_json())

    def reset(
        self, *, seed: Optional[int] = None, options: Optional[Mapping[str, Any]] = None
    ):
        """Resets the scene: ``reset(seed=s)`` draws highway-env's scene for seed ``s``; without a
        seed the scene generator's stream continues. ``options={"observation": obs}`` places the
        ego and the observed cars from a 25-value normalised observation (the artifact's
        observation seeding; the seed then drives only the IDM exponents)."""
        observation = None
        if options:
            unknown = set(options) - {"observation"}
            if unknown:
                raise ValueError(
                    f"unsupported reset option(s) {sorted(unknown)} (supported: 'observation')"
                )
            observation = options.get("observation")
        obs = self._core.reset(seed, observation)
        super().reset(seed=None if seed is None else int(seed))
        x, v, crashed = self._core.cars()[0]
        return obs, {"speed": v, "crashed": crashed}

    def step(self, action):
        """One policy step: ``(obs, reward, terminated, truncated, info)``."""
        return self._core.step(action)

    def cars(self) -> list:
        """The cars as ``(x, v, crashed)``, the ego first, then the others in spawn order."""
        return self._core.cars()

    @property
    def time(self) -> float:
        """Seconds since the reset (policy steps / policy frequency)."""
        return self._core.time

    def render(self):
        """A top-down RGB image of the road around the ego (``render_mode="rgb_array"``)."""
        if self.render_mode != "rgb_array":
            return None
        return _render(self._core.cars())

    def close(self) -> None:
        pass


def _render(cars, width: int = 600, height: int = 60, px_per_m: float = 3.0) -> np.ndarray:
    img = np.full((height, width, 3), 90, dtype=np.uint8)
    img[:4] = img[-4:] = 230  # road edges
    ego_x = cars[0][0]
    left = ego_x - 40.0
    mid = height // 2
    for k, (x, _v, crashed) in enumerate(cars):
        a = int(round((x - 2.5 - left) * px_per_m))
        b = int(round((x + 2.5 - left) * px_per_m))
        if b < 0 or a >= width:
            continue
        colour = (200, 40, 40) if crashed else ((60, 200, 80) if k == 0 else (60, 110, 220))
        img[mid - 4 : mid + 4, max(a, 0) : min(b, width)] = colour
    return img


class _GuardWrapper(gym.ActionWrapper):
    _kind = ""

    def __init__(
        self,
        env: gym.Env,
        model: Union[str, os.PathLike] = "bundled",
        bmin: float = 5.0,
        invariant_speeds: Sequence[float] = (-0.5, 40.5),
        euler_margin: bool = False,
    ) -> None:
        super().__init__(env)
        if not (isinstance(env.action_space, spaces.Discrete) and env.action_space.n == 3):
            raise ValueError(
                "the shield and the monitor guard the 3-action controller (brake, idle, accelerate)"
            )
        sim_freq = None
        if euler_margin:
            sim_freq = int(env.unwrapped.sim_config["simulation_frequency"])
        lo, hi = invariant_speeds
        self._guard = _dlguard.Guard(
            self._kind, os.fspath(model), float(bmin), (float(lo), float(hi)), sim_freq
        )
        self._obs = None
        self._intervened = False
        #: Interventions since the last reset.
        self.interventions = 0

    def reset(self, **kwargs):
        obs, info = self.env.reset(**kwargs)
        self._obs = obs
        self.interventions = 0
        info["interventions"] = 0
        return obs, info

    def action(self, action):
        """The action that reaches the car for the policy's ``action`` at the last observation."""
        if self._obs is None:
            raise gym.error.ResetNeeded("call reset before step")
        a, self._intervened = self._guard.decide(action, self._obs)
        return a

    def step(self, action):
        executed = self.action(action)
        self.interventions += int(self._intervened)
        obs, reward, terminated, truncated, info = self.env.step(executed)
        self._obs = obs
        info["policy_action"] = action
        info["intervened"] = self._intervened
        info["interventions"] = self.interventions
        return obs, reward, terminated, truncated, info

    def allowed_actions(self, obs=None) -> Optional[tuple]:
        """Which of brake, idle, accelerate the monitor allows at ``obs`` (default: the last
        observation); ``None`` when no car is ahead (the monitor then reads nothing)."""
        return self._guard.allowed(self._obs if obs is None else obs)

    def inside_invariant(self, obs=None) -> bool:
        """Whether ``obs`` (default: the last observation) is definitely inside the invariant."""
        return self._guard.inside_invariant(self._obs if obs is None else obs)


class ShieldWrapper(_GuardWrapper):
    """The JSC shield: inside the dL invariant, the policy's action if the ModelPlex monitor
    allows it, else brake; outside it, the policy's action (with ``euler_margin=True``, the
    monitor decides there too, as ``dlguard evaluate --euler-margin``). ``info["intervened"]``
    says whether this step's action was changed, ``info["interventions"]`` counts them since
    the reset. The monitor is synthesised from ``model`` (default: the bundled
    ``models/highway/abz25.kyx``) with the paper's constants and ``bmin``."""

    _kind = "shield"


class MonitorWrapper(_GuardWrapper):
    """The VeriPhy-style monitor: the policy's action if the ModelPlex monitor allows it,
    otherwise the verified fallback, brake. Interventions are counted in ``info`` as for
    :class:`ShieldWrapper`."""

    _kind = "monitor"


class QNetwork:
    """An ONNX Q-network over the 5x5 observation (25 inputs; Q-values of brake, idle,
    accelerate), evaluated in Rust as ``dlguard evaluate --net`` runs it: ``q_values(obs)`` and
    the greedy ``act(obs)`` (ties to the lowest speed)."""

    def __init__(self, path: Union[str, os.PathLike]) -> None:
        self._net = _dlguard.Network(os.fspath(path))

    def q_values(self, obs) -> tuple:
        return self._net.q_values(obs)

    def act(self, obs) -> int:
        return self._net.act(obs)


_REGION_ARRAYS = ("A", "b", "M", "c", "witness_input", "witness_output", "engine_point")


def _settings_text(setting) -> Optional[str]:
    if setting is None or isinstance(setting, str):
        return setting
    parts = []
    for k, v in dict(setting).items():
        v = str(v).lower() if isinstance(v, bool) else str(v)
        parts.append(f"{k}={v}")
    return ",".join(parts)


def verify(
    net: Union[str, os.PathLike],
    vnnlib: Union[str, os.PathLike, None] = None,
    spec: Union[str, os.PathLike, None] = None,
    fixed: Union[str, os.PathLike, None] = None,
    mapping: Union[str, os.PathLike, None] = None,
    all_regions: bool = False,
    timeout: float = 3600.0,
    threads: int = 0,
    scores: bool = False,
    setting: Union[str, Mapping[str, Any], None] = None,
    smt_timeout: float = 10.0,
    max_gap: float = 0.02,
    no_smt: bool = False,
    shard: Optional[str] = None,
) -> dict:
    """Verifies the ONNX network ``net`` against a VNN-LIB property (``vnnlib=``) or an NCubeV
    polynomial property (``spec=``, ``fixed=``, ``mapping=``), exactly as ``dlguard verify``.

    Returns the object ``dlguard verify --json`` prints for the same arguments, plus
    ``exit_code`` (the command's exit status: 0 holds, 1 counterexample, 3 undecided) and
    ``region_list``: the regions (what ``--regions`` writes), their numeric fields (``A``, ``b``,
    ``M``, ``c``, witnesses) as numpy arrays. The GIL is released while the verifier runs;
    ``timeout`` bounds it. ``shard="K/N"`` (polynomial properties) verifies part ``K`` of ``N``
    as ``dlguard verify --shard K/N`` (the JSON then has its ``shard`` object); :func:`merge`
    combines the parts, and :func:`dlguard.ray.verify` runs them on a Ray cluster.
    """
    p = lambda x: None if x is None else os.fspath(x)  # noqa: E731
    text, regions, code = _dlguard.verify(
        os.fspath(net),
        p(vnnlib),
        p(spec),
        p(fixed),
        p(mapping),
        bool(all_regions),
        float(timeout),
        int(threads),
        bool(scores),
        _settings_text(setting),
        float(smt_timeout),
        float(max_gap),
        bool(no_smt),
        shard,
    )
    return _answer(text, regions, code)


def _answer(text: str, regions: str, code: int) -> dict:
    out = json.loads(text)
    out["exit_code"] = code
    region_list = json.loads(regions)
    for r in region_list:
        for k in _REGION_ARRAYS:
            if isinstance(r.get(k), list):
                r[k] = np.asarray(r[k], dtype=np.float64)
    out["region_list"] = region_list
    return out


def merge(parts: Sequence[Tuple[str, str]]) -> dict:
    """Merges the parts of a sharded run as ``dlguard merge`` does: ``parts`` are the raw
    answers ``(json_text, regions_json_text)`` of ``_dlguard.verify(..., shard="K/N")``, in any
    order. Returns the whole run's object (``exit_code``, ``region_list`` in canonical order:
    by cube, then activation pattern). A part missing or given twice, or parts of different
    runs, raise ``ValueError`` naming the part; a part cut by its limit makes the verdict
    ``unknown``, never ``safe``.
    """
    text, regions, code = _dlguard.merge([(str(j), str(r)) for j, r in parts])
    return _answer(text, regions, code)


def prove(
    path: Union[str, os.PathLike] = "bundled",
    entry: Union[str, Sequence[str], None] = None,
    timeout: float = 30.0,
) -> dict:
    """Proves the entries of a KeYmaera X archive (``"bundled"``: the bundled
    ``models/highway/abz25.kyx``) with dlguard's kernel and Z3, as ``dlguard prove``.

    Returns the object ``dlguard prove --json`` prints (``{"entries": [...]}``) plus
    ``exit_code`` (0 all proved, 1 one not proved, 3 undecided or an internal error).
    """
    entries = [] if entry is None else ([entry] if isinstance(entry, str) else list(entry))
    text, code = _dlguard.prove(os.fspath(path), entries, float(timeout))
    out = json.loads(text)
    out["exit_code"] = code
    return out


def _register() -> None:
    for env_id in ("dlguard/Highway-v0", "dlguard/HighwayBraking-v0", "dlguard/HighwayTraining-v0"):
        if env_id not in gym.registry:
            gym.register(
                id=env_id,
                entry_point="dlguard:HighwayEnv",
                kwargs={"preset": env_id},
            )


_register()
