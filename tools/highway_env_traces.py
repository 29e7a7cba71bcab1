#!/usr/bin/env python3
"""Golden traces from the REAL highway-env for the Rust port (crate `highway`).

Run it in a throwaway virtualenv:

    python3 -m venv /tmp/hwenv && /tmp/hwenv/bin/pip install highway-env==1.12.1
    /tmp/hwenv/bin/python tools/highway_env_traces.py --outdir crates/highway/tests/data

It writes one CSV per case (the columns of `dlguard sim trace --format csv`, floats as
Python repr so they round-trip exactly) and `golden_manifest.json`, which lists every
case's configuration, seed, actions and the edge cases it was picked to cover. Some cases
are found by search (e.g. a crash whose impact is predicted on the last sub-step of a
policy step); the manifest records what was found so the Rust tests can check both the
numbers and that the edge case really occurs.

numpy dispatches np.exp / np.power to AVX-512 SVML kernels where the CPU has them; those
differ from the C library in the last bit. The port follows the C library, so by default
this script disables the AVX-512 dispatch (NPY_DISABLE_CPU_FEATURES, read when numpy is
imported). Pass --native-simd to keep numpy's dispatch as it is.
"""
from __future__ import annotations

import os
import sys

if "--native-simd" not in sys.argv:
    os.environ.setdefault("NPY_DISABLE_CPU_FEATURES", "X86_V4 AVX512_ICL AVX512_SPR")

import argparse  # noqa: E402
import json  # noqa: E402
import random  # noqa: E402

import gymnasium as gym  # noqa: E402
import numpy as np  # noqa: E402

import highway_env  # noqa: E402,F401  (registers the envs)
import highway_env.envs.common.abstract as abstract_env  # noqa: E402
from highway_env.envs.common.action import DiscreteAction  # noqa: E402
from highway_env.vehicle.kinematics import Vehicle  # noqa: E402


class BrakingVehicle(Vehicle):
    """The other cars of the ABZ'25 artifact's braking-traffic environment, written here from
    the facts recorded in issue 16 (the artifact's own file is not available): every step from
    reset on they apply -5 m/s^2 and ignore IDM; `randomize_behavior` is a no-op (so scene
    generation draws no IDM exponent for them); the class's MIN_SPEED is 0, which the Table 1
    script sets to 1.0."""

    MIN_SPEED = 0.0
    BRAKE = -5.0

    def randomize_behavior(self):
        pass

    def act(self, action=None):
        super().act({"steering": 0.0, "acceleration": self.BRAKE})


class AsymmetricDiscreteAction(DiscreteAction):
    """The artifact's weak-ego-brake action: 0, 1, 2 are acceleration_range[0], 0 and
    acceleration_range[1] (brake, idle, accelerate), not DiscreteAction's evenly spaced values."""

    def act(self, action):
        lo, hi = self.acceleration_range
        self.last_action = action
        self.controlled_vehicle.act({"acceleration": [lo, 0.0, hi][int(action)], "steering": 0.0})


_action_factory = abstract_env.action_factory


def _factory(env, config):
    if config["type"] == "AsymmetricDiscreteAction":
        kwargs = {k: v for k, v in config.items() if k != "type"}
        return AsymmetricDiscreteAction(env, **kwargs)
    return _action_factory(env, config)


abstract_env.action_factory = _factory

ABZ_REWARD = {"collision_reward": -1, "right_lane_reward": 0.0, "high_speed_reward": 1.0,
              "reward_speed_range": [0, 40], "normalize_reward": True}
DEFAULT_REWARD = {"collision_reward": -1, "right_lane_reward": 0.1, "high_speed_reward": 0.4,
                  "reward_speed_range": [20, 30], "normalize_reward": True}


def discrete(lo=-5.0, hi=5.0):
    return {"type": "DiscreteAction", "longitudinal": True, "lateral": False,
            "acceleration_range": (lo, hi), "actions_per_axis": 3}


def meta(target_speeds=None, lateral=True):
    a = {"type": "DiscreteMetaAction", "longitudinal": True, "lateral": lateral}
    if target_speeds is not None:
        a["target_speeds"] = target_speeds
    return a


