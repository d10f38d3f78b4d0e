"""Step cost of the Gymnasium environments, measured in one run (issue 4 targets).

Prints steps per second of: ``gymnasium.make("CartPole-v1")``;
``gymnasium.make("QuarterCarBraking-v0")``; the native vector env at N = 256
(``gymnasium.make_vec``), on one thread and on all of numba's (``num_threads``);
Gymnasium's ``SyncVectorEnv`` of 256 single envs; the SB3 adapter at N = 256 and SB3's
``DummyVecEnv`` of 256 single envs; and the ratios.

    python benchmarks/bench_env.py [--seconds 2] [--n 256]

Targets: our step at most 1.5 x CartPole's; native vector >= 30 x single env steps/s and
>= 20 x SyncVectorEnv.
"""

from __future__ import annotations

import argparse
import time

import gymnasium as gym
import numba as nb
import numpy as np
from stable_baselines3.common.vec_env import DummyVecEnv

import envs  # noqa: F401  (registers the env)
from agents import make_sb3_vec_env

CONFIG = dict(theta=(1.0, 4.0), v0=(25.0, 40.0))
ACTION = -0.6  # moderate braking: long episodes, few resets


def _rate(step, reset, seconds: float, per_call: int) -> float:
    reset()
    step()  # warm-up (compilation)
    n, t0 = 0, time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        for _ in range(50):
            step()
        n += 50
    return n * per_call / (time.perf_counter() - t0)


def single_rate(env_id: str, seconds: float, action, **kwargs) -> float:
    env = gym.make(env_id, **kwargs)
    state = {"done": False}

    def step():
        if state["done"]:
            env.reset()
        _, _, te, tr, _ = env.step(action)
        state["done"] = te or tr

    return _rate(step, lambda: env.reset(seed=0), seconds, 1)


def vector_rate(venv, n: int, seconds: float) -> float:
    actions = np.full((n, 1), ACTION, dtype=np.float32)
    return _rate(lambda: venv.step(actions), lambda: venv.reset(seed=0), seconds, n)


def sb3_rate(venv, n: int, seconds: float) -> float:
    actions = np.full((n, 1), ACTION, dtype=np.float32)
    return _rate(lambda: venv.step(actions), venv.reset, seconds, n)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=2.0)
    parser.add_argument("--n", type=int, default=256)
    args = parser.parse_args()
    s, n = args.seconds, args.n
    cart = single_rate("CartPole-v1", s, 1)
    ours = single_rate("QuarterCarBraking-v0", s, np.array([ACTION], np.float32), **CONFIG)
    native = vector_rate(gym.make_vec("QuarterCarBraking-v0", num_envs=n, **CONFIG), n, s)
    threads = nb.config.NUMBA_NUM_THREADS
    native_threaded = vector_rate(
        gym.make_vec("QuarterCarBraking-v0", num_envs=n, num_threads=threads, **CONFIG), n, s
    )
    sync = vector_rate(
        gym.make_vec("QuarterCarBraking-v0", num_envs=n, vectorization_mode="sync", **CONFIG), n, s
    )
    adapter = sb3_rate(make_sb3_vec_env(n, seed=0, full_info=False, **CONFIG), n, s)
    adapter_full = sb3_rate(make_sb3_vec_env(n, seed=0, **CONFIG), n, s)
    dummy = DummyVecEnv([lambda: gym.make("QuarterCarBraking-v0", **CONFIG) for _ in range(n)])
    dummy_rate = sb3_rate(dummy, n, s)
    rows = [
        ("CartPole-v1 (gymnasium.make)", cart),
        ("QuarterCarBraking-v0 (gymnasium.make)", ours),
        (f"native vector env, N={n}", native),
        (f"native vector env, N={n}, {threads} threads", native_threaded),
        (f"SyncVectorEnv, N={n}", sync),
        (f"SB3 adapter, N={n}, full_info=False", adapter),
        (f"SB3 adapter, N={n}, full_info=True", adapter_full),
        (f"SB3 DummyVecEnv, N={n}", dummy_rate),
    ]
    for name, rate in rows:
        print(f"{name:42s} {rate:12.0f} steps/s  {1e6 / rate:9.2f} us/step")
    print(f"step cost ours / CartPole:        {cart / ours:6.2f}  (target <= 1.5)")
    print(f"native vector / single env:       {native / ours:6.2f}  (target >= 30)")
    print(f"  with {threads} threads:                {native_threaded / ours:6.2f}")
    print(f"native vector / SyncVectorEnv:    {native / sync:6.2f}  (target >= 20)")
    print(f"SB3 adapter / DummyVecEnv:        {adapter / dummy_rate:6.2f}")


if __name__ == "__main__":
    main()
