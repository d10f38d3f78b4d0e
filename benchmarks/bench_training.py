"""PPO training throughput on the batched adapter against SB3's ``DummyVecEnv``, in one
run.

Both runs train the shipped PPO setup (``train/hyperparams/ppo.yml``: its cars, groups,
rate actions, scaling and history) for the same number of steps from the same seed; the
only difference is the VecEnv under the rate wrapper: :class:`MixedBrakingVecEnv` (one
compiled call per group and step) or ``DummyVecEnv`` of ``gymnasium.make`` single envs.
Prints environment steps per second, the ratio, and the share of wall-clock spent in
the environment (reset and step calls, timed by a wrapper) against the learner.

    python benchmarks/bench_training.py [--rollouts 4] [--n-envs 48 192]
"""

from __future__ import annotations

import argparse
import time

import gymnasium as gym
from stable_baselines3 import PPO
from stable_baselines3.common.vec_env import DummyVecEnv, VecEnvWrapper

import envs
from envs.friction import SEED_MODELS
from train.train import load_hyperparams, make_env, rate_interface, training_groups


class TimedVecEnv(VecEnvWrapper):
    """Accumulates the seconds spent in the wrapped env's reset and step calls."""

    def __init__(self, venv) -> None:
        super().__init__(venv)
        self.seconds = 0.0

    def reset(self):
        t0 = time.perf_counter()
        obs = self.venv.reset()
        self.seconds += time.perf_counter() - t0
        return obs

    def step_async(self, actions) -> None:
        t0 = time.perf_counter()
        self.venv.step_async(actions)
        self.seconds += time.perf_counter() - t0

    def step_wait(self):
        t0 = time.perf_counter()
        out = self.venv.step_wait()
        self.seconds += time.perf_counter() - t0
        return out


def dummy_env(groups: list[dict], n_envs: int, seed: int) -> DummyVecEnv:
    """``DummyVecEnv`` of single envs with the cars of :func:`train.train.make_env`."""
    per = max(n_envs // len(groups), 1)
    fns = [lambda g=g: gym.make(envs.ENV_ID, **g) for g in groups for _ in range(per)]
    env = DummyVecEnv(fns)
    env.seed(seed)
    return env


def run(kind: str, rollouts: int, n_envs: int | None = None, seed: int = 0) -> dict:
    params = load_hyperparams("ppo")
    groups = training_groups(SEED_MODELS, params.pop("env_kwargs", {}))
    yaml_envs = params.pop("n_envs")
    n_envs = yaml_envs if n_envs is None else n_envs
    params["batch_size"] = params["batch_size"] * n_envs // yaml_envs  # same minibatch count
    policy = params.pop("policy")
    interface = rate_interface(params, groups, n_envs, seed)
    params.pop("warm_start", None)  # a one-off fit before training: not throughput
    base = make_env(groups, n_envs, seed) if kind == "batched" else dummy_env(groups, n_envs,
                                                                              seed)
    timed = TimedVecEnv(base)
    env = timed if interface is None else interface.wrap(timed)
    model = PPO(policy, env, seed=seed, device="cpu", verbose=0, **params)
    steps = rollouts * params["n_steps"] * env.num_envs
    model.learn(params["n_steps"] * env.num_envs)  # warm-up: compilation, first allocations
    timed.seconds = 0.0
    t0 = time.perf_counter()
    model.learn(steps, reset_num_timesteps=False)
    wall = time.perf_counter() - t0
    return {"kind": kind, "n_envs": env.num_envs, "steps": steps, "wall_s": wall,
            "steps_per_s": steps / wall, "env_share": timed.seconds / wall}


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--rollouts", type=int, default=4)
    parser.add_argument("--n-envs", type=int, nargs="+", default=[48],
                        help="cars (default: the YAML's 48); more show how the gap grows")
    args = parser.parse_args()
    print(f"{'vec env':<10} {'cars':>5} {'steps':>8} {'wall [s]':>9} {'steps/s':>9} "
          f"{'env share':>10}")
    for n in args.n_envs:
        rows = [run("batched", args.rollouts, n), run("dummy", args.rollouts, n)]
        for r in rows:
            print(f"{r['kind']:<10} {r['n_envs']:>5} {r['steps']:>8} {r['wall_s']:>9.1f} "
                  f"{r['steps_per_s']:>9.0f} {r['env_share']:>9.0%}")
        print(f"  {n} cars: batched / DummyVecEnv training throughput "
              f"{rows[0]['steps_per_s'] / rows[1]['steps_per_s']:.2f} x")


if __name__ == "__main__":
    main()