def case(name, env_id, seed, actions, covers, action, reward=ABZ_REWARD, **cfg):
    """A case: highway-env config keys in `cfg` (lanes_count is always 1)."""
    config = {"lanes_count": 1, "action": action, **reward, **cfg}
    return {"name": name, "env_id": env_id, "seed": seed, "actions": list(actions),
            "covers": covers, "config": config}


def make(c):
    """The env of a case. Keys starting with `_` are class attributes, not config keys:
    `_vehicle_min_speed` is `Vehicle.MIN_SPEED` (every car's, highway-env: -40) and
    `_braking_min_speed` is `BrakingVehicle.MIN_SPEED`."""
    config = {k: v for k, v in c["config"].items() if not k.startswith("_")}
    Vehicle.MIN_SPEED = c["config"].get("_vehicle_min_speed", -40.0)
    BrakingVehicle.MIN_SPEED = c["config"].get("_braking_min_speed", 0.0)
    return gym.make(c["env_id"], config=config, render_mode=None)


def row(u, step, action, reward, terminated, truncated, obs):
    ego = u.vehicle
    others = [v for v in u.road.vehicles if v is not ego]
    r = {"step": step, "time_s": float(u.time), "action": "" if action is None else int(action),
         "ego_x": float(ego.position[0]), "ego_v": float(ego.speed),
         "ego_crashed": int(ego.crashed),
         "reward": "" if reward is None else float(reward),
         "terminated": "" if terminated is None else int(terminated),
         "truncated": "" if truncated is None else int(truncated)}
    for i in range(4):
        v = others[i] if i < len(others) else None
        r[f"v{i+1}_x"] = float("nan") if v is None else float(v.position[0])
        r[f"v{i+1}_v"] = float("nan") if v is None else float(v.speed)
    flat = np.asarray(obs, dtype=np.float64).reshape(-1)
    for k in range(25):
        r[f"obs_{k}"] = float(flat[k])
    return r


def run(c):
    """Replays a case; also returns per-step facts used to document the edge cases."""
    env = make(c)
    obs, _ = env.reset(seed=c["seed"])
    u = env.unwrapped
    rows = [row(u, 0, None, None, None, None, obs)]
    facts = []
    for k, a in enumerate(c["actions"], start=1):
        obs, r, term, trunc, _ = env.step(a)
        rows.append(row(u, k, a, r, term, trunc, obs))
        ego = u.vehicle
        dxs = [float(v.position[0] - ego.position[0]) for v in u.road.vehicles if v is not ego]
        dys = [float(v.position[1]) for v in u.road.vehicles]
        facts.append({"step": k,
                      "others_crashed": not ego.crashed and any(v.crashed for v in u.road.vehicles if v is not ego),
                      "pending_impact": ego.impact is not None and not ego.crashed,
                      "y_displaced": any(y != 0.0 for y in dys),
                      "hidden_behind": any(d <= -10.0 for d in dxs),
                      "visible_behind": any(-10.0 < d < 0.0 for d in dxs),
                      "beyond_200": any(d >= 200.0 for d in dxs),
                      "near_200": any(150.0 <= d < 200.0 for d in dxs)})
    env.close()
    return rows, facts


def search(make_case, n, predicate):
    """First case among make_case(0..n) whose facts satisfy predicate."""
    for i in range(n):
        c = make_case(i)
        rows, facts = run(c)
        if predicate(facts):
            return c, rows, facts
    raise SystemExit(f"search failed for {make_case(0)['name']}")


def rand_actions(seed, n, weights):
    rr = random.Random(seed)
    return rr.choices(range(len(weights)), weights=weights, k=n)


