"""Sweep files: the YAML of ``python -m train sweep`` (``train/sweeps/*.yml``), validated.

A sweep file holds the algorithm, the step budget, the base hyperparameters (overrides of
the algorithm's shipped entry in ``train/hyperparams/<algo>.yml``), the base env kwargs
and friction models, the validation suite of the metric, and a grid::

    algo: ppo
    timesteps: 400000
    suite: standard            # metric: mean distance ratio over this suite, minimised
    hyperparams: {}            # overrides of the shipped entry, for every trial
    env_kwargs: {}             # env config overrides, for every trial
    grid:
      seed: [0, 1, 2]                         # required
      algo: [ppo]                             # optional, instead of the top-level algo
      held_out: [null, parameter_based]       # models left out of training (null: none)
      env_kwargs: {reward_lock_weight: [1.0, 2.0]}
      hyperparams:
        learning_rate: [1.0e-4, 3.0e-4]
        interface.rate: [0.05, 0.1]           # a sub-key of the entry's interface
        # or whole mappings: interface: [{kind: rate, max_step: 0.05}, null]

or, instead of grid values, a search: ``search: optuna``, ``num_samples`` (configurations
sampled, each trained with every seed of ``grid.seed``) and ``space`` (``hyperparams``
and ``env_kwargs``, each key given as ``{uniform: [low, high]}``, ``{loguniform: [low,
high]}``, ``{randint: [low, high]}`` (high excluded) or ``{choice: [a, b, ...]}``).
Hyperparameters are the keys of a hyperparameter file (:mod:`train.spec`); in the grid
and the space a dotted key (``interface.rate``) sets one sub-key of the entry's mapping
(:func:`train.spec.override`).

:func:`load_sweep` checks everything it can before any trial starts (unknown keys at
every level, unknown friction models and algorithms, empty lists, env kwargs against the
env config, every configuration's hyperparameter entry through
:func:`train.spec.parse_spec`, and its cars) and raises ``ValueError`` with one line
naming the file and the key. :func:`grid_trials` expands the
grid; :func:`search_trial` turns one sampled configuration into a trial. A trial is a
plain dict (it travels through Ray as JSON-like data). This module never imports Ray.
"""

from __future__ import annotations

import hashlib
import itertools
import json
from dataclasses import dataclass
from pathlib import Path

import yaml

from .spec import ALGOS, SpecError, load_entry, override, parse_spec

# the env, the trainer and SB3 are imported where they are used: a Ray worker that only
# reports an earlier result, and the driver's trial names, never load them
SWEEP_KEYS = ("algo", "timesteps", "suite", "hyperparams", "env_kwargs", "models",
              "checkpoint_freq", "eval_freq", "grid", "search", "num_samples", "space")
GRID_KEYS = ("seed", "algo", "held_out", "env_kwargs", "hyperparams")
SPACE_KEYS = ("hyperparams", "env_kwargs")
DISTRIBUTIONS = ("uniform", "loguniform", "randint", "choice")
SEARCHES = ("optuna",)
TRIAL_INDEX = "__trial_index__"  # the repeat index ray.tune.search.Repeater puts in a config


@dataclass(frozen=True)
class SweepSpec:
    """A validated sweep file (module docstring). ``source``: the file's name, for
    messages; ``raw``: the mapping as read (stored with the sweep, compared on resume)."""

    source: str
    raw: dict
    algos: tuple[str, ...]
    timesteps: int
    suite: str
    hyperparams: dict
    env_kwargs: dict
    models: tuple[str, ...]
    checkpoint_freq: int
    eval_freq: int
    seeds: tuple[int, ...]
    held_out: tuple[tuple[str, ...], ...]
    grid_env_kwargs: dict
    grid_hyperparams: dict
    search: str | None
    num_samples: int
    space: dict

    @property
    def n_trials(self) -> int:
        """Trials the sweep runs: configurations x seeds."""
        return self.n_configs * len(self.seeds)

    @property
    def n_configs(self) -> int:
        if self.search is not None:
            return self.num_samples
        n = len(self.algos) * len(self.held_out)
        for values in (*self.grid_env_kwargs.values(), *self.grid_hyperparams.values()):
            n *= len(values)
        return n


