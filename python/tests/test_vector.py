"""HighwayVectorEnv: a gymnasium VectorEnv equal to N single environments stepped one by one
(NEXT_STEP autoreset included), independent of the thread count and the process."""

import subprocess
import sys

import numpy as np
import pytest
from gymnasium.vector import VectorEnv

import dlguard
from dlguard.vector import HighwayVectorEnv

SHORT = {"duration": 6}


def _actions(t, n):
    return np.array([(t * 7 + i * 5 + t * i) % 3 for i in range(n)], dtype=np.int64)


def _reference(n, steps, seed, preset="dlguard/HighwayTraining-v0"):
    """N single envs with NEXT_STEP autoreset by hand."""
    envs = [dlguard.HighwayEnv(config=SHORT, preset=preset) for _ in range(n)]
    first = np.stack([e.reset(seed=seed + i)[0] for i, e in enumerate(envs)])
    done = [False] * n
    rows = []
    for t in range(steps):
        acts = _actions(t, n)
        obs, rew, term, trunc, reset = [], [], [], [], []
        for i, e in enumerate(envs):
            if done[i]:
                o, _ = e.reset()
                obs.append(o), rew.append(0.0), term.append(False), trunc.append(False), reset.append(True)
                done[i] = False
            else:
                o, r, te, tr, _ = e.step(int(acts[i]))
                obs.append(o), rew.append(r), term.append(te), trunc.append(tr), reset.append(False)
                done[i] = te or tr
        rows.append((np.stack(obs), np.array(rew), np.array(term), np.array(trunc), np.array(reset)))
    return first, rows


@pytest.mark.parametrize("threads", [1, 2, 3])
def test_vector_equals_single_envs(threads):
    n, steps = 6, 30
    first, rows = _reference(n, steps, seed=20)
    assert any(r[4].any() for r in rows), "the run must autoreset"
    venv = HighwayVectorEnv(n, SHORT, preset="dlguard/HighwayTraining-v0", threads=threads)
    assert isinstance(venv, VectorEnv)
    assert venv.metadata["autoreset_mode"].name == "NEXT_STEP"
    obs, info = venv.reset(seed=20)
    assert obs.shape == (n, 5, 5) and obs.dtype == np.float32
    np.testing.assert_array_equal(obs, first)
    for t, (o, r, te, tr, z) in enumerate(rows):
        obs, rew, term, trunc, infos = venv.step(_actions(t, n))
        np.testing.assert_array_equal(obs, o, err_msg=f"step {t}")
        np.testing.assert_array_equal(rew, r)
        np.testing.assert_array_equal(term, te)
        np.testing.assert_array_equal(trunc, tr)
        np.testing.assert_array_equal(infos["_autoreset"], z)
        assert infos["speed"].shape == (n,)


def test_spaces_and_copies():
    venv = HighwayVectorEnv(4)
    assert venv.single_action_space.n == 3
    assert venv.action_space.shape == (4,)
    assert venv.observation_space.shape == (4, 5, 5)
    obs, _ = venv.reset(seed=0)
    obs2, *_ = venv.step(venv.action_space.sample())
    assert obs2 is not obs and not np.shares_memory(obs, obs2)
    shared = HighwayVectorEnv(4, copy=False)
    o1, _ = shared.reset(seed=0)
    o2, *_ = shared.step(np.zeros(4, dtype=np.int64))
    assert np.shares_memory(o1, o2), "copy=False returns the buffers"


def _digest(threads):
    venv = HighwayVectorEnv(8, SHORT, preset="dlguard/HighwayTraining-v0", threads=threads)
    obs, _ = venv.reset(seed=3)
    h = [obs.tobytes()]
    for t in range(40):
        obs, rew, term, trunc, _ = venv.step(_actions(t, 8))
        h += [obs.tobytes(), rew.tobytes(), term.tobytes(), trunc.tobytes()]
    import hashlib

    return hashlib.sha256(b"".join(h)).hexdigest()


def test_thread_counts_and_processes_give_the_same_trajectories():
    here = {_digest(t) for t in (1, 2, 4)}
    assert len(here) == 1
    code = "import sys; sys.path.insert(0, %r); from test_vector import _digest; print(_digest(2))" % str(
        __import__("pathlib").Path(__file__).parent
    )
    other = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert other.stdout.strip() in here


def test_bad_input_raises():
    venv = HighwayVectorEnv(2)
    with pytest.raises(ValueError, match="step called before reset"):
        venv.step(np.zeros(2, dtype=np.int64))
    venv.reset(seed=0)
    with pytest.raises(TypeError, match="dtype float64"):
        venv.step(np.array([0.0, np.nan]))
    with pytest.raises(ValueError, match=r"expected 2 actions"):
        venv.step(np.zeros(3, dtype=np.int64))
    with pytest.raises(ValueError, match=r"environment 1: action 3 out of range: this action space has 3 actions \(0\.\.3\)"):
        venv.step(np.array([0, 3]))
    with pytest.raises(ValueError, match="expected 2 seeds"):
        venv.reset(seed=[1, 2, 3])
    with pytest.raises(ValueError, match="unknown or unsupported key"):
        HighwayVectorEnv(2, {"vehicle_count": 1})
    with pytest.raises(ValueError, match="num_envs must be at least 1"):
        HighwayVectorEnv(0)
