"""Bit-exact replay of highway-env 1.12.1's golden traces through dlguard.HighwayEnv: every
number of every row (time, the ego's x, v and crash flag, reward, terminated, truncated, the
first four other cars' x and v, the 25 observation values) must equal highway-env's exactly."""

import csv
import json
import math

import numpy as np
import pytest

import dlguard
from conftest import GOLDEN, need_shared


def _cases():
    manifest = json.loads((GOLDEN / "golden_manifest.json").read_text())
    return manifest["cases"]


def _same(a: float, b: float) -> bool:
    return (math.isnan(a) and math.isnan(b)) or a == b


def _row_values(env, obs, reward, terminated, truncated):
    cars = env.cars()
    ego_x, ego_v, ego_crashed = cars[0]
    vals = {"time_s": env.time, "ego_x": ego_x, "ego_v": ego_v, "ego_crashed": float(ego_crashed)}
    if reward is not None:
        vals.update(reward=reward, terminated=float(terminated), truncated=float(truncated))
    for i in range(1, 5):
        # highway-env's generator writes nan for a car that does not exist.
        vals[f"v{i}_x"], vals[f"v{i}_v"] = cars[i][:2] if i < len(cars) else (math.nan, math.nan)
    flat = np.asarray(obs, dtype=np.float32).reshape(-1)
    for k in range(25):
        vals[f"obs_{k}"] = float(flat[k])
    return vals


@pytest.mark.parametrize("case", _cases(), ids=lambda c: c["name"])
def test_golden_trace_bit_exact(case):
    env = dlguard.HighwayEnv(config=case["config"], preset=case["env_id"])
    rows = list(csv.DictReader(open(GOLDEN / case["file"], newline="")))
    assert len(rows) == len(case["actions"]) + 1
    obs, _ = env.reset(seed=case["seed"])
    assert obs.shape == (5, 5) and obs.dtype == np.float32
    compared = 0
    for k, row in enumerate(rows):
        if k == 0:
            vals = _row_values(env, obs, None, None, None)
        else:
            a = int(row["action"])
            assert a == case["actions"][k - 1]
            obs, reward, terminated, truncated, info = env.step(a)
            assert info["action"] == a
            assert info["crashed"] == (row["ego_crashed"] == "1")
            assert info["speed"] == float(row["ego_v"])
            vals = _row_values(env, obs, reward, terminated, truncated)
        for col, cell in row.items():
            if col in ("step", "action") or cell == "":
                continue
            assert col in vals, f"{case['name']} row {k}: column {col} not compared"
            assert _same(vals[col], float(cell)), (
                f"{case['name']} row {k} {col}: dlguard {vals[col]!r} != highway-env {cell}"
            )
            compared += 1
    assert compared > 30 * len(rows) // 2


def test_the_golden_set_is_complete():
    assert len(_cases()) >= 20


def test_shared_reference_trace_bit_exact():
    """`../shared/highway-env/highway_env_trace.csv` (highway-env 1.12.1, seed 42): the
    DiscreteAction traces, ego and observation columns."""
    path = need_shared("highway-env/highway_env_trace.csv")
    rows = list(csv.DictReader(open(path, newline="")))
    traces, i = 0, 0
    while i < len(rows):
        j = i + 1
        while j < len(rows) and rows[j]["step"] != "0":
            j += 1
        trace, i = rows[i:j], j
        if not trace[0]["config"].startswith("DiscreteAction(-5,5)"):
            continue
        env = dlguard.HighwayEnv(config={"simulation_frequency": int(trace[0]["sim_freq"])})
        obs, _ = env.reset(seed=int(trace[0]["seed"]))
        for k, row in enumerate(trace):
            if k > 0:
                obs, reward, terminated, truncated, _ = env.step(int(row["action"]))
                assert reward == float(row["reward"])
                assert float(terminated) == float(row["terminated"])
            ego_x, ego_v, crashed = env.cars()[0]
            assert ego_x == float(row["ego_x"]) and ego_v == float(row["ego_v"]), (k, row["config"])
            flat = obs.reshape(-1)
            for m in range(25):
                if row.get(f"obs_{m}", "") != "":
                    assert float(flat[m]) == float(row[f"obs_{m}"]), (k, m)
        traces += 1
    assert traces >= 2
