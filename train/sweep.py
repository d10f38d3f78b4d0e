"""Sweeps on Ray Tune: seeds x algorithms x held-out models x env kwargs x hyperparameters.

    python -m train sweep --config train/sweeps/seeds.yml --out runs/sweep
        [--address HOST:PORT | auto] [--cpus-per-trial 1] [--max-concurrent N]
        [--max-failures 1] [--resume | --overwrite] [--verbose]

Each trial is one :func:`train.train.train` run in ``OUT/runs/<trial>/`` (run.json,
checkpoints, TensorBoard logs, final model), evaluated at its end with
:func:`train.evaluate.evaluate` on the sweep's suite into ``OUT/runs/<trial>/validation/``;
its metric is the mean distance ratio over the suite's episodes. The trial's phase
messages go to ``OUT/trials/<trial>.log``, its record to ``OUT/trials/<trial>.json``.
The sweep writes ``OUT/sweep.csv`` and ``OUT/sweep.md`` (:mod:`train.sweep_report`) as
trials finish, and keeps a copy of its sweep file in ``OUT/sweep.yml`` and the command
that started it in ``OUT/sweep.json``. A non-empty ``OUT`` is refused unless ``resume``
or ``overwrite``, which first removes an earlier sweep's files and folders there (other
files stay).

Without ``address`` Ray starts inside the command (dashboard off) with its session files
under ``OUT/ray/tmp``; with one, the command joins that cluster, whose machines must all
see ``OUT`` (a shared filesystem) and have the project installed (docs/cluster.md). Ray
Tune's experiment state lives in ``OUT/ray/tune``. A trial that crashes is retried
(``max_failures``) from the newest checkpoint in its run folder; ``resume`` continues a
sweep whose driver stopped, without redoing the trials that have a record, with the
``max_concurrent`` and ``max_failures`` it started with (Ray Tune keeps them with the
experiment). The console shows one line per finished trial and a bar counting running,
finished and failed trials; Ray's own tables only with ``verbose``.

Ray is imported only when a sweep runs (``pip install "abs-smo-gym[sweep]"``).
"""

from __future__ import annotations

import contextlib
import functools
import hashlib
import json
import logging
import os
import platform
import secrets
import shutil
import sys
import tempfile
import time
import traceback
from importlib.metadata import version
from pathlib import Path

import numpy as np
import yaml

from . import progress
from .checkpoints import complete_model, latest_checkpoint
from .cli import prepare_out, sweep_unstarted
from .sweep_config import (
    TRIAL_INDEX,
    SweepSpec,
    grid_trials,
    load_sweep,
    parse_sweep,
    search_trial,
    trial_hyperparams,
)
from .sweep_report import read_record, read_records, write_record, write_tables

EXPERIMENT = "tune"  # Ray Tune's experiment folder: OUT/ray/tune
METRIC = "distance_ratio"
# the longest socket path Ray makes in its temp dir:
# <temp>/session_<yyyy-mm-dd_hh-mm-ss_ffffff>_<pid>/sockets/plasma_store.<n>
_SOCKET_TAIL = len("/session_2026-01-01_00-00-00_000000_4194304/sockets/plasma_store.99")
_SOCKET_MAX = 107  # AF_UNIX path limit on Linux, terminating zero excluded


# ---------------------------------------------------------------- the trial (a Ray worker)

@functools.lru_cache(maxsize=4)
def _spec(sweep_json: str) -> SweepSpec:
    return parse_sweep(json.loads(sweep_json))


def trial_of(config: dict, sweep_raw: dict) -> dict:
    """The trial dict of a Tune config: a grid point as is, or a sampled configuration
    with its repeat index (the seed)."""
    if "trial" in config:
        return config["trial"]
    spec = _spec(json.dumps(sweep_raw, sort_keys=True))
    return search_trial(spec, config["search"], config.get(TRIAL_INDEX, 0))


class TrialName:
    """Tune's trial name and folder name: the sweep's trial name (``c0_s1``)."""

    def __init__(self, sweep_raw: dict):
        self.sweep_raw = sweep_raw

    def __call__(self, trial) -> str:
        return trial_of(trial.config, self.sweep_raw)["name"]


