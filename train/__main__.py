"""``python -m train {demo,evaluate,train,sweep,study,ship,paper,peak-estimator} ...``:
the project's experiment commands.

Each command checks its ``--out`` (``ship``: its ``--name``) and the installed extras
first (:mod:`train.cli`), before it imports the env (numba), torch or Ray: a non-empty
``--out`` is refused unless ``--overwrite`` (which removes that command's own outputs there
first; other files stay) or, for ``train`` and ``sweep``, ``--resume``; ``ship`` replaces
the shipped policy of its ``--name`` only with ``--overwrite``. Bad input is one line on
stderr and exit code 2; an interrupt (Ctrl-C) is one line and exit code 130, ``train``
having saved a checkpoint and named the command that continues from it.
"""

from __future__ import annotations

import argparse
import json
import shlex
import sys
from pathlib import Path

from . import ALGO_CLASSES
from .cli import (
    ACTION_MODE_NAMES,
    SUITE_NAMES,
    MissingExtraError,
    extra_message,
    extra_of,
    overwrite_help,
    prepare_out,
    require_extras,
    sweep_unstarted,
)
from .study import CHECKPOINTS, STUDY_BASELINES

PROG = "python -m train"
# The peak estimators argparse offers before the env is imported (tests/test_peak_table.py
# checks them against envs.peak_estimator.PEAK_ESTIMATORS).
PEAK_ESTIMATOR_NAMES = ("rls", "learned")


