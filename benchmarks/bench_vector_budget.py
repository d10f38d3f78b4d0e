"""Where the native vector env's step goes, against a budget of 30 x the
single env's steps per second.

Prints, timed alternately in one run: the single env's step (``gymnasium.make``); the
time per vector step of N cars that 30 x the single env's steps/s allows; the vector
env's compiled call alone (core, read-outs; repeated from the env's current state, which
is put back after each call and at the end), on one thread and on all of numba's; and
the whole vector step (Python included). The vector envs first run ``--warm`` steps, so
that their cars hold the env's own mix of speeds.

    python benchmarks/bench_vector_budget.py [--n 256] [--warm 300] [--rounds 4]
"""

from __future__ import annotations

import argparse
import time

import gymnasium as gym
import numba as nb
import numpy as np

import envs  # noqa: F401  (registers the env)

CONFIG = dict(theta=(1.0, 4.0), v0=(25.0, 40.0))
ACTION = -0.6  # as bench_env.py


def single_step(steps: int = 5000):
    env = gym.make("QuarterCarBraking-v0", **CONFIG)
    env.reset(seed=0)
    action = np.array([ACTION], np.float32)

    def timed() -> float:
        t0 = time.perf_counter()
        for _ in range(steps):
            _, _, te, tr, _ = env.step(action)
            if te or tr:
                env.reset()
        return (time.perf_counter() - t0) / steps

    return timed


def vector_steps(n: int, threads: int, warm: int):
    """Timers of the compiled call (from a saved state) and of the whole step."""
    venv = gym.make_vec("QuarterCarBraking-v0", num_envs=n, num_threads=threads, **CONFIG)
    venv.reset(seed=0)
    actions = np.full((n, 1), ACTION, np.float32)
    for _ in range(warm):
        venv.step(actions)
    batch = venv.unwrapped._batch
    sim = batch.sim
    loaded = batch.load_actions(actions)
    state = (sim.plant, sim.obs, sim.theta, batch._prev, batch._cmd)

    def compiled(calls: int = 50) -> float:
        """The call ``calls`` times from the env's current state, which is then put back
        (the env goes on as if it had not run)."""
        current = [x.copy() for x in state]
        elapsed = 0.0
        for _ in range(calls):
            t0 = time.perf_counter()
            batch._run(loaded, sim._no_noise)
            elapsed += time.perf_counter() - t0
            for dst, src in zip(state, current, strict=True):
                dst[...] = src
        return elapsed / calls

    def whole(calls: int = 50) -> float:
        t0 = time.perf_counter()
        for _ in range(calls):
            venv.step(actions)
        return (time.perf_counter() - t0) / calls

    return compiled, whole


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=256)
    parser.add_argument("--warm", type=int, default=300)
    parser.add_argument("--rounds", type=int, default=4)
    args = parser.parse_args()
    n, threads = args.n, nb.config.NUMBA_NUM_THREADS
    single = single_step()
    one = vector_steps(n, 1, args.warm)
    many = vector_steps(n, threads, args.warm)
    print(
        f"{'single [us]':>12s} {'30x budget':>11s} {'call, 1 thr':>12s} "
        f"{f'call, {threads} thr':>12s} {'step, 1 thr':>12s} {f'step, {threads} thr':>12s}"
    )
    for _ in range(args.rounds):
        s = min(single() for _ in range(3))
        call_1 = min(one[0]() for _ in range(5))
        call_t = min(many[0]() for _ in range(5))
        step_1 = min(one[1]() for _ in range(3))
        step_t = min(many[1]() for _ in range(3))
        print(
            f"{s * 1e6:12.2f} {s * n / 30 * 1e6:11.0f} {call_1 * 1e6:12.0f} "
            f"{call_t * 1e6:12.0f} {step_1 * 1e6:12.0f} {step_t * 1e6:12.0f}"
        )
    print(f"(us per step of {n} cars, except the single env's; 30x budget = {n}/30 single steps)")


if __name__ == "__main__":
    main()
