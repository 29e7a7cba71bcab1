"""dlguard.HighwayEnv as a gymnasium environment: the checker, the spaces, determinism, the
artifact's observation seeding, and bad input raising the command line's messages."""

import json
import subprocess
import sys

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import dlguard
from conftest import dlguard_binary


def test_gymnasium_check_env_passes():
    for preset in ("dlguard/Highway-v0", "dlguard/HighwayBraking-v0", "dlguard/HighwayTraining-v0"):
        env = dlguard.HighwayEnv(preset=preset, render_mode="rgb_array")
        check_env(env, skip_render_check=False)


def test_registered_ids_make_the_presets():
    for env_id in ("dlguard/Highway-v0", "dlguard/HighwayBraking-v0", "dlguard/HighwayTraining-v0"):
        env = gym.make(env_id)
        assert env.unwrapped.preset == env_id
        assert env.observation_space == gym.spaces.Box(-1, 1, (5, 5), np.float32)
        assert env.action_space == gym.spaces.Discrete(3)
        obs, info = env.reset(seed=1)
        assert obs.shape == (5, 5)
        obs, r, term, trunc, info = env.step(1)
        assert set(info) >= {"speed", "crashed", "action", "rewards"}
    braking = gym.make("dlguard/HighwayBraking-v0").unwrapped.sim_config
    assert braking["traffic"]["others"] == "Braking"
    training = gym.make("dlguard/HighwayTraining-v0").unwrapped.sim_config
    assert training["traffic"]["brake_probability"] == 0.15


def _trajectory(seed, actions, preset="dlguard/HighwayTraining-v0"):
    env = dlguard.HighwayEnv(preset=preset)
    obs, _ = env.reset(seed=seed)
    out = [obs.tobytes()]
    for a in actions:
        obs, r, term, trunc, _ = env.step(a)
        out.append(obs.tobytes() + np.float64(r).tobytes() + bytes([term, trunc]))
        if term or trunc:
            obs, _ = env.reset()
            out.append(obs.tobytes())
    return out


def test_same_seed_same_trajectory_and_unseeded_resets_continue():
    actions = [i % 3 for i in range(90)]
    a, b = _trajectory(5, actions), _trajectory(5, actions)
    assert a == b
    assert a != _trajectory(6, actions)


def test_same_seed_same_trajectory_across_processes():
    code = (
        "import hashlib, sys; sys.path.insert(0, %r); from test_env import _trajectory;"
        "print(hashlib.sha256(b''.join(_trajectory(11, [i %% 3 for i in range(90)]))).hexdigest())"
    ) % str(__import__("pathlib").Path(__file__).parent)
    outs = {
        subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
        for _ in range(2)
    }
    import hashlib

    here = hashlib.sha256(b"".join(_trajectory(11, [i % 3 for i in range(90)]))).hexdigest()
    assert outs == {here + "\n"}


def test_observation_seeding_places_the_scene():
    obs0 = np.zeros(25)
    obs0[[0, 1, 3]] = [1.0, 0.5, 0.3125]  # ego at 100 m, 25 m/s
    obs0[[5, 6, 8]] = [1.0, 0.25, -0.05]  # a car 50 m ahead, 4 m/s slower
    env = dlguard.HighwayEnv(preset="dlguard/HighwayBraking-v0")
    obs, _ = env.reset(seed=3, options={"observation": obs0.reshape(5, 5)})
    cars = env.cars()
    assert len(cars) == 2
    assert cars[0][:2] == (100.0, 25.0)
    assert cars[1][0] == 200.0 * (0.25 + 0.5)
    np.testing.assert_allclose(obs.reshape(-1)[:10], obs0[:10], atol=1e-6)


def test_render_draws_the_road():
    env = dlguard.HighwayEnv(render_mode="rgb_array")
    env.reset(seed=0)
    img = env.render()
    assert img.shape == (60, 600, 3) and img.dtype == np.uint8
    assert (img == (60, 200, 80)).all(axis=2).any(), "the ego is drawn"


# --- bad input ------------------------------------------------------------------------------