def _fail(source: str, key: str, message: str):
    raise ValueError(f"{source}: {key}: {message}")


def _mapping(source: str, key: str, value) -> dict:
    if value is None:
        return {}
    if not isinstance(value, dict):
        _fail(source, key, f"must be a mapping, got {value!r}")
    return dict(value)


def _unknown(source: str, where: str, found, valid) -> None:
    extra = [k for k in found if k not in valid]
    if extra:
        name = f"{where}.{extra[0]}" if where else str(extra[0])
        _fail(source, name, f"unknown key; valid: {list(valid)}")


def _values(source: str, key: str, value) -> list:
    """A grid entry: a non-empty list (a bare value counts as a list of one)."""
    values = value if isinstance(value, list) else [value]
    if not values:
        _fail(source, key, "empty list; give at least one value")
    return values


def _check_hyperparams(source: str, where: str, algos, base: dict, overrides: dict) -> None:
    """The keys of ``overrides`` are valid in each algorithm's shipped entry with ``base``
    (the sweep's hyperparams) and then ``overrides`` (:func:`train.spec.parse_spec`); the
    error names ``where`` and the key. An error that involves other keys too (a warm
    start without an interface, which another grid key may give) is left to the check of
    the whole configurations (:func:`_check_configs`)."""
    if "env_kwargs" in overrides:
        _fail(source, f"{where}.env_kwargs", "env kwargs go in the sweep's own env_kwargs "
              "(and grid.env_kwargs), not in hyperparams")
    given = {name.partition(".")[0] for name in overrides}
    for algo in algos:
        try:
            parse_spec(algo, override(override(load_entry(algo)[1], base), overrides),
                       source, where)
        except SpecError as err:
            if {key.partition(".")[0] for key in err.keys} <= given:
                raise


def _check_env_kwargs(source: str, where: str, kwargs: dict) -> None:
    from envs.config import resolve_config

    try:
        resolve_config(kwargs)
    except (ValueError, TypeError) as err:
        _fail(source, where, str(err))


def _held_out(source: str, value, models) -> tuple[str, ...]:
    from envs.friction import FRICTION_MODELS

    names = [] if value is None else value if isinstance(value, list) else [value]
    for name in names:
        if name not in FRICTION_MODELS:
            _fail(source, "grid.held_out",
                  f"unknown friction model {name!r}; valid: {sorted(FRICTION_MODELS)}")
        if name not in models:
            _fail(source, "grid.held_out", f"{name!r} is not among the sweep's models "
                  f"{list(models)}")
    if set(names) >= set(models):
        _fail(source, "grid.held_out", f"holding out {names} leaves no friction model "
              "to train on")
    return tuple(names)


