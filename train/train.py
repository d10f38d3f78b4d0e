"""Train SB3 agents on the batched braking core.

    python -m train train --algo ppo --seed 0 --timesteps 2000000 --out runs/ppo_s0
        [--config FILE] [--env-kwargs key=value ...] [--models m1 m2] [--resume CKPT]
        [--hold-out-surfaces preset ...]

Hyperparameters come from ``train/hyperparams/<algo>.yml`` (or ``--config``), keyed by
env id with a ``default`` entry (rl-baselines3-zoo style), every key checked before
anything runs (:func:`train.spec.load_spec`); their ``interface`` mapping is the agent
interface (:func:`agent_interface`), saved with the model. Training is randomised over
groups of cars: every friction model in ``--models`` (default: the five built-ins) x
{a road sampled in theta (1, 4), dry-to-icy after 30 m, icy-to-dry after 20 m, theta
(1, 4) with 3 % wheel-speed noise}
(the surface models: {a preset drawn per episode, a grippy-to-slippery and a
slippery-to-grippy change, a drawn preset with 3 % noise}: :func:`train.roads.surface_roads`),
speeds v0 in (20, 40) m/s. ``n_envs`` (the cars) must split evenly over the groups
(:func:`check_n_envs`; absent: one car a group). The run folder keeps ``run.json``
(arguments, hyperparameters, groups, command line, package version), TensorBoard logs
(``tb/``), checkpoints every ``--checkpoint-freq`` steps (``checkpoints/``,
:mod:`train.checkpoints`), the best model of the periodic evaluations every
``--eval-freq`` steps (``best/best_model.zip``, written from the first of them on: a run
shorter than ``--eval-freq`` has none) and ``final_model.zip``, and ``timing.json``
(wall-clock time and steps per second of this session's training). An interrupt
(Ctrl-C) saves a checkpoint of the steps done, so that nothing but the collection under
way is lost. ``--resume`` (a checkpoint, or a run folder: its newest complete one)
continues a checkpoint's step count to ``--timesteps``; a non-empty ``--out`` is refused
unless ``--resume`` or ``--overwrite`` (:func:`train.cli.prepare_out`).
CPU by default.

SB3 stops only between whole collections (PPO: ``n_steps`` periods of every car), so the
steps that run are the steps to go rounded up to whole collections
(:func:`steps_to_run`); the command says so when they differ, and its progress bar
counts the steps that run. Every phase (compiling each friction model's kernel, the
observation scale, the warm start, training) announces itself on stderr with a time
stamp (:mod:`train.progress`).
"""

from __future__ import annotations

import json
import os
import signal
import sys
import threading
import time
from importlib.metadata import version
from pathlib import Path

import numpy as np
import yaml

from agents.adapters import adapter_class
from agents.controllers import make_controller
from agents.inputs import Inputs, ObservationScale
from agents.interface_vec_env import InterfaceVecEnv
from agents.interfaces import AgentInterface, saved_interface
from agents.mixed_vec_env import MixedBrakingVecEnv
from agents.pretrained import sb3_algorithm, sb3_class
from agents.sb3_vec_env import BrakingVecEnv
from envs.config import CAR_KEYS, resolve_config
from envs.friction import FRICTION_MODELS, SEED_MODELS, SURFACE_MODELS
from envs.observation import observation_names

from . import ALGO_CLASSES, check_torch_threads, progress
from .checkpoints import (
    FOLDER,
    PREFIX,
    checkpoint_path,
    latest_checkpoint,
    replay_buffer_path,
)
from .cli import prepare_out
from .roads import THETA_ROADS, training_groups
from .spec import ALGOS, load_spec
from .warm_start import warm_start

OFF_POLICY = ("sac", "td3")  # their checkpoints keep the replay buffer
TRAINING_MODELS = (*SEED_MODELS, *SURFACE_MODELS)  # trained on by default: every built-in


def parse_env_kwargs(pairs: list[str]) -> dict:
    """``["key=value", ...]`` with YAML values, validated against the env config."""
    out = {}
    for pair in pairs:
        if "=" not in pair:
            raise ValueError(f"--env-kwargs entries must be key=value, got {pair!r}")
        key, value = pair.split("=", 1)
        out[key] = yaml.safe_load(value)
    resolve_config(out)  # raises naming the key and value
    return out


