"""ShieldWrapper and MonitorWrapper: no action the Rust monitor rejects gets through (inside
the invariant, for the shield; anywhere, for the monitor), and interventions are counted."""

import numpy as np
import pytest

import dlguard


def _run(wrapper_cls, preset, episodes=15):
    env = wrapper_cls(dlguard.HighwayEnv(preset=preset))
    rng = np.random.default_rng(0)
    checked = interventions = 0
    for ep in range(episodes):
        obs, info = env.reset(seed=ep)
        assert info["interventions"] == 0
        count = 0
        for _ in range(30):
            want = int(rng.integers(3))
            allowed = env.allowed_actions(obs)
            inside = env.inside_invariant(obs)
            obs2, r, term, trunc, info = env.step(want)
            executed = info["action"]
            assert info["policy_action"] == want
            assert info["intervened"] == (executed != want)
            count += int(info["intervened"])
            assert info["interventions"] == count
            if wrapper_cls is dlguard.MonitorWrapper or inside:
                # Brake is the verified fallback; anything else must be allowed.
                assert executed == 0 or (allowed is not None and allowed[executed]), (obs, executed)
                checked += 1
            obs = obs2
            if term or trunc:
                break
        interventions += count
    return checked, interventions


@pytest.mark.parametrize("preset", ["dlguard/HighwayBraking-v0", "dlguard/HighwayTraining-v0"])
def test_shield_lets_no_rejected_action_through(preset):
    checked, interventions = _run(dlguard.ShieldWrapper, preset)
    assert checked > 0 and interventions > 0


def test_monitor_lets_no_rejected_action_through():
    checked, interventions = _run(dlguard.MonitorWrapper, "dlguard/HighwayBraking-v0")
    assert checked > 0 and interventions > 0


def test_guard_settings_are_checked():
    env = dlguard.HighwayEnv()
    with pytest.raises(ValueError, match=r"bmin must be in \(0, 5\]"):
        dlguard.ShieldWrapper(env, bmin=7)
    with pytest.raises(ValueError, match="cannot read /nonexistent.kyx"):
        dlguard.ShieldWrapper(env, model="/nonexistent.kyx")
    with pytest.raises(ValueError, match="3-action controller"):
        dlguard.ShieldWrapper(dlguard.HighwayEnv(config={"action": {"type": "DiscreteMetaAction"}}))
    w = dlguard.ShieldWrapper(env, euler_margin=True)
    w.reset(seed=0)
    with pytest.raises(ValueError, match="out of range"):
        w.step(5)