def _train_run(trial: dict, out: Path, torch_threads: int) -> str:
    """Train (or continue) the trial's run folder; says what it did."""
    from envs import ENV_ID

    from .train import OFF_POLICY, train

    run_dir = out / "runs" / trial["name"]
    if (run_dir / "timing.json").is_file() and complete_model(run_dir / "final_model.zip"):
        return "training had finished"
    config = out / "trials" / f"{trial['name']}.yml"
    config.write_text(yaml.safe_dump({ENV_ID: trial_hyperparams(trial)}, sort_keys=False))
    checkpoint = latest_checkpoint(run_dir, replay_buffer=trial["algo"] in OFF_POLICY)
    if checkpoint is not None:
        print(f"resuming from {checkpoint.relative_to(out)}", flush=True)
    train(trial["algo"], trial["seed"], trial["timesteps"], run_dir, config=config,
          env_kwargs=trial["env_kwargs"], models=trial["models"], resume=checkpoint,
          checkpoint_freq=trial["checkpoint_freq"], eval_freq=trial["eval_freq"],
          torch_threads=torch_threads, overwrite=checkpoint is None)
    return "trained" if checkpoint is None else f"resumed from {checkpoint.relative_to(out)}"


def run_trial(config: dict, runtime: dict) -> None:
    """Tune's function trainable: train and evaluate one trial, or report the record a
    previous attempt or driver left (a finished trial is never run twice)."""
    from ray import tune

    out = Path(runtime["out"])
    trial = trial_of(config, runtime["sweep"])
    record = read_record(out, trial["name"])
    if record is not None and record["status"] == "finished":
        tune.report({METRIC: record[METRIC], "wall_s": record["wall_s"], "earlier": True})
        return
    (out / "trials").mkdir(parents=True, exist_ok=True)
    start, started = time.perf_counter(), time.time()
    with open(out / "trials" / f"{trial['name']}.log", "a") as log, \
            contextlib.redirect_stdout(log), contextlib.redirect_stderr(log):
        print(f"=== {time.strftime('%Y-%m-%d %H:%M:%S')} trial {trial['name']}: "
              f"{trial['settings']}, seed {trial['seed']}; pid {os.getpid()}", flush=True)
        try:
            done = _train_run(trial, out, runtime["torch_threads"])
            from .evaluate import evaluate

            final = out / "runs" / trial["name"] / "final_model.zip"
            rows = evaluate([str(final)], trial["suite"],
                            out / "runs" / trial["name"] / "validation", plots=False,
                            overwrite=True)  # a retried trial's own earlier files
        except BaseException:
            traceback.print_exc()
            raise
    ratio = float(np.mean([r["distance_ratio"] for r in rows]))
    wall = time.perf_counter() - start
    write_record(out, {**trial, "status": "finished", METRIC: ratio, "wall_s": wall,
                       "episodes": len(rows), "how": done, "started": started,
                       "ended": time.time(), "node": platform.node()})
    tune.report({METRIC: ratio, "wall_s": wall, "earlier": False})


# ---------------------------------------------------------------- the driver

def _progress_callback(out: Path, total: int, header: str, best_first: bool, sweep_raw: dict):
    """The driver's Tune callback: one line per finished, retried or failed trial, a bar
    of the running, finished, failed and waiting trials, and the tables rewritten as
    trials end. Tune pickles it with the experiment; the bar is made anew at setup."""
    from ray.tune import Callback
    from tqdm import tqdm

    class SweepProgress(Callback):
        def __init__(self):
            self.out, self.total, self.header = out, total, header
            self.best_first, self.sweep_raw, self.bar = best_first, sweep_raw, None

        def __getstate__(self):
            return {**self.__dict__, "bar": None}

        def setup(self, **info):
            self.bar = progress.bar(self.total, "sweep", "trial")

        def _name(self, trial) -> str:
            return trial_of(trial.config, self.sweep_raw)["name"]

        def _say(self, message: str) -> None:
            with tqdm.external_write_mode(file=sys.stderr):
                progress.say(message)

        def _tables(self) -> None:
            write_tables(self.out, read_records(self.out), self.header, self.best_first)

        def on_step_end(self, iteration, trials, **info):
            counts = {s: sum(t.status == s for t in trials)
                      for s in ("RUNNING", "PENDING", "TERMINATED", "ERROR")}
            text = (f"running {counts['RUNNING']}, finished {counts['TERMINATED']}, failed "
                    f"{counts['ERROR']}, waiting {counts['PENDING']}")
            done = counts["TERMINATED"] + counts["ERROR"]
            if self.bar is not None and (self.bar.n != done or self.bar.postfix != text):
                self.bar.n = done
                self.bar.set_postfix_str(text)

        def on_trial_complete(self, iteration, trials, trial, **info):
            result, name = trial.last_result or {}, self._name(trial)
            if result.get("earlier"):
                self._say(f"{name} had finished before: distance ratio {result[METRIC]:.3f}")
            else:
                done = sum(t.status == "TERMINATED" for t in trials) + 1
                self._say(f"{name} finished ({done} of {self.total}): distance ratio "
                          f"{result[METRIC]:.3f}, {result['wall_s']:.1f} s")
            self._tables()

        def on_trial_recover(self, iteration, trials, trial, **info):
            name = self._name(trial)
            self._say(f"{name} crashed ({_error_line(trial)}); retry {trial.num_failures} of "
                      f"{trial.max_failures}, from its newest checkpoint; log: trials/{name}.log")

        def on_trial_error(self, iteration, trials, trial, **info):
            name, error = self._name(trial), _error_line(trial)
            record = read_record(self.out, name)
            if record is None or record["status"] != "finished":
                write_record(self.out, {**trial_of(trial.config, self.sweep_raw),
                                        "status": "failed", METRIC: None, "wall_s": None,
                                        "error": error})
            self._say(f"{name} failed ({error}); log: trials/{name}.log")
            self._tables()

        def on_experiment_end(self, trials, **info):
            if self.bar is not None:
                self.on_step_end(0, trials)
                self.bar.close()

    return SweepProgress()


