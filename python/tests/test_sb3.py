"""The SB3 VecEnv: SB3's own checks, autoreset with terminal observations, and a short DQN run."""

import numpy as np
import pytest

sb3 = pytest.importorskip(
    "stable_baselines3",
    reason="SKIP: stable-baselines3 is not installed (pip install stable-baselines3); CI installs it",
)

import dlguard  # noqa: E402
from dlguard.sb3 import HighwayVecEnv  # noqa: E402


def test_sb3_check_env_on_the_single_env():
    from stable_baselines3.common.env_checker import check_env

    check_env(dlguard.HighwayEnv(), warn=True)


def test_vecenv_resets_in_the_ending_step_with_terminal_observations():
    venv = HighwayVecEnv(3, {"duration": 4}, preset="dlguard/HighwayTraining-v0")
    venv.seed(7)
    obs = venv.reset()
    assert obs.shape == (3, 5, 5)
    single = dlguard.HighwayEnv({"duration": 4}, preset="dlguard/HighwayTraining-v0")
    ref, _ = single.reset(seed=7)
    np.testing.assert_array_equal(obs[0], ref)
    ended = False
    for _ in range(5):
        obs, rew, done, infos = venv.step(np.array([1, 1, 1]))
        r = single.step(1)
        assert rew[0] == np.float32(r[1])
        if done[0]:
            np.testing.assert_array_equal(infos[0]["terminal_observation"], r[0])
            assert infos[0]["TimeLimit.truncated"] == (r[3] and not r[2])
            nxt, _ = single.reset()
            np.testing.assert_array_equal(obs[0], nxt)
            ended = True
            break
        np.testing.assert_array_equal(obs[0], r[0])
    assert ended


def test_dqn_learns_a_few_hundred_steps():
    from stable_baselines3 import DQN

    venv = HighwayVecEnv(1, preset="dlguard/HighwayTraining-v0")
    model = DQN("MlpPolicy", venv, learning_starts=50, buffer_size=1000, batch_size=16,
                policy_kwargs={"net_arch": [16, 16]}, seed=0, device="cpu")
    model.learn(total_timesteps=300)
    action, _ = model.predict(venv.reset(), deterministic=True)
    assert action.shape == (1,) and 0 <= int(action[0]) < 3
