"""A hash of every observation, reward and ``info`` value over fixed runs, per case, to
check that a change to the compiled kernels leaves the simulation's results the same to
the bit.

    python benchmarks/fingerprint.py                    # print each case's hash (JSON)
    python benchmarks/fingerprint.py --save FILE        # also write them to FILE
    python benchmarks/fingerprint.py --check FILE       # compare with FILE; exit 1 on a change
    python benchmarks/fingerprint.py --cases burckhardt_surfaces user_model

The cases cover the five built-in models, the surface models on several presets and a
surface profile, a theta profile, wheel-speed noise, the hydraulic modulator with valve
actions, the rate actions, ``observation="truth"``, a LuGre Stribeck exponent other than
0.5 and a user model (the general path), the native vector env with per-car configs
(autoreset included), the threaded entry, the SB3 adapter and the bare ``Simulator``, and
the models' ``mu_steady`` and ``peak``.
Each action sequence is fixed (a seeded generator), the envs are seeded, and the speeds
are low enough that the stop, the low-speed pass and lock-ups all occur.

Run it with ``NUMBA_CACHE_DIR`` set to an empty folder to see the bits of the sources as
they are (numba's cache does not notice every edit; docs/design.md). The hashes depend on
the processor (fused multiply-adds where it has them): ``benchmarks/fingerprint.json``
holds those of the 2-core CI machine (AMD EPYC, AVX2 and FMA) at commit a5fed0c, the
code before the compile-time work; record your own with ``--save`` before a change.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import struct
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import gymnasium as gym  # noqa: E402

import envs  # noqa: E402, F401  (registers the env)

STEPS = 300


class Hasher:
    """SHA-256 over a canonical byte form of observations, rewards and info values."""

    def __init__(self) -> None:
        self.h = hashlib.sha256()

    def add(self, value) -> None:
        h = self.h
        if isinstance(value, dict):
            h.update(b"{")
            for key in sorted(value):
                h.update(str(key).encode())
                self.add(value[key])
            h.update(b"}")
        elif isinstance(value, (list, tuple)):
            h.update(b"[")
            for item in value:
                self.add(item)
            h.update(b"]")
        elif isinstance(value, (bool, np.bool_)):
            h.update(b"T" if value else b"F")
        elif isinstance(value, (int, np.integer)):
            h.update(b"i" + struct.pack("<q", int(value)))
        elif isinstance(value, (float, np.floating)):
            h.update(b"f" + struct.pack("<d", float(value)))
        elif isinstance(value, np.ndarray):
            h.update(b"a" + str(value.dtype).encode() + str(value.shape).encode())
            h.update(np.ascontiguousarray(value).tobytes())
        elif value is None:
            h.update(b"N")
        else:
            h.update(b"s" + repr(value).encode())

    def hexdigest(self) -> str:
        return self.h.hexdigest()


def box_actions(seed: int, n: int = STEPS, width: int | None = None) -> np.ndarray:
    """A fixed sequence of Box actions: slow ramps, full pressure and random pumping."""
    rng = np.random.default_rng(seed)
    shape = (n,) if width is None else (n, width)
    a = rng.uniform(-1.0, 1.0, shape)
    ramp = np.linspace(-1.0, 1.0, n)
    a[: n // 4] = ramp[: n // 4].reshape(-1, *([1] * (a.ndim - 1)))  # a ramp
    a[n // 4 : n // 4 + 40] = 1.0  # lock
    return a.astype(np.float32)


def single(hasher: Hasher, steps: int = STEPS, seed: int = 0, action_seed: int = 1,
           valve: bool = False, **config) -> None:
    """``gym.make`` (the wrappers included), ``steps`` steps of fixed actions; reset
    (seeded ``seed + k``) whenever an episode ends."""
    env = gym.make("QuarterCarBraking-v0", **config)
    obs, info = env.reset(seed=seed)
    hasher.add(obs)
    hasher.add(info)
    if valve:
        actions = np.random.default_rng(action_seed).integers(0, 3, steps)
    else:
        actions = box_actions(action_seed, steps)
    resets = 0
    for k in range(steps):
        a = int(actions[k]) if valve else np.array([actions[k]], dtype=np.float32)
        obs, reward, terminated, truncated, info = env.step(a)
        hasher.add((obs, reward, terminated, truncated, info))
        if terminated or truncated:
            resets += 1
            obs, info = env.reset(seed=seed + resets)
            hasher.add((obs, info))
    env.close()


def case_model(name: str):
    def run(hasher: Hasher) -> None:
        single(hasher, friction_model=name, v0=(8.0, 20.0))
        single(hasher, friction_model=name, v0=30.0, theta=2.5, seed=5, action_seed=2)

    return run


def case_surfaces(name: str, presets: tuple[str, ...], profile: tuple):
    def run(hasher: Hasher) -> None:
        for j, surface in enumerate(presets):
            single(hasher, friction_model=name, surface=surface, v0=(8.0, 20.0), seed=j,
                   action_seed=10 + j, steps=200)
        single(hasher, friction_model=name, surface=list(presets), v0=(10.0, 20.0), seed=3)
        single(hasher, friction_model=name, surface=profile, v0=25.0, theta=1.5, seed=4)

    return run


def case_theta_profile(hasher: Hasher) -> None:
    for name in ("lugre_dynamic", "lugre_pseudo_static", "parameter_based"):
        single(hasher, friction_model=name, theta=[(0.0, 1.0), (12.0, 4.0), (25.0, 0.7)],
               v0=22.0)


def case_noise(hasher: Hasher) -> None:
    single(hasher, omega_noise=0.03, v0=(10.0, 20.0))
    single(hasher, friction_model="lugre_dynamic", omega_noise=0.03, v0=15.0,
           observer={"tau_mu": 0.05})
    single(hasher, friction_model="burckhardt", surface="snow", omega_noise=0.03, v0=12.0)


def case_hydraulic_valve(hasher: Hasher) -> None:
    single(hasher, actuator="hydraulic", action_mode="valve", valve=True, v0=(10.0, 20.0))
    single(hasher, friction_model="magic_formula", surface="wet", actuator="hydraulic",
           action_mode="valve", valve=True, v0=15.0, action_seed=3)
    single(hasher, friction_model="lugre_dynamic", actuator="hydraulic", v0=15.0)


def case_rate_truth(hasher: Hasher) -> None:
    single(hasher, action_mode="pressure_rate", v0=(10.0, 20.0))
    single(hasher, observation="truth", friction_model="parameter_based", v0=(10.0, 20.0),
           v_hat0_offset=10.0, omega_hat0_offset=31.0)


def case_general_path(hasher: Hasher) -> None:
    from envs.friction import LuGreDynamic, LuGrePseudoStatic
    from envs.friction.example_user_model import BurckhardtExample

    single(hasher, friction_model=LuGrePseudoStatic(alpha=0.8), v0=15.0)
    single(hasher, friction_model=LuGreDynamic(alpha=1.0), v0=15.0)
    single(hasher, friction_model=BurckhardtExample(), v0=15.0)


CARS = [
    {"theta": 1.0, "v0": 12.0},
    {"theta": 4.0, "v0": 15.0, "omega_noise": 0.03},
    {"theta": [(0.0, 1.0), (8.0, 3.0)], "v0": 10.0, "observer": {"tau_mu": 0.05}},
]


def case_vector(hasher: Hasher) -> None:
    for name in ("lugre_pseudo_static", "lugre_dynamic", "parameter_based"):
        env = gym.make_vec("QuarterCarBraking-v0", num_envs=3, cars=CARS, friction_model=name)
        obs, info = env.reset(seed=7)
        hasher.add((obs, info))
        actions = box_actions(20, STEPS, 3)
        for k in range(STEPS):
            hasher.add(env.step(actions[k].reshape(3, 1)))
        env.close()
    cars = [{"surface": "dry", "v0": 12.0}, {"surface": [(0.0, "wet"), (5.0, "ice")]},
            {"surface": "snow", "omega_noise": 0.03}]
    env = gym.make_vec("QuarterCarBraking-v0", num_envs=3, cars=cars,
                       friction_model="magic_formula", v0=14.0)
    obs, info = env.reset(seed=8)
    hasher.add((obs, info))
    actions = box_actions(21, STEPS, 3)
    for k in range(STEPS):
        hasher.add(env.step(actions[k].reshape(3, 1)))
    env.close()


def case_threaded(hasher: Hasher) -> None:
    env = gym.make_vec("QuarterCarBraking-v0", num_envs=5, num_threads=2,
                       friction_model="burckhardt", v0=(8.0, 20.0), theta=(1.0, 3.0))
    obs, info = env.reset(seed=9)
    hasher.add((obs, info))
    actions = box_actions(22, STEPS, 5)
    for k in range(STEPS):
        hasher.add(env.step(actions[k].reshape(5, 1)))
    env.close()


def case_sb3(hasher: Hasher) -> None:
    from agents import make_sb3_vec_env

    for name, extra in (("lugre_pseudo_static", {}), ("burckhardt", {"surface": "wet_asphalt"})):
        env = make_sb3_vec_env(num_envs=3, seed=11, cars=CARS, friction_model=name, **extra)
        hasher.add(env.reset())
        actions = box_actions(23, STEPS, 3)
        for k in range(STEPS):
            obs, rewards, dones, infos = env.step(actions[k].reshape(3, 1))
            hasher.add((obs, rewards, dones, infos))
        env.close()


def case_simulator(hasher: Hasher) -> None:
    from envs.simulator import Simulator

    for name in ("lugre_dynamic", "parameter_based", "magic_formula"):
        sim = Simulator(name, n=4, actuator_tau=0.002, actuator_delay=0.0065,
                        build_rate=2e5, dump_rate=3e5, omega_noise=0.02,
                        rng=np.random.default_rng(3))
        sim.reset(v0=[10.0, 20.0, 30.0, 5.0], theta=[1.0, 2.0, 4.0, 0.6])
        pressures = (box_actions(24, 400, 4).astype(np.float64) + 1.0) * 2000.0
        for k in range(400):
            sim.step(pressures[k])
            hasher.add((sim.plant, sim.obs))


def case_steady(hasher: Hasher) -> None:
    """``mu_steady`` and ``peak`` of every built-in model (the cfuncs the controllers and
    the oracles use), on a grid of slip, speed and road."""
    from envs.friction import FRICTION_MODELS, make_friction_model
    from envs.friction.example_user_model import BurckhardtExample

    slip = np.concatenate([np.linspace(-1.2, 1.2, 241), [0.0, 1e-9, 1.0 - 1e-7, 1.0]])
    for name in sorted(FRICTION_MODELS):
        model = make_friction_model(name)
        for v in (0.6, 5.0, 20.0, 40.0):
            for theta in (0.5, 1.0, 2.5, 4.0):
                hasher.add(model.mu_steady(slip, v, theta))
                hasher.add(model.peak(v, theta))
    hasher.add(BurckhardtExample().mu_steady(slip, 20.0, 1.0))


CASES = {
    "lugre_dynamic": case_model("lugre_dynamic"),
    "lugre_pseudo_static": case_model("lugre_pseudo_static"),
    "parameter_based": case_model("parameter_based"),
    "burckhardt": case_model("burckhardt"),
    "magic_formula": case_model("magic_formula"),
    "burckhardt_surfaces": case_surfaces(
        "burckhardt", ("dry_asphalt", "snow", "ice", "wet_cobblestone"),
        [(0.0, "dry_asphalt"), (10.0, "snow"), (20.0, "wet_asphalt")]),
    "magic_formula_surfaces": case_surfaces(
        "magic_formula", ("dry", "wet", "ice"), [(0.0, "wet"), (10.0, "ice"), (20.0, "dry")]),
    "theta_profile": case_theta_profile,
    "omega_noise": case_noise,
    "hydraulic_valve": case_hydraulic_valve,
    "rate_truth": case_rate_truth,
    "general_path": case_general_path,
    "vector": case_vector,
    "threaded": case_threaded,
    "sb3": case_sb3,
    "simulator": case_simulator,
    "steady": case_steady,
}


def fingerprints(names) -> dict[str, str]:
    out = {}
    for name in names:
        t0 = time.perf_counter()
        hasher = Hasher()
        CASES[name](hasher)
        out[name] = hasher.hexdigest()
        print(f"{name:24s} {out[name][:16]}  ({time.perf_counter() - t0:.1f} s)",
              file=sys.stderr, flush=True)
    return out


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--cases", nargs="+", choices=sorted(CASES), default=list(CASES))
    parser.add_argument("--save", type=Path, help="write the hashes to this JSON file")
    parser.add_argument("--check", type=Path, help="compare with the hashes of this file")
    args = parser.parse_args(argv)
    result = fingerprints(args.cases)
    print(json.dumps(result, indent=1))
    if args.save:
        args.save.write_text(json.dumps(result, indent=1) + "\n")
    if args.check:
        expected = json.loads(args.check.read_text())
        changed = [k for k in result if expected.get(k) != result[k]]
        for k in result:
            print(f"{k:24s} {'same' if k not in changed else 'CHANGED'}", file=sys.stderr)
        return 1 if changed else 0
    return 0


if __name__ == "__main__":
    sys.exit(main())