def _error_line(trial) -> str:
    """The last line of a trial's error (its exception), up to its first sentence's end."""
    path = trial.error_file
    if path and Path(path).is_file():
        lines = [ln.strip() for ln in Path(path).read_text().splitlines() if ln.strip()]
        if lines:
            line = lines[-1]
            return line[: line.find(". ") + 1] if ". " in line[:-2] else line[:200]
    return "no error message"


@contextlib.contextmanager
def _environment(values: dict):
    """Set environment variables for the block (Ray reads its settings from them)."""
    saved = {k: os.environ.get(k) for k in values}
    os.environ.update(values)
    try:
        yield
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def _has_auth_token() -> bool:
    return bool(os.environ.get("RAY_AUTH_TOKEN") or os.environ.get("RAY_AUTH_TOKEN_PATH")
                or (Path.home() / ".ray" / "auth_token").is_file())


def ray_environment(embedded: bool, verbose: bool) -> dict:
    """The environment variables a sweep runs Ray under: no usage statistics; quiet
    (the old console output at verbosity 0, no trial tracebacks on the console) unless
    ``verbose``; for the embedded instance without a token of the user's, a fresh token
    held in the environment only (Ray would otherwise write ``~/.ray/auth_token``)."""
    env = {"RAY_USAGE_STATS_ENABLED": "0"}
    if not verbose:
        env |= {"RAY_AIR_NEW_OUTPUT": "0", "TUNE_PRINT_ALL_TRIAL_ERRORS": "0"}
    if embedded and not _has_auth_token() and os.environ.get("RAY_AUTH_MODE") != "disabled":
        env["RAY_AUTH_TOKEN"] = secrets.token_hex(32)
    return env


@contextlib.contextmanager
def ray_temp_dir(out: Path):
    """Ray's session folder for the embedded instance, ``OUT/ray/tmp``. Its Unix sockets
    must fit in 107 characters: when the folder's path is too long for that, Ray is given
    a short link to it in the system's temp folder, removed at the end (the files stay
    under ``OUT``)."""
    target = (out / "ray" / "tmp").resolve()
    target.mkdir(parents=True, exist_ok=True)
    if len(str(target)) + _SOCKET_TAIL <= _SOCKET_MAX:
        yield target, None
        return
    # named after the target, so that a resumed sweep replaces the link of a killed one
    digest = hashlib.sha1(str(target).encode()).hexdigest()[:10]
    link = Path(tempfile.gettempdir()) / f"abs-ray-{digest}"
    if len(str(link)) + _SOCKET_TAIL > _SOCKET_MAX:
        raise ValueError(f"--out {str(out)!r} is too deep for Ray's sockets and so is the "
                         f"system's temp folder {tempfile.gettempdir()!r}; use a shorter --out")
    if link.is_symlink() and Path(os.readlink(link)) == target:
        link.unlink()
    os.symlink(target, link)  # FileExistsError: the name is taken by something else
    try:
        yield link, target
    finally:
        link.unlink(missing_ok=True)