def make_env(groups: list[dict], n_envs: int, seed: int,
             interface: AgentInterface | None = None):
    """One VecEnv of ``n_envs`` cars split over ``groups`` (at least one car each), seen
    and driven through ``interface`` (:class:`agents.interface_vec_env.InterfaceVecEnv`)
    when one is given.
    The groups that differ only in the per-car keys (``envs.config.CAR_KEYS``: roads,
    surfaces, speeds, noise) share one batch, a compiled call per period for all of them
    (:func:`merge_groups`); car ``i`` is seeded ``seed + i``."""
    per = max(n_envs // len(groups), 1)
    env = MixedBrakingVecEnv([
        BrakingVecEnv(len(cars), full_info=False, cars=cars, **shared)
        for shared, cars in merge_groups(groups, per)
    ])
    env.seed(seed)
    return env if interface is None else InterfaceVecEnv(env, interface)


def merge_groups(groups: list[dict], per: int) -> list[tuple[dict, list[dict]]]:
    """``(shared config, per-car overrides)`` of each batch: the groups whose keys outside
    ``CAR_KEYS`` are equal go to one batch, ``per`` cars of each group in group order."""
    batches: list[tuple[dict, list[dict]]] = []
    for group in groups:
        shared = {k: v for k, v in group.items() if k not in CAR_KEYS}
        car = {k: v for k, v in group.items() if k in CAR_KEYS}
        cars = next((c for s, c in batches if s == shared), None)
        if cars is None:
            batches.append((shared, cars := []))
        cars.extend([car] * per)
    return batches


def measure_obs_scale(groups: list[dict], n_envs: int, seed: int,
                      steps: int = 1000) -> ObservationScale:
    """Observation mean and spread over ``steps`` periods of every group braked by the
    slip-tracking baseline: the fixed input scaling of an agent interface
    (``scale_observations``)."""
    env = make_env(groups, n_envs, seed)
    controller = make_controller("slip_tracking", env.groups[0])
    obs = env.reset()
    seen = [obs]
    starts = np.ones(env.num_envs, dtype=bool)  # SB3's convention: obs begins a stop
    progress.say(f"measuring the observation scale: {steps:,} periods of the slip-tracking "
                 f"baseline on {env.num_envs} cars")
    with progress.bar(steps, "observation scale", "period") as bar:
        for _ in range(steps):
            action, _ = controller.predict(obs, episode_start=starts)
            obs, _, starts, _ = env.step(action)  # a finished car's obs begins its next stop
            seen.append(obs)
            bar.update()
    return ObservationScale.measure(np.stack(seen))


# The env config keys that shape the observation: a policy's interface records them.
OBSERVATION_KEYS = ("observation", "peak_estimator")


def agent_interface(keys: dict | None, groups: list[dict], n_envs: int, seed: int,
                    saved=None) -> AgentInterface | None:
    """The agent interface of the hyperparameter file's ``interface`` mapping, as
    :func:`train.spec.load_spec` checked it (None: the SB3 model acts on the env
    directly): the adapter its ``kind`` names
    (:data:`agents.adapters.ADAPTERS`), built from the kind's keys for the training
    groups' env config, and the inputs: ``history``, with ``scale_observations`` the
    scaling :func:`measure_obs_scale` measures, and the observation's names with the
    ``OBSERVATION_KEYS`` of the groups' config that give them. A resumed model keeps the
    interface it was trained with (``saved``), its scaling included."""
    if keys is None:
        return None
    keys = dict(keys)
    kind = keys.pop("kind", None)
    scale_obs = keys.pop("scale_observations", False)
    history = keys.pop("history", 1)
    adapter = adapter_class(kind).from_config(keys, resolve_config(groups[0]))
    stored = saved_interface(saved)
    if stored is not None:
        return stored
    scale = measure_obs_scale(groups, n_envs, seed) if scale_obs else None
    config = resolve_config(groups[0])
    names = observation_names(config["observation"], config["peak_estimator"])
    needs = tuple((k, groups[0][k]) for k in OBSERVATION_KEYS if k in groups[0])
    return AgentInterface(Inputs(scale, history, names, needs), adapter)


def steps_to_run(model, steps: int) -> tuple[int | None, int]:
    """``(run, chunk)``: the environment steps that ``model.learn(steps)`` really runs, and
    the collection they are whole multiples of. SB3 checks its step count only between
    collections of ``chunk`` steps: ``n_steps`` periods of every car for PPO,
    ``train_freq`` periods of every car for SAC and TD3. A train frequency in episodes
    collects until episodes end: ``run`` is then None (not known in advance) and
    ``chunk`` one period of every car."""
    from stable_baselines3.common.type_aliases import TrainFrequencyUnit

    periods = getattr(model, "n_steps", None)
    if periods is None:
        freq = model.train_freq
        if freq.unit != TrainFrequencyUnit.STEP:
            return None, model.n_envs
        periods = freq.frequency
    chunk = periods * model.n_envs
    return -(-steps // chunk) * chunk, chunk


def steps_bar(total: int | None, desc: str):
    """An SB3 callback showing a :func:`train.progress.bar` over ``total`` environment
    steps from the start of ``learn`` (None: a count without a total): it advances with
    the model's step count and stops at ``total``; ``close()`` ends it early (an
    interrupt), if it had begun."""
    from stable_baselines3.common.callbacks import BaseCallback

    class StepsBar(BaseCallback):
        bar = None

        def close(self) -> None:
            if self.bar is not None:
                self.bar.close()

        def _on_training_start(self) -> None:
            self.first = self.model.num_timesteps
            self.bar = progress.bar(total, desc, "step")

        def _on_step(self) -> bool:
            done = self.model.num_timesteps - self.first
            self.bar.update((done if total is None else min(done, total)) - self.bar.n)
            return True

        def _on_training_end(self) -> None:
            self.close()

    return StepsBar()


def check_n_envs(n_envs, n_groups: int, source: str) -> int:
    """``n_envs`` (the cars) if it splits evenly over the ``n_groups`` training groups (a
    whole number of cars each, at least one); else a ``ValueError`` in one line naming
    ``source`` (the hyperparameter file), the count and the nearest valid values."""
    if isinstance(n_envs, bool) or not isinstance(n_envs, int) or n_envs < 1:
        raise ValueError(f"{source}: n_envs must be a whole number of cars >= 1, got "
                         f"{n_envs!r}")
    if n_envs % n_groups == 0:
        return n_envs
    low, high = n_envs // n_groups * n_groups, -(-n_envs // n_groups) * n_groups
    nearest = " or ".join(str(v) for v in (low, high) if v > 0)
    raise ValueError(f"{source}: n_envs {n_envs} does not split evenly over the {n_groups} "
                     f"training groups (friction models x roads); nearest valid: {nearest}")


def resolve_resume(resume: Path | None, algo: str) -> Path | None:
    """The checkpoint ``--resume`` names: a checkpoint ``.zip``, or a run folder, whose
    newest complete checkpoint (:func:`train.checkpoints.latest_checkpoint`, with its
    replay buffer for SAC and TD3) is taken and named on stderr. A ``ValueError`` in one
    line when there is none, or when the checkpoint is another algorithm's model than
    ``algo``'s."""
    if resume is None:
        return None
    resume = Path(resume)
    if resume.is_dir():
        found = latest_checkpoint(resume, replay_buffer=algo in OFF_POLICY)
        if found is None:
            buffer = " with its replay buffer" if algo in OFF_POLICY else ""
            raise ValueError(f"--resume {str(resume)!r} is a folder without a complete "
                             f"checkpoint{buffer} ({FOLDER}/{PREFIX}_<steps>_steps.zip); give "
                             "a checkpoint .zip or a run folder that has one")
        progress.say(f"--resume {resume} is a run folder: continuing from its newest complete "
                     f"checkpoint, {found}")
        resume = found
    elif not resume.is_file():
        raise ValueError(f"checkpoint {str(resume)!r} does not exist")
    saved = sb3_algorithm(resume)
    if saved != ALGO_CLASSES[algo]:
        valid = next((a for a, c in ALGO_CLASSES.items() if c == saved), saved)
        raise ValueError(f"--resume {str(resume)!r} is a {saved} model and --algo says "
                         f"{algo}; give --algo {valid}")
    return resume


class TrainingInterrupted(KeyboardInterrupt):
    """Training stopped by an interrupt (Ctrl-C). ``checkpoint``: the checkpoint saved at
    the interrupt (None when it came before training began), ``steps``: its step count."""

    def __init__(self, checkpoint: Path | None, steps: int):
        super().__init__(checkpoint, steps)
        self.checkpoint, self.steps = checkpoint, steps


def save_checkpoint(model, run_dir: Path, replay_buffer: bool) -> Path:
    """Save ``model`` as the run's checkpoint of its step count, as the periodic ones are
    saved (its replay buffer beside it with ``replay_buffer``), Ctrl-C held off meanwhile
    in the main thread; returns the zip's path."""
    path = checkpoint_path(run_dir, model.num_timesteps)
    path.parent.mkdir(parents=True, exist_ok=True)
    main = threading.current_thread() is threading.main_thread()
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN) if main else None
    try:
        model.save(path)
        if replay_buffer and getattr(model, "replay_buffer", None) is not None:
            model.save_replay_buffer(replay_buffer_path(path))
    finally:
        if main:
            signal.signal(signal.SIGINT, previous)
    return path


@progress.timed
def train(algo: str, seed: int, timesteps: int, out: Path, config: Path | None = None,
          env_kwargs: dict | None = None, models=TRAINING_MODELS, resume: Path | None = None,
          checkpoint_freq: int = 100_000, eval_freq: int = 100_000,
          n_eval_episodes: int = 12, torch_threads: int = 1, overwrite: bool = False,
          held_out=()) -> Path:
    """Train (or resume) and return the path of the final model. ``torch_threads``: 1 by
    default, which is both the fastest for these small networks on a few cores and
    bit-reproducible for a given seed. A non-empty ``out`` is refused unless ``resume``
    or ``overwrite``, which first removes an earlier run's outputs there
    (:func:`train.cli.prepare_out`), before anything else. ``resume``: a checkpoint or a
    run folder (:func:`resolve_resume`). ``held_out``: surface presets never trained on
    (:func:`train.roads.surface_roads`). Phases and progress go to stderr (:mod:`train.progress`).

    An interrupt (Ctrl-C) during training saves a checkpoint of the steps done where the
    periodic ones go (:func:`save_checkpoint`) and raises :class:`TrainingInterrupted`
    naming it; one before training began saves nothing (its ``checkpoint`` is None)."""
    out = prepare_out(out, "train", overwrite=overwrite, resume=resume is not None,
                      resume_hint="--resume CKPT to continue a run")
    import torch
    from stable_baselines3.common.callbacks import CheckpointCallback, EvalCallback
    from stable_baselines3.common.vec_env import VecMonitor

    if algo not in ALGOS:
        raise ValueError(f"unknown algorithm {algo!r}; valid: {list(ALGOS)}")
    for m in models:
        if m not in FRICTION_MODELS:
            raise ValueError(f"unknown friction model {m!r}; valid: {sorted(FRICTION_MODELS)}")
    if timesteps < 1:
        raise ValueError(f"--timesteps must be >= 1, got {timesteps}")
    torch.set_num_threads(check_torch_threads(torch_threads))
    spec = load_spec(algo, config)  # every key checked before anything is written
    groups = training_groups(models, {**spec.env_kwargs, **(env_kwargs or {})}, held_out)
    n_envs = check_n_envs(len(groups) if spec.n_envs is None else spec.n_envs, len(groups),
                          spec.source)
    resume = resolve_resume(resume, algo)
    name = ALGO_CLASSES[algo]
    cls = sb3_class(name)
    off_policy = algo in OFF_POLICY
    learning, model, bar = False, None, steps_bar(None, name)
    try:
        if resume is not None:
            model = cls.load(resume, device="cpu", tensorboard_log=str(out / "tb"))
        progress.say(f"setting up {name} in {out}: {n_envs} cars over {len(groups)} "
                     f"groups ({len(models)} friction models x {len(THETA_ROADS)} roads)")
        progress.compile_models(models)
        interface = agent_interface(spec.interface, groups, n_envs, seed, model)
        warm = spec.warm_start  # PPO's, with an interface (train.spec)
        if warm is not None:
            interface.adapter.check_expert(warm["controller"])
        hyperparams = {k: v for k, v in spec.raw.items() if k in spec.sb3 or k == "policy"}
        out.mkdir(parents=True, exist_ok=True)
        (out / "run.json").write_text(json.dumps({
            "algo": algo, "seed": seed, "timesteps": timesteps, "hyperparams": hyperparams,
            "n_envs": n_envs, "groups": groups, "models": list(models),
            "held_out_surfaces": list(held_out),
            "agent_interface": None if interface is None else interface.to_dict(),
            "argv": sys.argv, "resume": str(resume) if resume else None,
            "version": version("abs-smo-gym"),
        }, indent=2, default=str))
        env = VecMonitor(make_env(groups, n_envs, seed, interface))
        eval_env = VecMonitor(make_env(groups, len(groups), seed + 10_000, interface))
        if model is not None:
            model.set_env(env)  # the resumed checkpoint continues on the new cars
            buffer = replay_buffer_path(resume)
            kept = off_policy and buffer.is_file()
            if kept:
                model.load_replay_buffer(buffer)
            progress.say(f"resumed from {resume} at step {model.num_timesteps:,}"
                         + (f", its replay buffer loaded from {buffer.name}" if kept else "")
                         + (", no replay buffer beside it: the buffer starts empty"
                            if off_policy and not kept else ""))
        else:
            model = cls(spec.policy, env, seed=seed, device="cpu",
                        tensorboard_log=str(out / "tb"), verbose=0, **spec.sb3)
            if warm is not None:
                fit = warm_start(model, make_env(groups, n_envs, seed + 20_000), interface,
                                 seed=seed, **warm)
                (out / "warm_start.json").write_text(json.dumps({**warm, **fit}, indent=2))
        # saved with every checkpoint; agents.pretrained.as_env_policy reads it back
        model.agent_interface = None if interface is None else interface.to_dict()
        callbacks = [
            CheckpointCallback(max(checkpoint_freq // env.num_envs, 1), str(out / FOLDER),
                               name_prefix=PREFIX, save_replay_buffer=off_policy),
            EvalCallback(eval_env, n_eval_episodes=n_eval_episodes,
                         eval_freq=max(eval_freq // env.num_envs, 1),
                         best_model_save_path=str(out / "best"), log_path=str(out / "eval"),
                         deterministic=True, verbose=0),
        ]
        remaining = timesteps - model.num_timesteps
        start, steps_before = time.perf_counter(), model.num_timesteps
        if remaining > 0:
            run, chunk = steps_to_run(model, remaining)
            if run is None:
                steps = f"{remaining:,} steps or more (a train frequency in episodes)"
            elif run != remaining:
                steps = (f"{run:,} steps ({remaining:,} asked, rounded up to whole "
                         f"collections of {chunk:,}: {chunk // model.n_envs} periods of "
                         f"{model.n_envs} cars)")
            else:
                steps = f"{run:,} steps"
            progress.say(f"training {name} for {steps}, evaluating every "
                         f"{max(eval_freq // env.num_envs, 1) * env.num_envs:,} steps")
            bar = steps_bar(run, name)
            learning = True
            model.learn(remaining, callback=[*callbacks, bar],
                        reset_num_timesteps=resume is None, tb_log_name=algo)
            learning = False
        else:
            progress.say(f"the checkpoint has {model.num_timesteps:,} steps already: nothing "
                         "to train")
    except KeyboardInterrupt:
        bar.close()
        if not learning:
            raise TrainingInterrupted(None, 0) from None
        path = save_checkpoint(model, out, off_policy)
        raise TrainingInterrupted(path, model.num_timesteps) from None
    final = out / "final_model.zip"
    model.save(final)
    wall = time.perf_counter() - start
    (out / "timing.json").write_text(json.dumps({
        "steps": model.num_timesteps - steps_before, "wall_s": round(wall, 1),
        "steps_per_s": round((model.num_timesteps - steps_before) / max(wall, 1e-9)),
        "cpu_count": os.cpu_count(), "torch_threads": torch.get_num_threads(),
    }, indent=2))
    return final