def _int(source: str, key: str, value, low: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < low:
        _fail(source, key, f"must be an integer >= {low}, got {value!r}")
    return value


def _samples(kind: str, args: list) -> list:
    """Values a distribution draws that stand for all it draws: a choice's every value,
    a range's ends (floats for uniform and loguniform, the last integer for randint)."""
    if kind == "choice":
        return args
    if kind == "randint":
        return [args[0], args[1] - 1]
    return [float(a) for a in args]


def _space(source: str, raw: dict, algos, base: dict) -> dict:
    space = _mapping(source, "space", raw.get("space"))
    _unknown(source, "space", space, SPACE_KEYS)
    out = {}
    for part in SPACE_KEYS:
        entries = _mapping(source, f"space.{part}", space.get(part))
        resolved = {}
        for name, dist in entries.items():
            key = f"space.{part}.{name}"
            if not isinstance(dist, dict) or len(dist) != 1:
                _fail(source, key, f"give one distribution, e.g. {{uniform: [0.1, 0.3]}}; "
                      f"valid: {list(DISTRIBUTIONS)}")
            (kind, args), = dist.items()
            if kind not in DISTRIBUTIONS:
                _fail(source, key, f"unknown distribution {kind!r}; valid: {list(DISTRIBUTIONS)}")
            if not isinstance(args, list) or not args:
                _fail(source, key, f"{kind} needs a list of values, got {args!r}")
            if kind != "choice" and (len(args) != 2 or not all(
                    isinstance(v, (int, float)) and not isinstance(v, bool) for v in args)
                    or args[0] >= args[1]):
                _fail(source, key, f"{kind} needs [low, high] with low < high, got {args!r}")
            if kind == "loguniform" and args[0] <= 0:
                _fail(source, key, f"loguniform needs low > 0, got {args!r}")
            for v in _samples(kind, args):
                if part == "env_kwargs":
                    _check_env_kwargs(source, key, {name: v})
                else:
                    _check_hyperparams(source, "space.hyperparams", algos, base, {name: v})
            resolved[name] = [kind, list(args)]
        out[part] = resolved
    if not out["hyperparams"] and not out["env_kwargs"]:
        _fail(source, "space", "a search needs at least one entry under space.hyperparams "
              "or space.env_kwargs")
    return out


def parse_sweep(raw, source: str = "sweep file") -> SweepSpec:
    """Validate the mapping of a sweep file (module docstring); ``ValueError`` names the
    file (``source``) and the key."""
    from envs.friction import FRICTION_MODELS

    from .scenarios import SUITES
    from .train import TRAINING_MODELS

    if not isinstance(raw, dict):
        raise ValueError(f"{source}: a sweep file is a mapping of keys {list(SWEEP_KEYS)}")
    _unknown(source, "", raw, SWEEP_KEYS)
    grid = _mapping(source, "grid", raw.get("grid"))
    if not grid:
        _fail(source, "grid", "empty; a sweep needs at least grid.seed, e.g. seed: [0, 1, 2]")
    _unknown(source, "grid", grid, GRID_KEYS)
    if "seed" not in grid:
        _fail(source, "grid.seed", "missing; list the seeds, e.g. seed: [0, 1, 2]")
    seeds = _values(source, "grid.seed", grid["seed"])
    for s in seeds:
        _int(source, "grid.seed", s, 0)
    if len(set(seeds)) != len(seeds):
        _fail(source, "grid.seed", f"repeated seeds in {seeds}")
    if "algo" in grid and "algo" in raw:
        _fail(source, "grid.algo", "give the algorithm either at the top level or in the grid")
    if "algo" not in grid and "algo" not in raw:
        _fail(source, "algo", f"missing; one of {list(ALGOS)}")
    algos = _values(source, "grid.algo", grid["algo"]) if "algo" in grid else [raw["algo"]]
    for a in algos:
        if a not in ALGOS:
            _fail(source, "grid.algo" if "algo" in grid else "algo",
                  f"unknown algorithm {a!r}; valid: {list(ALGOS)}")
    if "timesteps" not in raw:
        _fail(source, "timesteps", "missing; the training steps of every trial")
    timesteps = _int(source, "timesteps", raw["timesteps"], 1)
    suite = raw.get("suite", "standard")
    if suite not in SUITES:
        _fail(source, "suite", f"unknown suite {suite!r}; valid: {sorted(SUITES)}")
    models = _values(source, "models", raw.get("models", list(TRAINING_MODELS)))
    for m in models:
        if m not in FRICTION_MODELS:
            _fail(source, "models",
                  f"unknown friction model {m!r}; valid: {sorted(FRICTION_MODELS)}")
    for algo in algos:  # the shipped entries load (a missing shipped file, for example)
        try:
            load_entry(algo)
        except ValueError as err:
            _fail(source, "algo", str(err))
    hyperparams = _mapping(source, "hyperparams", raw.get("hyperparams"))
    _check_hyperparams(source, "hyperparams", algos, {}, hyperparams)
    env_kwargs = _mapping(source, "env_kwargs", raw.get("env_kwargs"))
    _check_env_kwargs(source, "env_kwargs", env_kwargs)
    held_out = [_held_out(source, v, models)
                for v in _values(source, "grid.held_out", grid.get("held_out", [None]))]
    grid_env = {k: _values(source, f"grid.env_kwargs.{k}", v)
                for k, v in _mapping(source, "grid.env_kwargs", grid.get("env_kwargs")).items()}
    grid_hp = {k: _values(source, f"grid.hyperparams.{k}", v)
               for k, v in _mapping(source, "grid.hyperparams", grid.get("hyperparams")).items()}
    for k, values in grid_hp.items():
        for v in values:
            _check_hyperparams(source, "grid.hyperparams", algos, hyperparams, {k: v})
    for combo in itertools.product(*grid_env.values()):
        _check_env_kwargs(source, "grid.env_kwargs",
                          {**env_kwargs, **dict(zip(grid_env, combo, strict=True))})
    search = raw.get("search")
    space: dict = {}
    num_samples = 1
    if search is not None:
        if search not in SEARCHES:
            _fail(source, "search", f"unknown search {search!r}; valid: {list(SEARCHES)}")
        num_samples = _int(source, "num_samples", raw.get("num_samples"), 1)
        multi = [f"grid.{k}" for k in ("algo", "held_out") if len(grid.get(k, [0])) > 1]
        multi += [f"grid.{part}.{k}" for part, entries in (("env_kwargs", grid_env),
                  ("hyperparams", grid_hp)) for k, v in entries.items() if len(v) > 1]
        if multi:
            _fail(source, multi[0], "a search takes one value per grid key besides "
                  "grid.seed; put the values to explore under space")
        space = _space(source, raw, algos, hyperparams)
    else:
        for key in ("num_samples", "space"):
            if key in raw:
                _fail(source, key, "only with search: optuna")
    for key in ("checkpoint_freq", "eval_freq"):
        _int(source, key, raw.get(key, 100_000), 1)
    spec = SweepSpec(
        source=source, raw=raw, algos=tuple(algos), timesteps=timesteps, suite=suite,
        hyperparams=hyperparams, env_kwargs=env_kwargs, models=tuple(models),
        checkpoint_freq=raw.get("checkpoint_freq", 100_000),
        eval_freq=raw.get("eval_freq", 100_000), seeds=tuple(seeds), held_out=tuple(held_out),
        grid_env_kwargs=grid_env, grid_hyperparams=grid_hp, search=search,
        num_samples=num_samples, space=space,
    )
    _check_configs(spec)
    return spec


def _check_configs(spec: SweepSpec) -> None:
    """Every configuration's hyperparameter entry is valid (:func:`train.spec.parse_spec`:
    the grid's values together) and its ``n_envs`` splits evenly over its training groups
    (:func:`train.train.check_n_envs`): the grid's configurations, or a search's base (a
    sampled ``n_envs`` is checked when its trial starts)."""
    from .roads import training_groups
    from .train import check_n_envs

    trials = grid_trials(spec) if spec.search is None else [search_trial(spec, {})]
    for trial in {t["config"]: t for t in trials}.values():
        where = (f"{spec.source}: the search's base entry" if spec.search else
                 f"{spec.source}: {trial['config']}"
                 + (f" ({trial['settings']})" if trial["settings"] != "(base)" else ""))
        entry = parse_spec(trial["algo"], trial_hyperparams(trial), where)
        groups = len(training_groups(trial["models"], {}))
        check_n_envs(groups if entry.n_envs is None else entry.n_envs, groups, where)


def load_sweep(path: Path) -> SweepSpec:
    """Read and validate a sweep file (:func:`parse_sweep`)."""
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"sweep file {str(path)!r} does not exist")
    try:
        raw = yaml.safe_load(path.read_text())
    except yaml.YAMLError as err:
        raise ValueError(f"{path.name}: not valid YAML ({str(err).splitlines()[0]})") from None
    return parse_sweep(raw, path.name)


