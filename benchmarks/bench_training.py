"""PPO training throughput on the batched adapter against SB3's ``DummyVecEnv``, in one
run, and where the wall-clock goes.

Both runs train one PPO setup (``--config``, default ``train/hyperparams/ppo.yml``, the
shipped policy's: its cars, groups, agent interface, scaling and history) on ``--models``
(default: all five) for the same number of steps from the same seed; the only difference
is the VecEnv under the agent interface: :class:`MixedBrakingVecEnv` (one batch, one
compiled call, per friction model and step: a model's roads are per-car configs of its
batch) or ``DummyVecEnv`` of ``gymnasium.make`` single envs. Prints environment steps per
second, the ratio, and the shares of the wall-clock spent in the environment (its reset
and step calls, timed by a wrapper), in its compiled core alone (the batches' compiled
calls; batched only), and in the agent interface (the wrapper in front of it: scaling,
history, the seeker of residual actions); the learner has the rest.
``--set KEY=VALUE`` overrides hyperparameters (YAML values; ``interface.history=1`` a
sub-key: :func:`train.spec.override`), to measure learner-side settings such as
``n_epochs=5``; the minibatch grows with ``--n-envs`` unless ``batch_size`` is set.

    python benchmarks/bench_training.py [--rollouts 4] [--n-envs 48 192]
        [--config PATH] [--models NAME ...] [--set KEY=VALUE ...]
"""

from __future__ import annotations

import argparse
import time

import gymnasium as gym
import yaml
from stable_baselines3 import PPO
from stable_baselines3.common.vec_env import DummyVecEnv, VecEnvWrapper

import envs
from agents.interface_vec_env import InterfaceVecEnv
from envs.friction import SEED_MODELS, SURFACE_MODELS
from train.roads import training_groups
from train.spec import HYPERPARAMS_DIR, load_entry, override, parse_spec
from train.train import agent_interface, make_env

ALL_MODELS = (*SEED_MODELS, *SURFACE_MODELS)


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


def run(kind: str, rollouts: int, n_envs: int | None = None, seed: int = 0,
        config=None, models=ALL_MODELS, overrides=None) -> dict:
    source, entry = load_entry("ppo", config)
    spec = parse_spec("ppo", override(entry, overrides or {}), source)
    groups = training_groups(models, spec.env_kwargs)
    n_envs = spec.n_envs if n_envs is None else n_envs
    params = dict(spec.sb3)  # the warm start, a one-off fit before training, is not run
    if "batch_size" not in (overrides or {}):  # the same minibatch count as the YAML's
        params["batch_size"] = params["batch_size"] * n_envs // spec.n_envs
    interface = agent_interface(spec.interface, groups, n_envs, seed)
    base = make_env(groups, n_envs, seed) if kind == "batched" else dummy_env(groups, n_envs,
                                                                              seed)
    core = [0.0]  # [s] in the batches' compiled calls
    for group in getattr(base, "groups", []):
        group._batch._run = timed_call(group._batch._run, core)
    timed = TimedVecEnv(base)
    outer = TimedVecEnv(timed if interface is None else InterfaceVecEnv(timed, interface))
    model = PPO(spec.policy, outer, seed=seed, device="cpu", verbose=0, **params)
    steps = rollouts * params["n_steps"] * outer.num_envs
    model.learn(params["n_steps"] * outer.num_envs)  # warm-up: compilation, allocations
    timed.seconds = outer.seconds = core[0] = 0.0
    t0 = time.perf_counter()
    model.learn(steps, reset_num_timesteps=False)
    wall = time.perf_counter() - t0
    return {"kind": kind, "n_envs": outer.num_envs, "steps": steps, "wall_s": wall,
            "steps_per_s": steps / wall, "env_share": timed.seconds / wall,
            "core_share": core[0] / wall if kind == "batched" else None,
            "interface_share": (outer.seconds - timed.seconds) / wall}


def timed_call(function, seconds: list[float]):
    """``function`` adding the seconds of each call to ``seconds[0]``."""
    def timed(*args):
        t0 = time.perf_counter()
        function(*args)
        seconds[0] += time.perf_counter() - t0

    return timed


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--rollouts", type=int, default=4)
    parser.add_argument("--n-envs", type=int, nargs="+", default=[None],
                        help="cars (default: the YAML's); more show how the gap grows")
    parser.add_argument("--config", default=str(HYPERPARAMS_DIR / "ppo.yml"),
                        help="the PPO hyperparameter YAML (default: %(default)s)")
    parser.add_argument("--models", nargs="+", default=list(ALL_MODELS))
    parser.add_argument("--set", nargs="+", default=[], metavar="KEY=VALUE",
                        help="hyperparameter overrides, YAML values (n_epochs=5)")
    args = parser.parse_args()
    overrides = {}
    for pair in args.set:
        if "=" not in pair:
            parser.error(f"--set entries must be KEY=VALUE, got {pair!r}")
        key, value = pair.split("=", 1)
        overrides[key] = yaml.safe_load(value)
    print(f"{args.config} on {' '.join(args.models)} {' '.join(args.set)}")
    print(f"{'vec env':<10} {'cars':>5} {'steps':>8} {'wall [s]':>9} {'steps/s':>9} "
          f"{'env share':>10} {'core':>6} {'interface':>10}")
    for n in args.n_envs:
        rows = [run(kind, args.rollouts, n, config=args.config, models=args.models,
                    overrides=overrides) for kind in ("batched", "dummy")]
        for r in rows:
            print(f"{r['kind']:<10} {r['n_envs']:>5} {r['steps']:>8} {r['wall_s']:>9.1f} "
                  f"{r['steps_per_s']:>9.0f} {r['env_share']:>9.0%} "
                  f"{'' if r['core_share'] is None else format(r['core_share'], '.0%'):>6} "
                  f"{r['interface_share']:>9.0%}")
        print(f"  {rows[0]['n_envs']} cars: batched / DummyVecEnv training throughput "
              f"{rows[0]['steps_per_s'] / rows[1]['steps_per_s']:.2f} x")


if __name__ == "__main__":
    main()