def cases():
    out = []
    probe = dict(vehicles_count=4, duration=40, ego_spacing=2, vehicles_density=1,
                 simulation_frequency=15, policy_frequency=1)
    for s in range(6):
        out.append(case(f"probe15_seed{s}", "highway-v0", s, rand_actions(s, 40, [3, 3, 4]),
                        ["random actions", "truncation at 40 s"], discrete(), **probe))
    out.append(case("probe100_seed3", "highway-v0", 3, rand_actions(103, 15, [3, 3, 4]),
                    ["100 Hz"], discrete(), **{**probe, "simulation_frequency": 100}))
    out.append(case("crash_always_accelerate", "highway-v0", 1, [2] * 12,
                    ["crash", "stepping after the crash"], discrete(), **probe))
    out.append(case("negative_speed_braking", "highway-v0", 5, [0] * 12,
                    ["negative speed (MIN_SPEED = -40)"], discrete(), **probe))
    out.append(case("overshoot_40", "highway-v0", 7, [2, 2, 2, 2, 2, 1, 1, 2, 0, 2],
                    ["speed overshoot past 40 m/s", "car beyond 200 m"], discrete(),
                    **{**probe, "vehicles_count": 1, "vehicles_density": 0.05}))
    out.append(case("no_traffic", "highway-v0", 8, [2, 2, 2, 2, 0, 0, 0, 0, 0, 0, 0, 0],
                    ["no other cars (all-zero rows)", "overshoot", "negative speed"], discrete(),
                    **{**probe, "vehicles_count": 0}))
    out.append(case("accel_range_asymmetric", "highway-v0", 9, rand_actions(9, 15, [1, 1, 1]),
                    ["float32 lmap of a non-trivial acceleration_range"], discrete(-4.3, 3.7),
                    **probe))
    out.append(case("policy_freq_2", "highway-v0", 10, rand_actions(10, 16, [1, 1, 1]),
                    ["policy frequency 2 (7 frames at 15 Hz)"], discrete(),
                    **{**probe, "policy_frequency": 2, "duration": 8}))
    out.append(case("discrete_5hz_crash", "highway-v0", 11, [2] * 14,
                    ["5 Hz overlap crash"], discrete(),
                    **{**probe, "simulation_frequency": 5, "vehicles_count": 6}))
    abz = dict(simulation_frequency=15)
    for s in range(3):
        out.append(case(f"abz_meta5_15hz_seed{s}", "highway-fast-v0", 20 + s,
                        rand_actions(20 + s, 30, [1, 1, 1, 3, 2]),
                        ["5-action meta agent (ABZ config, 20 cars)", "truncation at 30 s"],
                        meta([0, 5, 10, 15, 20, 25, 30, 35, 40]), **abz))
    out.append(case("abz_meta5_5hz", "highway-fast-v0", 42, rand_actions(42, 30, [1, 1, 1, 3, 2]),
                    ["5-action meta agent at 5 Hz"], meta([0, 5, 10, 15, 20, 25, 30, 35, 40]),
                    simulation_frequency=5))
    out.append(case("meta3_default_speeds", "highway-v0", 30, rand_actions(30, 20, [1, 1, 1]),
                    ["3-action meta (SLOWER, IDLE, FASTER), default target speeds",
                     "highway-env default reward"], meta(None, lateral=False), DEFAULT_REWARD,
                    vehicles_count=10, simulation_frequency=15))
    for s, sf in ((40, 5), (41, 15)):
        out.append(case(f"fast_density05_20cars_{sf}hz", "highway-fast-v0", s,
                        rand_actions(s, 30, [3, 3, 4]),
                        ["highway-fast-v0, 20 cars, density 0.5", "200 m perception limit"],
                        discrete(), vehicles_density=0.5, simulation_frequency=sf))
    # The artifact's environments (issue 16): braking traffic (every other car a BrakingVehicle),
    # with the Table 1 minimum speeds (Vehicle 0, BrakingVehicle 1.0) and with the class defaults,
    # and the weak ego brake (-3 / 0 / +5) in IDM traffic.
    braking = dict(vehicles_density=0.5, simulation_frequency=15,
                   other_vehicles_type="__main__.BrakingVehicle")
    for s in range(2):
        out.append(case(f"braking_traffic_table1_seed{s}", "highway-fast-v0", 60 + s,
                        rand_actions(60 + s, 30, [3, 4, 3]),
                        ["braking traffic (every other car -5 m/s^2 from reset, no IDM draws)",
                         "BrakingVehicle.MIN_SPEED 1.0, Vehicle.MIN_SPEED 0"],
                        discrete(), **braking, _vehicle_min_speed=0.0, _braking_min_speed=1.0))
    out.append(case("braking_traffic_class_defaults", "highway-fast-v0", 62,
                    rand_actions(62, 30, [1, 1, 1]),
                    ["braking traffic with BrakingVehicle.MIN_SPEED 0 (class default)"],
                    discrete(), **braking))
    out.append(case("braking_traffic_crash", "highway-fast-v0", 63, [2] * 20,
                    ["always accelerate into braking traffic: crash"],
                    discrete(), **braking, _vehicle_min_speed=0.0, _braking_min_speed=1.0))
    weak = {"type": "AsymmetricDiscreteAction", "longitudinal": True, "lateral": False,
            "acceleration_range": (-3.0, 5.0), "actions_per_axis": 3}
    out.append(case("weak_ego_brake", "highway-fast-v0", 64, rand_actions(64, 30, [3, 3, 4]),
                    ["AsymmetricDiscreteAction -3 / 0 / +5 (the artifact's weak ego brake)"],
                    weak, vehicles_density=0.5, simulation_frequency=15, _vehicle_min_speed=0.0))
    return out


