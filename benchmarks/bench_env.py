"""Step cost of the Gymnasium environments, measured in one run (the README's speed targets).

Prints steps per second of: ``gymnasium.make("CartPole-v1")``;
``gymnasium.make("QuarterCarBraking-v0")``, also with the hydraulic modulator and in
valve mode (against the ideal pressure-mode env driven the same way, by a function of the
observation); the native vector env at N = 256
(``gymnasium.make_vec``), on one thread and on all of numba's (``num_threads``);
Gymnasium's ``SyncVectorEnv`` of 256 single envs; the SB3 adapter at N = 256 and SB3's
``DummyVecEnv`` of 256 single envs; and the ratios.

    python benchmarks/bench_env.py [--seconds 2] [--rounds 5] [--n 256]

The contenders are timed in interleaved rounds (steps/s over all of a contender's
rounds): the shared box's speed drifts over seconds, which would otherwise show up in the
ratios.

Targets: our step at most 1.5 x CartPole's; the hydraulic and valve steps at most 1.2 x
the ideal pressure step; native vector >= 30 x single env steps/s and >= 20 x
SyncVectorEnv.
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
from envs.actions import VALVE_BUILD, VALVE_HOLD
from envs.control_period import OBS_PRESSURE

CONFIG = dict(theta=(1.0, 4.0), v0=(25.0, 40.0))
ACTION = -0.6  # moderate braking: long episodes, few resets


def _stepper(step, per_call: int):
    """A timer of ``step``: each call runs it for about ``seconds`` and returns
    ``(steps, seconds taken)``."""

    def timed(seconds: float) -> tuple[int, float]:
        n, t0 = 0, time.perf_counter()
        while time.perf_counter() - t0 < seconds:
            for _ in range(20):
                step()
            n += 20
        return n * per_call, time.perf_counter() - t0

    return timed


def single_env(env_id: str, action, **kwargs):
    """The stepper of one env; ``action``: an action, or a function of the observation."""
    env = gym.make(env_id, **kwargs)
    env.reset(seed=0)
    policy = action if callable(action) else (lambda obs: action)
    state = {"done": False, "obs": None}

    def step():
        if state["done"]:
            state["obs"], _ = env.reset()
        state["obs"], _, te, tr, _ = env.step(policy(state["obs"]))
        state["done"] = te or tr

    return _stepper(step, 1)


def valve_to_action_pressure(obs) -> int:
    """Build up to ``ACTION``'s pressure, then hold: the valve twin of the constant
    pressure command (observation slot 4 is the applied pressure over p_max)."""
    return VALVE_BUILD if obs is None or obs[OBS_PRESSURE] < 0.5 * (ACTION + 1) else VALVE_HOLD


def vector_env(venv, n: int, reset):
    actions = np.full((n, 1), ACTION, dtype=np.float32)
    reset()
    return _stepper(lambda: venv.step(actions), n)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=2.0, help="per contender")
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--n", type=int, default=256)
    args = parser.parse_args()
    n, threads = args.n, nb.config.NUMBA_NUM_THREADS

    def make_vec(**kwargs):
        venv = gym.make_vec("QuarterCarBraking-v0", num_envs=n, **kwargs, **CONFIG)
        return vector_env(venv, n, lambda: venv.reset(seed=0))

    def sb3(venv):
        return vector_env(venv, n, venv.reset)

    pressure_action = np.array([ACTION], np.float32)
    dummy = DummyVecEnv([lambda: gym.make("QuarterCarBraking-v0", **CONFIG) for _ in range(n)])
    contenders = {
        "CartPole-v1 (gymnasium.make)": single_env("CartPole-v1", 1),
        "QuarterCarBraking-v0 (gymnasium.make)": single_env(
            "QuarterCarBraking-v0", np.array([ACTION], np.float32), **CONFIG
        ),
        "  pressure mode, hydraulic modulator": single_env(
            "QuarterCarBraking-v0", lambda obs: pressure_action, actuator="hydraulic", **CONFIG
        ),
        "  valve mode, hydraulic modulator": single_env(
            "QuarterCarBraking-v0", valve_to_action_pressure, action_mode="valve",
            actuator="hydraulic", **CONFIG
        ),
        "  pressure mode, ideal (function of obs)": single_env(
            "QuarterCarBraking-v0", lambda obs: pressure_action, **CONFIG
        ),
        f"native vector env, N={n}": make_vec(),
        f"native vector env, N={n}, {threads} threads": make_vec(num_threads=threads),
        f"SyncVectorEnv, N={n}": make_vec(vectorization_mode="sync"),
        f"SB3 adapter, N={n}, full_info=False": sb3(
            make_sb3_vec_env(n, seed=0, full_info=False, **CONFIG)
        ),
        f"SB3 adapter, N={n}, full_info=True": sb3(make_sb3_vec_env(n, seed=0, **CONFIG)),
        f"SB3 DummyVecEnv, N={n}": sb3(dummy),
    }
    for timed in contenders.values():
        timed(0.05)  # warm-up: compilation
    steps = dict.fromkeys(contenders, 0)
    spent = dict.fromkeys(contenders, 0.0)
    for _ in range(args.rounds):  # interleaved: the box's drift hits every contender alike
        for name, timed in contenders.items():
            k, t = timed(args.seconds / args.rounds)
            steps[name] += k
            spent[name] += t
    rates = {name: steps[name] / spent[name] for name in contenders}
    for name, rate in rates.items():
        print(f"{name:42s} {rate:12.0f} steps/s  {1e6 / rate:9.2f} us/step")
    cart, ours, hydraulic, valve, ideal, native, threaded, sync, adapter, _, dummy_rate = (
        rates.values()
    )
    print(f"step cost ours / CartPole:        {cart / ours:6.2f}  (target <= 1.5)")
    print(f"step cost hydraulic / ideal:      {ideal / hydraulic:6.2f}  (target <= 1.2)")
    print(f"step cost valve+hydraulic / ideal: {ideal / valve:5.2f}  (target <= 1.2)")
    print(f"native vector / single env:       {native / ours:6.2f}  (target >= 30)")
    print(f"  with {threads} threads:                {threaded / ours:6.2f}")
    print(f"native vector / SyncVectorEnv:    {native / sync:6.2f}  (target >= 20)")
    print(f"SB3 adapter / DummyVecEnv:        {adapter / dummy_rate:6.2f}")


if __name__ == "__main__":
    main()
