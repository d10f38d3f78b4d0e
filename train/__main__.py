"""``python -m train {demo,evaluate,train,sweep,paper} ...``: the project's experiment commands."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from envs.actions import ACTION_MODES

from . import ALGO_CLASSES
from .scenarios import SUITES


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m train")
    sub = parser.add_subparsers(dest="command", required=True)
    ev = sub.add_parser("evaluate", help="evaluate policies on a scenario suite")
    ev.add_argument("--policy", nargs="+", required=True,
                    help="controller names or paths of saved SB3 models")
    ev.add_argument("--suite", default="standard", choices=sorted(SUITES))
    ev.add_argument("--out", type=Path, required=True, help="output folder")
    ev.add_argument("--seed", type=int, default=0)
    ev.add_argument("--no-plots", action="store_true")
    ev.add_argument("--videos", action="store_true",
                    help="write a real-time mp4 of every episode beside the traces")
    ev.add_argument("--action-mode", default="pressure", choices=list(ACTION_MODES),
                    help="the env's action mode for every scenario (valve: on the "
                         "hydraulic modulator)")
    ev.add_argument("--torch-threads", type=int, default=1,
                    help="torch CPU threads of learned policies (default 1: fastest here)")
    tr = sub.add_parser("train", help="train an SB3 agent on the batched core")
    tr.add_argument("--algo", required=True, choices=list(ALGO_CLASSES))
    tr.add_argument("--config", type=Path, help="hyperparameter YAML (default: shipped)")
    tr.add_argument("--env-kwargs", nargs="*", default=[], metavar="KEY=VALUE")
    tr.add_argument("--models", nargs="+", help="friction models to train on (default: all)")
    tr.add_argument("--hold-out-surfaces", nargs="+", default=[], metavar="PRESET",
                    help="surface presets not trained on (changes use the nearest kept one)")
    tr.add_argument("--seed", type=int, default=0)
    tr.add_argument("--timesteps", type=int, required=True)
    tr.add_argument("--out", type=Path, required=True)
    tr.add_argument("--resume", type=Path, help="checkpoint .zip to continue from")
    tr.add_argument("--overwrite", action="store_true",
                    help="replace the run files of an earlier run in a non-empty --out")
    tr.add_argument("--checkpoint-freq", type=int, default=100_000)
    tr.add_argument("--eval-freq", type=int, default=100_000)
    tr.add_argument("--torch-threads", type=int, default=1,
                    help="torch CPU threads (default 1: fastest here, and reproducible)")
    sw = sub.add_parser("sweep", help="a sweep of trainings on Ray Tune (seeds, algorithms, "
                        "held-out models, env kwargs, hyperparameters)")
    sw.add_argument("--config", type=Path,
                    help="sweep YAML (train/sweeps/*.yml); optional with --resume")
    sw.add_argument("--out", type=Path, required=True, help="sweep folder: every file goes here")
    sw.add_argument("--address", help="join this Ray cluster (HOST:PORT or auto) instead of "
                    "starting Ray inside the command")
    sw.add_argument("--cpus-per-trial", type=int, default=1,
                    help="CPUs reserved per trial, also its torch threads (default 1)")
    sw.add_argument("--max-concurrent", type=int,
                    help="trials at once (default: as many as the CPUs allow)")
    sw.add_argument("--max-failures", type=int, default=1,
                    help="retries of a crashed trial, from its newest checkpoint (default 1)")
    sw.add_argument("--resume", action="store_true",
                    help="continue the sweep in --out (with its first --max-concurrent and "
                    "--max-failures); finished trials are not run again")
    sw.add_argument("--verbose", action="store_true",
                    help="show Ray's own status tables and log messages too")
    de = sub.add_parser("demo", help="train a small PPO policy and compare it with the "
                        "baselines (the main job)")
    de.add_argument("--timesteps", type=int, default=400_000)
    de.add_argument("--pretrained", action="store_true",
                    help="skip training: evaluate the shipped policy and the baselines")
    de.add_argument("--suite", default="demo", choices=sorted(SUITES))
    de.add_argument("--seed", type=int, default=0)
    de.add_argument("--out", type=Path, default=Path("runs/demo"))
    pa = sub.add_parser("paper", help="reproduce the seed paper's observer simulations")
    pa.add_argument("--out", type=Path, required=True, help="output folder")
    pa.add_argument("--quick", action="store_true", help="one model, theta = 1, 1 s")
    pa.add_argument("--seed", type=int, default=0, help="seed of the noisy run")
    pa.add_argument("--models", nargs="+", help="friction models (default: the seed's three)")
    args = parser.parse_args(argv)
    try:
        if args.command == "demo":
            from .demo import demo

            demo(args.out, timesteps=args.timesteps, pretrained=args.pretrained,
                 suite=args.suite, seed=args.seed)
        elif args.command == "paper":
            from .paper import MODELS, reproduce

            reproduce(args.out, quick=args.quick, seed=args.seed, models=args.models or MODELS)
        elif args.command == "sweep":
            from .sweep import sweep

            records = sweep(args.config, args.out, address=args.address,
                            cpus_per_trial=args.cpus_per_trial,
                            max_concurrent=args.max_concurrent,
                            max_failures=args.max_failures, resume=args.resume,
                            verbose=args.verbose)
            if any(r["status"] != "finished" for r in records):
                return 1
        elif args.command == "evaluate":
            from .evaluate import evaluate

            evaluate(args.policy, args.suite, args.out, seed=args.seed,
                     plots=not args.no_plots, videos=args.videos,
                     action_mode=args.action_mode, torch_threads=args.torch_threads)
        else:
            from .train import TRAINING_MODELS, parse_env_kwargs, train

            path = train(args.algo, args.seed, args.timesteps, args.out, config=args.config,
                         env_kwargs=parse_env_kwargs(args.env_kwargs),
                         models=args.models or TRAINING_MODELS, resume=args.resume,
                         checkpoint_freq=args.checkpoint_freq, eval_freq=args.eval_freq,
                         torch_threads=args.torch_threads, overwrite=args.overwrite,
                         held_out=tuple(args.hold_out_surfaces))
            print(f"saved {path}")
    except (ValueError, TypeError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
