"""Benchmarks of the dlguard Python package, side by side with highway-env 1.12.1.

    python python/bench/bench.py [--highway-env-python PY] [--dqn-steps 40000] [--json OUT]

Measures, in one run:
  1. one dlguard.HighwayEnv stepped from Python (random actions, resets included), steps/s;
  2. HighwayVectorEnv with 64 environments (copy=False and copy=True), environment steps/s;
  3. the same single-environment loop on real highway-env 1.12.1 (``--highway-env-python``: an
     interpreter with highway-env installed; a short slice), steps/s;
  4. SB3 DQN with the paper's improved-regime hyperparameters (configs/train/improved.toml) on
     dlguard/Highway-v0 for ``--dqn-steps`` steps: wall time; a slice of the same DQN on
     highway-env (``--he-dqn-steps``); the greedy policy's mean episode reward and crashes on
     100 episodes of dlguard/Highway-v0, beside the network `dlguard train` committed
     (nets/improved.onnx) and, with ``--dlguard-bin``, a fresh `dlguard train` run (wall time).
Every environment is the paper's set-up: highway-v0 on one lane, 4 IDM cars, 15 Hz,
DiscreteAction [-5, 5], the ABZ reward (dlguard/Highway-v0).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[2]

# highway-env's config for the paper's set-up (what dlguard/Highway-v0 is).
HE_CONFIG = {
    "lanes_count": 1,
    "vehicles_count": 4,
    "simulation_frequency": 15,
    "policy_frequency": 1,
    "duration": 40,
    "action": {"type": "DiscreteAction", "longitudinal": True, "lateral": False,
               "acceleration_range": [-5.0, 5.0], "actions_per_axis": 3},
    "collision_reward": -1, "right_lane_reward": 0.0, "high_speed_reward": 1.0,
    "reward_speed_range": [0, 40], "normalize_reward": True,
}

# configs/train/improved.toml's [dqn] and [network], as SB3 arguments.
IMPROVED = dict(
    learning_rate=5e-4, buffer_size=35000, learning_starts=200, batch_size=32, gamma=0.9,
    target_update_interval=50, train_freq=1, gradient_steps=1, exploration_fraction=0.3,
    exploration_initial_eps=1.0, exploration_final_eps=0.05, max_grad_norm=10.0,
    policy_kwargs={"net_arch": [16, 16]},
)


def single_loop(env, steps: int, seed: int = 0) -> float:
    acts = np.random.default_rng(seed).integers(0, 3, size=steps).tolist()
    env.reset(seed=seed)
    t0 = time.perf_counter()
    for a in acts:
        _, _, term, trunc, _ = env.step(a)
        if term or trunc:
            env.reset()
    return steps / (time.perf_counter() - t0)


def vector_loop(venv, calls: int) -> float:
    n = venv.num_envs
    acts = np.random.default_rng(1).integers(0, 3, size=(calls, n), dtype=np.int64)
    venv.reset(seed=0)
    t0 = time.perf_counter()
    for k in range(calls):
        venv.step(acts[k])
    return calls * n / (time.perf_counter() - t0)


HE_SINGLE = """
import json, sys, time, warnings
warnings.filterwarnings("ignore")
import gymnasium as gym, highway_env, numpy as np
sys.path.insert(0, %(here)r)
from bench import single_loop
env = gym.make("highway-v0", config=%(config)r).unwrapped
print(json.dumps({"highway_env": highway_env.__version__ if hasattr(highway_env, "__version__") else "1.12.1",
                  "steps_per_s": single_loop(env, %(steps)d)}))