def test_unknown_and_unsupported_config_keys_name_the_key():
    with pytest.raises(ValueError, match="vehicle_count: unknown or unsupported key"):
        dlguard.HighwayEnv(config={"vehicle_count": 3})
    with pytest.raises(ValueError, match="lanes_count: only the single-lane road is ported"):
        dlguard.HighwayEnv(config={"lanes_count": 4})
    with pytest.raises(ValueError, match=r"action\.type"):
        dlguard.HighwayEnv(config={"action": {"type": "ContinuousAction"}})
    with pytest.raises(ValueError, match="vehicles_density: NaN is not a finite number"):
        dlguard.HighwayEnv(config={"vehicles_density": float("nan")})
    with pytest.raises(ValueError, match="unknown preset"):
        dlguard.HighwayEnv(preset="highway-v9")


def test_bad_actions_raise_and_the_interpreter_survives():
    env = dlguard.HighwayEnv()
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"^action 3 out of range: this action space has 3 actions \(0\.\.3\)$"):
        env.step(3)
    with pytest.raises(ValueError, match="action -1 out of range"):
        env.step(-1)
    with pytest.raises(TypeError, match="got the float nan"):
        env.step(float("nan"))
    with pytest.raises(TypeError, match="got the float 1.0"):
        env.step(1.0)
    with pytest.raises(TypeError, match="got str"):
        env.step("1")
    env.step(np.int64(2))  # numpy integers are actions
    with pytest.raises(ValueError, match="step called before reset"):
        dlguard.HighwayEnv().step(0)


def test_bad_observation_seeds_raise():
    env = dlguard.HighwayEnv()
    with pytest.raises(ValueError, match="^expected 25 values, got 24$"):
        env.reset(seed=0, options={"observation": np.zeros(24)})
    bad = np.zeros(25)
    bad[0], bad[1] = 1.0, np.nan
    with pytest.raises(ValueError, match=r"observation seed value 1 \(row 0, column 1\): not a finite number"):
        env.reset(seed=0, options={"observation": bad})
    with pytest.raises(ValueError, match="unsupported reset option"):
        env.reset(seed=0, options={"obs": bad})
    with pytest.raises(ValueError, match="non-negative"):
        env.reset(seed=-1)


def _cli_error(args):
    exe = dlguard_binary()
    if exe is None:
        pytest.skip("SKIP: no built dlguard binary (cargo build --release -p dlguard)")
    p = subprocess.run([exe, *args], capture_output=True, text=True)
    assert p.returncode == 2, p.stderr
    line = p.stderr.strip().splitlines()[0]
    assert line.startswith("error: ")
    return line[len("error: ") :]


def test_messages_are_the_command_lines():
    # An invalid value, the observation seed's length, a NaN in it.
    cli = _cli_error(["sim", "trace", "--density", "0", "--actions", "1"])
    with pytest.raises(ValueError) as e:
        dlguard.HighwayEnv(config={"vehicles_density": 0})
    assert str(e.value) == cli
    cli = _cli_error(["sim", "trace", "--obs-seed", "1,0.5", "--actions", "1"])
    with pytest.raises(ValueError) as e:
        dlguard.HighwayEnv().reset(seed=0, options={"observation": [1, 0.5]})
    assert "--obs-seed: " + str(e.value) == cli
    vals = ["0"] * 25
    vals[0], vals[1] = "1", "NaN"
    cli = _cli_error(["sim", "trace", "--obs-seed", ",".join(vals), "--actions", "1"])
    obs = np.zeros(25)
    obs[0], obs[1] = 1.0, np.nan
    with pytest.raises(ValueError) as e:
        dlguard.HighwayEnv().reset(seed=0, options={"observation": obs})
    assert "--obs-seed: " + str(e.value) == cli


def test_the_simulator_config_is_the_command_lines():
    """The preset highway-v0 with a dict equals `dlguard sim trace --format json`'s config."""
    exe = dlguard_binary()
    if exe is None:
        pytest.skip("SKIP: no built dlguard binary (cargo build --release -p dlguard)")
    p = subprocess.run(
        [exe, "sim", "trace", "--vehicles", "4", "--sim-freq", "5", "--actions", "1", "--format", "json"],
        capture_output=True, text=True, check=True,
    )
    cli = json.loads(p.stdout)["config"]
    env = dlguard.HighwayEnv(
        preset="highway-v0",
        config={
            "vehicles_count": 4,
            "simulation_frequency": 5,
            "action": {"type": "DiscreteAction", "lateral": False, "acceleration_range": [-5, 5]},
            "collision_reward": -1, "right_lane_reward": 0, "high_speed_reward": 1,
            "reward_speed_range": [0, 40],
        },
    )
    assert env.sim_config == cli