def build_parser() -> tuple[argparse.ArgumentParser, dict[str, argparse.ArgumentParser]]:
    """The command line parser and its sub-parsers by command."""
    parser = argparse.ArgumentParser(prog=PROG, allow_abbrev=False)
    sub = parser.add_subparsers(dest="command", required=True)
    ev = sub.add_parser("evaluate", help="evaluate policies on a scenario suite",
                        allow_abbrev=False)
    ev.add_argument("--policy", nargs="+", required=True,
                    help="controller names or paths of saved SB3 models")
    ev.add_argument("--suite", default="standard", choices=SUITE_NAMES)
    ev.add_argument("--out", type=Path, required=True,
                    help="output folder (refused when not empty, unless --overwrite)")
    ev.add_argument("--overwrite", action="store_true", help=overwrite_help("evaluate"))
    ev.add_argument("--seed", type=int, default=0)
    ev.add_argument("--no-plots", action="store_true")
    ev.add_argument("--videos", action="store_true",
                    help="write a real-time mp4 of every episode beside the traces")
    ev.add_argument("--action-mode", default="pressure", choices=ACTION_MODE_NAMES,
                    help="the env's action mode for every scenario (valve: on the "
                         "hydraulic modulator)")
    ev.add_argument("--torch-threads", type=int, default=1,
                    help="torch CPU threads of learned policies (default 1: fastest here)")
    ev.add_argument("--peak-estimator", default=None, choices=PEAK_ESTIMATOR_NAMES,
                    help="run every scenario with this peak estimator (config key "
                         "peak_estimator) and write its estimation table (estimation.md, "
                         "estimation.csv)")
    tr = sub.add_parser("train", help="train an SB3 agent on the batched core",
                        allow_abbrev=False)
    tr.add_argument("--algo", required=True, choices=list(ALGO_CLASSES))
    tr.add_argument("--config", type=Path, help="hyperparameter YAML (default: "
                    "train/hyperparams/<algo>.yml, the shipped setup)")
    tr.add_argument("--env-kwargs", nargs="*", default=[], metavar="KEY=VALUE")
    tr.add_argument("--models", nargs="+", help="friction models to train on (default: all)")
    tr.add_argument("--hold-out-surfaces", nargs="+", default=[], metavar="PRESET",
                    help="surface presets not trained on (changes use the nearest kept one)")
    tr.add_argument("--seed", type=int, default=0)
    tr.add_argument("--timesteps", type=int, required=True)
    tr.add_argument("--out", type=Path, required=True,
                    help="run folder (refused when not empty, unless --resume or --overwrite)")
    tr.add_argument("--resume", type=Path,
                    help="continue from this checkpoint .zip, or from the newest complete "
                         "checkpoint of this run folder")
    tr.add_argument("--overwrite", action="store_true", help=overwrite_help("train"))
    tr.add_argument("--checkpoint-freq", type=int, default=100_000)
    tr.add_argument("--eval-freq", type=int, default=100_000,
                    help="steps between periodic evaluations, which keep the best model "
                         "in best/best_model.zip (default 100000)")
    tr.add_argument("--torch-threads", type=int, default=1,
                    help="torch CPU threads (default 1: fastest here, and reproducible)")
    sw = sub.add_parser("sweep", help="a sweep of trainings on Ray Tune (seeds, algorithms, "
                        "held-out models, env kwargs, hyperparameters)", allow_abbrev=False)
    sw.add_argument("--config", type=Path,
                    help="sweep YAML (train/sweeps/*.yml); optional with --resume")
    sw.add_argument("--out", type=Path, required=True,
                    help="sweep folder: every file goes here (refused when not empty, unless "
                         "--resume or --overwrite); on a cluster, a path every machine sees")
    sw.add_argument("--overwrite", action="store_true", help=overwrite_help("sweep"))
    sw.add_argument("--address", help="join this Ray cluster (HOST:PORT or auto) instead of "
                    "starting Ray inside the command (docs/cluster.md)")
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
    st = sub.add_parser("study", help="evaluate several training runs of one setup (seeds) "
                        "against the baselines", allow_abbrev=False)
    runs = st.add_mutually_exclusive_group(required=True)
    runs.add_argument("--runs", nargs="+", type=Path, help="training run folders")
    runs.add_argument("--sweep", type=Path, help="a sweep folder (python -m train sweep)")
    st.add_argument("--sweep-config",
                    help="the sweep's configuration to study (c0, ...; default: its only one)")
    st.add_argument("--out", type=Path, required=True,
                    help="output folder (refused when not empty, unless --overwrite)")
    st.add_argument("--overwrite", action="store_true", help=overwrite_help("study"))
    st.add_argument("--checkpoint", default="final", choices=sorted(CHECKPOINTS),
                    help="the model of each run: " + " or ".join(
                        f"{k} ({v})" for k, v in CHECKPOINTS.items()) + "; default final")
    st.add_argument("--suite", default="standard", choices=SUITE_NAMES)
    st.add_argument("--baselines", nargs="*", default=list(STUDY_BASELINES),
                    metavar="CONTROLLER", help="controllers evaluated beside the runs "
                    f"(default: {' '.join(STUDY_BASELINES)})")
    sh = sub.add_parser("ship", help="ship a trained model as a package policy, with its card",
                        allow_abbrev=False)
    sh.add_argument("model", type=Path, help="the model's .zip (in its run folder)")
    sh.add_argument("--name", required=True, help="the shipped policy's name")
    sh.add_argument("--command", dest="training_command", metavar="COMMAND", required=True,
                    help="the command that trained it (written on the card)")
    sh.add_argument("--overwrite", action="store_true",
                    help="replace the shipped policy of that name (its .zip and .json)")
    de = sub.add_parser("demo", help="train a small PPO policy and compare it with the "
                        "baselines (the main job)", allow_abbrev=False)
    de.add_argument("--timesteps", type=int, default=400_000)
    de.add_argument("--pretrained", action="store_true",
                    help="skip training: evaluate the shipped policy and the baselines")
    de.add_argument("--suite", default="demo", choices=SUITE_NAMES)
    de.add_argument("--seed", type=int, default=0)
    de.add_argument("--out", type=Path, default=Path("runs/demo"),
                    help="output folder (default runs/demo; refused when not empty, unless "
                         "--overwrite)")
    de.add_argument("--overwrite", action="store_true", help=overwrite_help("demo"))
    pa = sub.add_parser("paper", help="reproduce the seed paper's observer simulations",
                        allow_abbrev=False)
    pa.add_argument("--out", type=Path, required=True,
                    help="output folder (refused when not empty, unless --overwrite)")
    pa.add_argument("--overwrite", action="store_true", help=overwrite_help("paper"))
    pa.add_argument("--quick", action="store_true", help="one model, theta = 1, 1 s")
    pa.add_argument("--seed", type=int, default=0, help="seed of the noisy run")
    pa.add_argument("--models", nargs="+", help="friction models (default: the seed's three)")
    pe = sub.add_parser("peak-estimator", help="train the learned peak estimator's network "
                        "on randomised roads (envs/peak_weights/)", allow_abbrev=False)
    pe.add_argument("--out", type=Path, required=True,
                    help="output folder (refused when not empty, unless --overwrite)")
    pe.add_argument("--overwrite", action="store_true", help=overwrite_help("peak-estimator"))
    pe.add_argument("--held-out", action="store_true",
                    help="train without Burckhardt's dry_cobblestone and snow and without "
                         "magic_formula, and score it on them")
    pe.add_argument("--stops", type=int, default=1000, help="stops of data (default 1000)")
    pe.add_argument("--steps", type=int, default=4000, help="Adam steps (default 4000)")
    pe.add_argument("--seed", type=int, default=0, help="seed of the data and the training")
    return parser, dict(sub.choices)


