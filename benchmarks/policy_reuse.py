"""One policy instance reused over stops, against a fresh instance: the stopping distance
of a stop that follows a stop on another road, in a plain Gymnasium loop (no
``episode_start``, no ``reset()``).

    python benchmarks/policy_reuse.py

Columns: ``reused`` (the policy made for the env, which learns of its resets:
agents.episodes), ``fresh`` (a new instance for the stop) and ``carried`` (the same
policy made for no env, from the env's config, and told no starts: what a plain loop gave
when a policy's memory outlived its stop; not for the oracles, which read the env's true
state and so are always made for it). Distances in metres, the locked share of the stop's periods
in brackets where not 0.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np

from agents import CONTROLLERS, load_pretrained, make_controller
from envs import ENV_ID

CASES = {
    "dynamic LuGre, theta 1.9, 34 m/s": {"friction_model": "lugre_dynamic", "theta": 1.9,
                                         "v0": 34.0},
    "Burckhardt snow, 22 m/s": {"friction_model": "burckhardt", "surface": "snow", "theta": 1.0,
                                "v0": 22.0},
}
BEFORE = {"friction_model": "magic_formula", "surface": "dry", "theta": 1.0, "v0": 30.0}
VALVES = {"action_mode": "valve", "actuator": "hydraulic"}


def stop(env, policy, options: dict, told_none: bool = False) -> tuple[float, float]:
    """One stop; its distance [m] and locked share of periods."""
    obs, _ = env.reset(seed=0, options=options)
    start = np.zeros(1, dtype=bool) if told_none else None
    done, locked, steps = False, 0, 0
    while not done:
        action, _ = policy.predict(obs, episode_start=start, deterministic=True)
        obs, _, terminated, truncated, info = env.step(action)
        locked += info["locked"]
        steps += 1
        done = terminated or truncated
    return info["distance"], locked / steps


def cell(result: tuple[float, float]) -> str:
    distance, locked = result
    return f"{distance:.1f}" + (f" ({100 * locked:.1f} % locked)" if locked else "")


def main() -> None:
    policies = [(name, {}, lambda env, n=name: make_controller(n, env), True)
                for name in CONTROLLERS]
    policies += [
        ("rule_based, valves", VALVES, lambda env: make_controller("rule_based", env), True),
        ("shipped ppo", {}, lambda env: load_pretrained("ppo", env=env), False),
        ("shipped ppo_valve", VALVES, lambda env: load_pretrained("ppo_valve", env=env), False),
    ]
    print("| policy | stop | reused | fresh | carried |")
    print("|---|---|---|---|---|")
    for name, config, make, controller in policies:
        env = gym.make(ENV_ID, **config)
        for case, options in CASES.items():
            reused = make(env)
            stop(env, reused, BEFORE)
            after = stop(env, reused, options)
            fresh = stop(env, make(env), options)
            if controller and CONTROLLERS[name.split(",")[0]].reads_truth:
                carried = None
            else:
                blind = (make_controller(name.split(",")[0], env.unwrapped.config)
                         if controller else load_pretrained(name.split()[-1]))
                stop(env, blind, BEFORE, told_none=True)
                carried = stop(env, blind, options, told_none=True)
            same = "same to the bit" if after == fresh else "DIFFERENT"
            print(f"| {name} | {case} | {cell(after)} | {cell(fresh)} ({same}) | "
                  f"{'-' if carried is None else cell(carried)} |", flush=True)


if __name__ == "__main__":
    main()