def searched_cases():
    """Edge cases that need a search over seeds/actions with the real package."""
    found = []
    probe = dict(vehicles_count=4, duration=40, ego_spacing=2, vehicles_density=1,
                 simulation_frequency=15, policy_frequency=1)

    def pending(i):
        return case("pending_impact_last_substep", "highway-v0", 100 + i,
                    rand_actions(100 + i, 12, [1, 2, 6]),
                    ["impact predicted on the last sub-step: crash shows one step later"],
                    discrete(), **probe)
    c, rows, facts = search(pending, 3000, lambda f: any(x["pending_impact"] for x in f))
    found.append((c, rows))

    def behind(i):
        return case("perception_behind_5hz", "highway-fast-v0", 200 + i,
                    [2] * 6 + rand_actions(200 + i, 14, [1, 1, 3]),
                    ["cars behind the ego after a 5 Hz pass-through: seen within 10 m, hidden beyond"],
                    discrete(), simulation_frequency=5, vehicles_count=8)
    c, rows, facts = search(behind, 3000,
                            lambda f: any(x["hidden_behind"] for x in f) and any(x["visible_behind"] for x in f))
    found.append((c, rows))

    def idm_pileup(i):
        return case("idm_cars_collide", "highway-v0", 300 + i, rand_actions(300 + i, 10, [2, 1, 1]),
                    ["collisions between IDM cars (check_collisions on)"], discrete(),
                    **{**probe, "vehicles_count": 8, "vehicles_density": 2.5 + 0.1 * (i % 10),
                       "simulation_frequency": 5})
    c, rows, facts = search(idm_pileup, 300, lambda f: any(x["others_crashed"] for x in f))
    found.append((c, rows))
    return found


def write_csv(path, rows):
    cols = list(rows[0].keys())
    with open(path, "w") as f:
        f.write(",".join(cols) + "\n")
        for r in rows:
            f.write(",".join(repr(r[k]) if isinstance(r[k], float) else str(r[k]) for k in cols) + "\n")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--outdir", default="crates/highway/tests/data")
    ap.add_argument("--native-simd", action="store_true")
    args = ap.parse_args()
    os.makedirs(args.outdir, exist_ok=True)
    manifest = {"highway_env": highway_env.__version__ if hasattr(highway_env, "__version__") else "1.12.1",
                "numpy": np.__version__, "gymnasium": gym.__version__,
                "NPY_DISABLE_CPU_FEATURES": os.environ.get("NPY_DISABLE_CPU_FEATURES", ""),
                "cases": []}
    todo = [(c, None) for c in cases()] + searched_cases()
    for c, rows in todo:
        rows, facts = run(c)
        # Steps (after env.step) at which each edge case was observed in the real package.
        c["observed"] = {key: [x["step"] for x in facts if x[key]]
                         for key in ("pending_impact", "others_crashed", "y_displaced", "hidden_behind",
                                     "visible_behind", "beyond_200", "near_200")}
        c["file"] = c["name"] + ".csv"
        write_csv(os.path.join(args.outdir, c["file"]), rows)
        manifest["cases"].append(c)
        print(f"{c['name']:36s} {len(rows):3d} rows  seed {c['seed']}")
    with open(os.path.join(args.outdir, "golden_manifest.json"), "w") as f:
        json.dump(manifest, f, indent=1, default=lambda o: list(o) if isinstance(o, tuple) else str(o))
        f.write("\n")


if __name__ == "__main__":
    main()