def _format(value) -> str:
    if isinstance(value, float):
        return f"{value:.4g}"
    return json.dumps(value) if isinstance(value, (list, dict)) else str(value)


def _label(name: str, value) -> str:
    if name == "held_out":
        return "+".join(value) if value else "none"
    return _format(value)


def _trial(spec: SweepSpec, config_id: str, settings: str, algo: str, seed: int,
           held_out: tuple[str, ...], env_kwargs: dict, hyperparams: dict) -> dict:
    return {
        "name": f"{config_id}_s{seed}", "config": config_id, "settings": settings,
        "algo": algo, "seed": seed, "timesteps": spec.timesteps, "suite": spec.suite,
        "models": [m for m in spec.models if m not in held_out], "held_out": list(held_out),
        "env_kwargs": {**spec.env_kwargs, **env_kwargs},
        "hyperparams": {**spec.hyperparams, **hyperparams},
        "checkpoint_freq": spec.checkpoint_freq, "eval_freq": spec.eval_freq,
    }


def grid_trials(spec: SweepSpec) -> list[dict]:
    """Every trial of a grid sweep, the seeds of one configuration together, configurations
    named ``c0``, ``c1``, ... in grid order (algorithm, held-out models, env kwargs,
    hyperparameters). ``settings`` names the grid values that vary between configurations."""
    axes = [("algo", list(spec.algos)), ("held_out", list(spec.held_out))]
    axes += [(k, v) for k, v in spec.grid_env_kwargs.items()]
    axes += [(k, v) for k, v in spec.grid_hyperparams.items()]
    n_env = len(spec.grid_env_kwargs)
    trials = []
    for index, combo in enumerate(itertools.product(*(values for _, values in axes))):
        algo, held_out = combo[0], combo[1]
        env = dict(zip(spec.grid_env_kwargs, combo[2:2 + n_env], strict=True))
        hp = dict(zip(spec.grid_hyperparams, combo[2 + n_env:], strict=True))
        varying = [(name, value) for (name, values), value in zip(axes, combo, strict=True)
                   if len(values) > 1]
        settings = ", ".join(f"{name}={_label(name, value)}" for name, value in varying)
        for seed in spec.seeds:
            trials.append(_trial(spec, f"c{index}", settings or "(base)", algo, seed,
                                 held_out, env, hp))
    return trials