def _start_ray(out: Path, address: str | None, verbose: bool, stack: contextlib.ExitStack):
    import ray

    level = logging.INFO if verbose else logging.WARNING
    start = time.perf_counter()
    if address is None:
        temp, target = stack.enter_context(ray_temp_dir(out))
        ray.init(include_dashboard=False, _temp_dir=str(temp), logging_level=level,
                 log_to_driver=verbose)
        where = "started on this machine"
        if target is not None:
            progress.say(f"Ray's session files go to {target}, through the short link {temp} "
                         "(Unix socket paths are limited to 107 characters); the link is "
                         "removed at the end")
    else:
        try:
            ray.init(address=address, logging_level=level, log_to_driver=verbose)
        except (ConnectionError, RuntimeError, ValueError) as err:
            raise ValueError(f"could not join a Ray cluster at --address {address!r}: "
                             f"{str(err).splitlines()[0]}") from None
        where = f"joined the cluster at {address}"
    stack.callback(ray.shutdown)
    cpus = int(ray.cluster_resources().get("CPU", 0))
    largest = max((n["Resources"].get("CPU", 0) for n in ray.nodes() if n.get("Alive")),
                  default=0)
    nodes = len([n for n in ray.nodes() if n.get("Alive")])
    progress.say(f"Ray {where} in {time.perf_counter() - start:.1f} s: {nodes} "
                 f"node{'s' * (nodes != 1)}, {cpus} CPUs")
    return cpus, int(largest)


def _tuner(spec: SweepSpec, out: Path, trainable, resume: bool, max_concurrent, max_failures,
           verbose: bool, callback):
    from ray import tune

    path = out / "ray" / EXPERIMENT
    if resume and tune.Tuner.can_restore(str(path)):
        return tune.Tuner.restore(str(path), trainable, resume_unfinished=True,
                                  resume_errored=True)
    namer = TrialName(spec.raw)
    kwargs = {}
    if spec.search is None:
        param_space = {"trial": tune.grid_search(
            [{**t, "order": k} for k, t in enumerate(grid_trials(spec))])}
        num_samples = 1
    else:
        from ray.tune.search import Repeater
        from ray.tune.search.optuna import OptunaSearch

        dists = {"uniform": tune.uniform, "loguniform": tune.loguniform,
                 "randint": tune.randint, "choice": lambda *a: tune.choice(list(a))}
        param_space = {"search": {part: {k: dists[kind](*args) for k, (kind, args)
                                         in entries.items()}
                                  for part, entries in spec.space.items()}}
        if not verbose:
            import optuna

            optuna.logging.set_verbosity(optuna.logging.WARNING)
        searcher = OptunaSearch(metric=METRIC, mode="min", seed=0)
        if len(spec.seeds) > 1:
            searcher = Repeater(searcher, repeat=len(spec.seeds), set_index=True)
        kwargs = {"search_alg": searcher, "metric": METRIC, "mode": "min"}
        num_samples = spec.num_samples * len(spec.seeds)
    return tune.Tuner(
        trainable, param_space=param_space,
        tune_config=tune.TuneConfig(num_samples=num_samples,
                                    max_concurrent_trials=max_concurrent,
                                    trial_name_creator=namer, trial_dirname_creator=namer,
                                    **kwargs),
        run_config=tune.RunConfig(storage_path=str(out / "ray"), name=EXPERIMENT,
                                  failure_config=tune.FailureConfig(max_failures=max_failures),
                                  verbose=1 if verbose else 0, callbacks=[callback]),
    )


def _prepare(config: Path | None, out: Path, resume: bool, overwrite: bool,
             options: dict) -> SweepSpec:
    """Validate the sweep file and the folder before anything starts; keep the file. A
    non-empty ``out`` is refused unless ``resume`` or ``overwrite``
    (:func:`train.cli.prepare_out`); a folder that a start which failed before Ray Tune
    ran left (:func:`train.cli.sweep_unstarted`) is reused."""
    prepare_out(out, "sweep", overwrite=overwrite or (not resume and sweep_unstarted(out)),
                resume=resume, resume_hint="--resume to continue its sweep")
    stored = out / "sweep.yml"
    if resume:
        if not stored.is_file():
            raise ValueError(f"--out {str(out)!r} holds no sweep to resume (no sweep.yml)")
        if not (out / "sweep.json").is_file():
            raise ValueError(f"--out {str(out)!r} holds no sweep to resume (no sweep.json)")
        source = json.loads((out / "sweep.json").read_text())["source"]
        spec = parse_sweep(yaml.safe_load(stored.read_text()), source)
        if config is not None and load_sweep(config).raw != spec.raw:
            raise ValueError(f"{config} differs from the sweep file {str(stored)!r} the sweep "
                             "started with; resume without --config, or use another --out")
        return spec
    if config is None:
        raise ValueError("--config is required (unless --resume)")
    spec = load_sweep(config)
    out.mkdir(parents=True, exist_ok=True)
    shutil.copyfile(config, stored)
    (out / "sweep.json").write_text(json.dumps({
        "source": spec.source, "config": str(Path(config).resolve()), "argv": sys.argv,
        "version": version("abs-smo-gym"), "started": time.strftime("%Y-%m-%d %H:%M:%S"),
        "options": options,
    }, indent=2))
    return spec


