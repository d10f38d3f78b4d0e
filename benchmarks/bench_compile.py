"""Compilation on first use: the time to a first step on an empty numba cache and on a
warm one, each in a fresh interpreter.

    python benchmarks/bench_compile.py [--repeats 2] [--before PATH] [--json FILE]

(a) ``cold``: import, then ``gym.make("QuarterCarBraking-v0")`` + ``reset`` + one
``step`` of the default model (``lugre_pseudo_static``), numba's cache empty (a fresh
temporary ``NUMBA_CACHE_DIR``); (b) ``all``: the same for each of the five built-in
models in turn, one interpreter, cache empty; (c) ``warm``: (a) again on the cache (a)
left. Every figure is a fresh subprocess; each is measured ``--repeats`` times (the
machine is shared: see docs/benchmarks.md). ``--before PATH``: also measure the checkout
at PATH (``git worktree add /tmp/before <commit>``), interleaved, so that both are timed
under the same load. The lines of the env's compile message on stderr are counted.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
MODELS = ("lugre_dynamic", "lugre_pseudo_static", "parameter_based", "burckhardt",
          "magic_formula")
TARGETS = {"cold": 20.0, "all": 60.0, "warm": 2.0}  # [s] on a quiet 2-core machine
# The figures before the compile-time work (commit a5fed0c), from the issue that set the
# targets (a quiet 2-core machine): measure them again with --before.
BEFORE = {"cold": 80.3, "all": 365.0, "warm": 5.5}

CHILD = r"""
import json, sys, time
t0 = time.perf_counter()
import gymnasium as gym
import envs
t_import = time.perf_counter() - t0
out = {"import": t_import, "models": {}}
for name in sys.argv[1:]:
    t = time.perf_counter()
    env = gym.make("QuarterCarBraking-v0", friction_model=name)
    env.reset(seed=0)
    env.step(env.action_space.sample())
    out["models"][name] = time.perf_counter() - t
    env.close()
out["total"] = time.perf_counter() - t0
print(json.dumps(out))
"""


def run_child(root: Path, cache: str, models) -> dict:
    """One fresh interpreter in ``root`` on numba cache ``cache``; its timings, the wall
    time of the whole process and the compile-message lines of its stderr."""
    env = dict(os.environ, NUMBA_CACHE_DIR=cache, PYTHONPATH=str(root))
    t = time.perf_counter()
    proc = subprocess.run([sys.executable, "-c", CHILD, *models], cwd=root, env=env,
                          capture_output=True, text=True, check=False)
    wall = time.perf_counter() - t
    if proc.returncode != 0:
        raise RuntimeError(f"the child in {root} failed:\n{proc.stderr[-3000:]}")
    out = json.loads(proc.stdout.strip().splitlines()[-1])
    out["wall"] = wall
    out["messages"] = [line for line in proc.stderr.splitlines() if "compiling" in line]
    return out


def measure(root: Path) -> dict:
    """(a), (c) and (b) once for the checkout at ``root``."""
    with tempfile.TemporaryDirectory(prefix="nbcache-") as cache:
        cold = run_child(root, cache, ["lugre_pseudo_static"])
        warm = run_child(root, cache, ["lugre_pseudo_static"])
    with tempfile.TemporaryDirectory(prefix="nbcache-") as cache:
        every = run_child(root, cache, MODELS)
    return {"cold": cold, "warm": warm, "all": every}


def load() -> str:
    try:
        return Path("/proc/loadavg").read_text().split()[0]
    except OSError:
        return "?"


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeats", type=int, default=2)
    parser.add_argument("--before", type=Path, help="a checkout of the code before")
    parser.add_argument("--json", type=Path, help="also write every run's figures here")
    args = parser.parse_args(argv)
    roots = {"after": ROOT}
    if args.before is not None:
        roots = {"before": args.before.resolve(), "after": ROOT}
    runs: dict[str, list] = {k: [] for k in roots}
    for r in range(args.repeats):
        for label, root in roots.items():
            start = load()
            print(f"[run {r + 1}/{args.repeats}] {label} ({root}); load average {start}",
                  file=sys.stderr, flush=True)
            result = measure(root)
            result["load"] = start
            runs[label].append(result)
            for key in ("cold", "warm", "all"):
                res = result[key]
                print(f"  {key:5s} {res['total']:7.1f} s (import {res['import']:.1f} s; "
                      f"{len(res['messages'])} compile messages)", file=sys.stderr, flush=True)
    rows = [
        ("cold: import + make + reset + step, default model", "cold", "total", "cold"),
        ("cold: make + reset + step alone", "cold", "step", None),
        ("cold: import + all five models, one interpreter", "all", "total", "all"),
        ("warm: import + make + reset + step, default model", "warm", "total", None),
        ("warm: make + reset + step alone", "warm", "step", "warm"),
    ]
    print(f"{'figure [s]':52s} " + " ".join(f"{k + ' (runs)':>18s}" for k in roots) + "  target")
    for label, key, part, target in rows:
        cells = []
        for name in roots:
            values = [res[key]["total"] if part == "total" else sum(res[key]["models"].values())
                      for res in runs[name]]
            cells.append(" / ".join(f"{x:.1f}" for x in values))
        goal = f"  <= {TARGETS[target]:.0f}" if target else ""
        print(f"{label:52s} " + " ".join(f"{c:>18s}" for c in cells) + goal)
    for name in roots:
        last = runs[name][-1]
        print(f"{name}: load averages at the runs' starts "
              + ", ".join(res["load"] for res in runs[name]))
        print(f"{name}, per model (last run, all five): "
              + ", ".join(f"{m} {t:.1f} s" for m, t in last["all"]["models"].items()))
        print(f"{name}, compile messages (last run): cold {last['cold']['messages']}; "
              f"warm {last['warm']['messages']}")
    if "before" not in roots:
        print(f"before (a5fed0c, the issue's figures on a quiet 2-core machine): cold "
              f"{BEFORE['cold']} s, all five {BEFORE['all']} s, warm {BEFORE['warm']} s")
    if args.json:
        args.json.write_text(json.dumps(runs, indent=1) + "\n")


if __name__ == "__main__":
    main()