def search_trial(spec: SweepSpec, sample: dict, index: int = 0) -> dict:
    """The trial of one sampled configuration (``{"hyperparams": {...}, "env_kwargs":
    {...}}``) with the ``index``-th seed; configurations are named ``o`` + 6 hex digits of
    the sampled values, so that the seeds of one sample share the name."""
    sample = {part: dict(sample.get(part, {})) for part in SPACE_KEYS}
    digest = hashlib.sha1(json.dumps(sample, sort_keys=True).encode()).hexdigest()[:6]
    settings = ", ".join(f"{k}={_format(v)}" for part in SPACE_KEYS
                         for k, v in sample[part].items())
    return _trial(spec, f"o{digest}", settings, spec.algos[0], spec.seeds[index],
                  spec.held_out[0],
                  {k: v[0] for k, v in spec.grid_env_kwargs.items()} | sample["env_kwargs"],
                  {k: v[0] for k, v in spec.grid_hyperparams.items()} | sample["hyperparams"])


def trial_hyperparams(trial: dict) -> dict:
    """The full hyperparameter entry of a trial: the algorithm's shipped entry with the
    trial's overrides (:func:`train.spec.override`: top-level keys replaced whole, dotted
    ones inside their mapping)."""
    return override(load_entry(trial["algo"])[1], trial["hyperparams"])