def _count(n: int, noun: str) -> str:
    plural = noun[:-1] + "ies" if noun.endswith("y") else noun + "s"
    return f"{n} {noun if n == 1 else plural}"


def _header(spec: SweepSpec) -> str:
    algos = ", ".join(a.upper() for a in spec.algos)
    kind = _count(spec.n_configs, "configuration")
    kind = f"Optuna search, {kind} sampled" if spec.search else kind
    return (f"Sweep `{spec.source}`: {algos}, {spec.timesteps:,} steps per trial, {kind} x "
            f"{_count(len(spec.seeds), 'seed')}. Metric: the mean distance ratio "
            f"(train.evaluate's distance_ratio) over the '{spec.suite}' suite's episodes, "
            "final models; lower is better.")


@progress.timed
def sweep(config: Path | None, out: Path, address: str | None = None, cpus_per_trial: int = 1,
          max_concurrent: int | None = None, max_failures: int = 1, resume: bool = False,
          verbose: bool = False, overwrite: bool = False) -> list[dict]:
    """Run (or resume) a sweep (module docstring); returns the trial records. A non-empty
    ``out`` is refused unless ``resume`` or ``overwrite``, which first removes an earlier
    sweep's files there (:func:`_prepare`)."""
    if cpus_per_trial < 1:
        raise ValueError(f"--cpus-per-trial must be >= 1, got {cpus_per_trial}")
    if max_concurrent is not None and max_concurrent < 1:
        raise ValueError(f"--max-concurrent must be >= 1, got {max_concurrent}")
    if max_failures < 0:
        raise ValueError(f"--max-failures must be >= 0, got {max_failures}")
    out = Path(out).resolve()
    spec = _prepare(config, out, resume, overwrite, {"max_concurrent": max_concurrent,
                                                     "max_failures": max_failures})
    try:
        import ray  # noqa: F401
        from ray import tune
    except ImportError:
        raise ValueError("the sweep command needs Ray Tune: pip install "
                         "\"abs-smo-gym[sweep]\"") from None
    header = _header(spec)
    before = {r["name"] for r in read_records(out) if r["status"] == "finished"}
    earlier = f", {len(before)} finished before" if before else ""
    progress.say(f"sweep {spec.source}: {_count(spec.n_trials, 'trial')} "
                 f"({_count(spec.n_configs, 'configuration')} x {_count(len(spec.seeds), 'seed')}"
                 f"{earlier}), {spec.timesteps:,} steps each, metric on the '{spec.suite}' "
                 f"suite; into {out}")
    with _environment(ray_environment(address is None, verbose)), \
            contextlib.ExitStack() as stack:
        cpus, largest = _start_ray(out, address, verbose, stack)
        if cpus_per_trial > largest:
            raise ValueError(f"--cpus-per-trial {cpus_per_trial} is more than any machine of "
                             f"the Ray instance has ({largest} CPUs)")
        if resume:  # Ray Tune keeps these with the experiment
            options = json.loads((out / "sweep.json").read_text())["options"]
            max_concurrent, max_failures = options["max_concurrent"], options["max_failures"]
        at_once = min(cpus // cpus_per_trial, max_concurrent or cpus)
        first = " (as the sweep started with)" if resume else ""
        progress.say(f"{_count(cpus_per_trial, 'CPU')} per trial (its torch threads), at most "
                     f"{_count(at_once, 'trial')} at once, {_count(max_failures, 'retry')} of "
                     f"a crashed trial{first}; trial logs in trials/")
        trainable = tune.with_resources(
            tune.with_parameters(run_trial, runtime={
                "out": str(out), "torch_threads": cpus_per_trial, "sweep": spec.raw}),
            {"cpu": cpus_per_trial})
        callback = _progress_callback(out, spec.n_trials, header, spec.search is not None,
                                      spec.raw)
        tuner = _tuner(spec, out, trainable, resume, max_concurrent, max_failures, verbose,
                       callback)
        tuner.fit()
    records = read_records(out)
    text = write_tables(out, records, header, spec.search is not None)
    failed = [r["name"] for r in records if r["status"] != "finished"]
    missing = spec.n_trials - len(records)
    progress.say(f"sweep done: {len(records) - len(failed)} finished, {len(failed)} failed"
                 f"{f' ({failed})' if failed else ''}"
                 f"{f', {missing} not run (continue with --resume)' if missing > 0 else ''}; "
                 f"wrote {out / 'sweep.csv'} and sweep.md")
    print(text)
    return records