def first_checks(args) -> None:
    """The checks every command makes before anything else: its ``--out``
    (:func:`train.cli.prepare_out`; ``ship``: its ``--name``, :func:`train.ship.check_name`)
    and the extras it needs."""
    if args.command == "ship":
        from .ship import check_name

        check_name(args.name, args.overwrite)
    elif args.command == "train":
        prepare_out(args.out, "train", overwrite=args.overwrite,
                    resume=args.resume is not None, resume_hint="--resume CKPT to continue a run")
    elif args.command == "sweep":
        unstarted = not args.resume and sweep_unstarted(args.out)
        prepare_out(args.out, "sweep", overwrite=args.overwrite or unstarted,
                    resume=args.resume, resume_hint="--resume to continue its sweep")
    else:
        prepare_out(args.out, args.command, overwrite=args.overwrite)
    what = f"{PROG} {args.command}"
    if args.command == "paper":
        require_extras("rl", what=what, modules=("tqdm",))
        return
    require_extras("rl", what=what)
    if args.command == "sweep":
        require_extras("sweep", what=what)
    if args.command == "train" and args.algo == "recurrent_ppo":
        require_extras("recurrent", what=f"{what} --algo recurrent_ppo")


def run(args) -> int:
    """Run the parsed command; its exit code."""
    if args.command == "demo":
        from .demo import demo

        demo(args.out, timesteps=args.timesteps, pretrained=args.pretrained,
             suite=args.suite, seed=args.seed, overwrite=args.overwrite)
    elif args.command == "paper":
        from .paper import MODELS, reproduce

        reproduce(args.out, quick=args.quick, seed=args.seed, models=args.models or MODELS,
                  overwrite=args.overwrite)
    elif args.command == "sweep":
        from .sweep import sweep

        records = sweep(args.config, args.out, address=args.address,
                        cpus_per_trial=args.cpus_per_trial, max_concurrent=args.max_concurrent,
                        max_failures=args.max_failures, resume=args.resume,
                        verbose=args.verbose, overwrite=args.overwrite)
        if any(r["status"] != "finished" for r in records):
            return 1
    elif args.command == "study":
        from .study import study
        from .sweep_report import sweep_runs

        runs = args.runs or sweep_runs(args.sweep, args.sweep_config)
        study(runs, args.out, args.checkpoint, args.suite, args.baselines, args.overwrite)
    elif args.command == "ship":
        from .ship import ship

        card = ship(args.model, args.name, args.training_command, args.overwrite)
        print(json.dumps(card["standard_suite"], indent=2))
    elif args.command == "evaluate":
        from .evaluate import evaluate

        evaluate(args.policy, args.suite, args.out, seed=args.seed, plots=not args.no_plots,
                 videos=args.videos, action_mode=args.action_mode,
                 torch_threads=args.torch_threads, overwrite=args.overwrite,
                 env_kwargs=({"peak_estimator": args.peak_estimator}
                             if args.peak_estimator else None))
    elif args.command == "peak-estimator":
        from .peak_training import train_peak_estimator

        path = train_peak_estimator(args.out, held_out=args.held_out, stops=args.stops,
                                    seed=args.seed, steps=args.steps)
        print(f"saved {path}")
    else:
        from .train import TRAINING_MODELS, parse_env_kwargs, train

        path = train(args.algo, args.seed, args.timesteps, args.out, config=args.config,
                     env_kwargs=parse_env_kwargs(args.env_kwargs),
                     models=args.models or TRAINING_MODELS, resume=args.resume,
                     checkpoint_freq=args.checkpoint_freq, eval_freq=args.eval_freq,
                     torch_threads=args.torch_threads, overwrite=args.overwrite,
                     held_out=tuple(args.hold_out_surfaces))
        print(f"saved {path}")
    return 0