"""

HE_DQN = """
import json, sys, time, warnings
warnings.filterwarnings("ignore")
import gymnasium as gym, highway_env
from stable_baselines3 import DQN
env = gym.make("highway-v0", config=%(config)r)
model = DQN("MlpPolicy", env, seed=0, device="cpu", **%(kw)r)
t0 = time.perf_counter()
model.learn(total_timesteps=%(steps)d)
print(json.dumps({"steps": %(steps)d, "wall_s": time.perf_counter() - t0}))
"""


def highway_env(python: str, code: str) -> dict:
    p = subprocess.run([python, "-c", code], capture_output=True, text=True)
    if p.returncode != 0:
        return {"error": p.stderr.strip().splitlines()[-1] if p.stderr.strip() else "failed"}
    return json.loads(p.stdout.strip().splitlines()[-1])


def evaluate(act, episodes: int = 100, seed0: int = 1000) -> dict:
    import dlguard

    env = dlguard.HighwayEnv(preset="dlguard/Highway-v0")
    rewards, crashes = [], 0
    for ep in range(episodes):
        obs, _ = env.reset(seed=seed0 + ep)
        total, crashed = 0.0, False
        while True:
            obs, r, term, trunc, info = env.step(act(obs))
            total += r
            crashed |= info["crashed"]
            if term or trunc:
                break
        rewards.append(total)
        crashes += int(crashed)
    return {"episodes": episodes, "reward_mean": float(np.mean(rewards)),
            "reward_std": float(np.std(rewards)), "crashes": crashes}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--single-steps", type=int, default=300_000)
    ap.add_argument("--vector-calls", type=int, default=20_000)
    ap.add_argument("--num-envs", type=int, default=64)
    ap.add_argument("--highway-env-python", help="an interpreter with highway-env 1.12.1 installed")
    ap.add_argument("--he-steps", type=int, default=200)
    ap.add_argument("--dqn-steps", type=int, default=40_000)
    ap.add_argument("--he-dqn-steps", type=int, default=300)
    ap.add_argument("--dlguard-bin", help="the dlguard binary, to time `dlguard train` beside SB3")
    ap.add_argument("--skip-dqn", action="store_true")
    ap.add_argument("--json", help="write the figures here too")
    args = ap.parse_args()

    import dlguard
    from dlguard.vector import HighwayVectorEnv

    out = {"machine": {"cpus": os.cpu_count(), "load_before": os.getloadavg(),
                       "python": platform.python_version()}}
    out["single_steps_per_s"] = single_loop(dlguard.HighwayEnv(), args.single_steps)
    print(f"dlguard.HighwayEnv from Python: {out['single_steps_per_s']:,.0f} steps/s", flush=True)
    for copy in (False, True):
        venv = HighwayVectorEnv(args.num_envs, copy=copy)
        key = f"vector{args.num_envs}_{'copy' if copy else 'nocopy'}_steps_per_s"
        out[key] = vector_loop(venv, args.vector_calls)
        out[f"vector{args.num_envs}_threads"] = venv.threads
        print(f"HighwayVectorEnv({args.num_envs}, copy={copy}), {venv.threads} threads: {out[key]:,.0f} steps/s", flush=True)
    if args.dlguard_bin:
        # The Rust simulator's own rate under the same load (4 IDM cars, 15 Hz): the ceiling.
        p = subprocess.run([args.dlguard_bin, "sim", "bench", "--json", "--rounds", "3"],
                           capture_output=True, text=True)
        if p.returncode == 0:
            out["rust_sim_bench"] = json.loads(p.stdout)
            print(f"dlguard sim bench (Rust, same run): {out['rust_sim_bench']}", flush=True)
    if args.highway_env_python:
        here = str(Path(__file__).parent)
        r = highway_env(args.highway_env_python, HE_SINGLE % {"here": here, "config": HE_CONFIG, "steps": args.he_steps})
        out["highway_env_single"] = r
        if "steps_per_s" in r:
            print(f"highway-env 1.12.1 ({args.he_steps} steps): {r['steps_per_s']:,.1f} steps/s "
                  f"(dlguard {out['single_steps_per_s'] / r['steps_per_s']:,.0f}x)", flush=True)
        else:
            print(f"highway-env: {r}", flush=True)

    if not args.skip_dqn:
        from stable_baselines3 import DQN

        env = dlguard.HighwayEnv(preset="dlguard/Highway-v0")
        model = DQN("MlpPolicy", env, seed=0, device="cpu", **IMPROVED)
        t0 = time.perf_counter()
        model.learn(total_timesteps=args.dqn_steps)
        wall = time.perf_counter() - t0
        act = lambda o: int(model.predict(o, deterministic=True)[0])  # noqa: E731
        out["sb3_dqn"] = {"steps": args.dqn_steps, "wall_s": wall, "steps_per_s": args.dqn_steps / wall,
                          "eval": evaluate(act)}
        print(f"SB3 DQN on dlguard/Highway-v0, {args.dqn_steps} steps: {wall:.1f} s "
              f"({args.dqn_steps / wall:,.0f} steps/s); eval {out['sb3_dqn']['eval']}", flush=True)
        net = dlguard.QNetwork(REPO / "nets" / "improved.onnx")
        out["dlguard_train_committed_eval"] = evaluate(net.act)
        print(f"nets/improved.onnx (dlguard train): eval {out['dlguard_train_committed_eval']}", flush=True)
        if args.dlguard_bin:
            with tempfile.TemporaryDirectory() as d:
                t0 = time.perf_counter()
                p = subprocess.run([args.dlguard_bin, "train", "--config", str(REPO / "configs/train/improved.toml"),
                                    "--out", f"{d}/n.onnx", "--json"], capture_output=True, text=True, cwd=REPO)
                wall = time.perf_counter() - t0
                if p.returncode == 0:
                    out["dlguard_train"] = {"wall_s": wall, "eval": evaluate(dlguard.QNetwork(f"{d}/n.onnx").act)}
                    print(f"dlguard train (improved.toml, 40,000 steps): {wall:.1f} s; eval {out['dlguard_train']['eval']}", flush=True)
                else:
                    out["dlguard_train"] = {"error": p.stderr[-500:]}
        if args.highway_env_python:
            r = highway_env(args.highway_env_python, HE_DQN % {"config": HE_CONFIG, "kw": IMPROVED, "steps": args.he_dqn_steps})
            out["highway_env_sb3_dqn_slice"] = r
            print(f"SB3 DQN on highway-env, {args.he_dqn_steps} steps: {r}", flush=True)
    out["machine"]["load_after"] = os.getloadavg()
    if args.json:
        Path(args.json).write_text(json.dumps(out, indent=1))
    print(json.dumps(out))


if __name__ == "__main__":
    sys.exit(main())