def train_command(args, defaults: argparse.ArgumentParser, resume: Path) -> str:
    """The ``python -m train train`` command line of ``args`` that resumes from
    ``resume``: the options given (those at their default left out), ``--resume``
    instead of ``--overwrite``."""
    words = ["python", "-m", "train", "train", "--algo", args.algo, "--seed", str(args.seed),
             "--timesteps", str(args.timesteps), "--out", str(args.out)]
    if args.config is not None:
        words += ["--config", str(args.config)]
    for flag, dest in (("--env-kwargs", "env_kwargs"), ("--models", "models"),
                       ("--hold-out-surfaces", "hold_out_surfaces")):
        if getattr(args, dest):
            words += [flag, *getattr(args, dest)]
    for flag, dest in (("--checkpoint-freq", "checkpoint_freq"), ("--eval-freq", "eval_freq"),
                       ("--torch-threads", "torch_threads")):
        if getattr(args, dest) != defaults.get_default(dest):
            words += [flag, str(getattr(args, dest))]
    return shlex.join([*words, "--resume", str(resume)])


def interrupted(args, parsers: dict, err: KeyboardInterrupt) -> str:
    """The one line an interrupt prints: what was saved and how to go on."""
    checkpoint, steps = getattr(err, "checkpoint", None), getattr(err, "steps", 0)
    if args.command in ("train", "demo") and checkpoint is not None:
        if args.command == "train":
            again = train_command(args, parsers["train"], checkpoint)
            return (f"interrupted at step {steps:,}: saved {checkpoint}; continue with: "
                    f"{again}")
        from .demo import demo_training_command

        again = demo_training_command(args.out, args.timesteps, args.seed, checkpoint)
        return (f"interrupted at step {steps:,} of the demo's training: saved {checkpoint}; "
                f"continue its training with: {again}")
    if args.command in ("train", "demo"):
        return "interrupted before training began: nothing to resume"
    if args.command == "sweep":
        return (f"interrupted: continue the sweep with: {PROG} sweep --out "
                f"{shlex.quote(str(args.out))} --resume")
    if args.command == "peak-estimator":
        return (f"interrupted: {args.out}/data.npz holds the collected data once its "
                "collection has finished")
    if args.command in ("evaluate", "study"):
        return f"interrupted: {args.out}/results.csv holds the episodes finished so far"
    if args.command == "ship":
        return (f"interrupted: {args.name!r} is shipped only once its evaluation has "
                "finished and its card is written")
    return f"interrupted: {args.out} holds the scenarios finished so far"


def main(argv=None) -> int:
    parser, parsers = build_parser()
    args = parser.parse_args(argv)
    if args.command == "study" and args.sweep_config is not None and args.sweep is None:
        parsers["study"].error("--sweep-config needs --sweep")
    try:
        first_checks(args)
        return run(args)
    except MissingExtraError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    except ModuleNotFoundError as err:
        extra = extra_of(err.name)
        if extra is None:
            raise
        print(f"error: {extra_message(extra, err.name, f'{PROG} {args.command}')}",
              file=sys.stderr)
        return 2
    except KeyboardInterrupt as err:
        print(interrupted(args, parsers, err), file=sys.stderr)
        return 130
    except (ValueError, TypeError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
