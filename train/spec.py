"""The keys of a hyperparameter file, each declared once, and the validated training spec.

A hyperparameter file (``train/hyperparams/<algo>.yml``, or ``--config``) holds entries
keyed by env id, with a ``default`` entry for any other id (rl-baselines3-zoo's layout).
An entry holds the keys of :data:`TRAINING_KEYS` (``n_envs``, ``env_kwargs``, ``policy``,
``interface``, ``warm_start``) and the algorithm's SB3 constructor arguments
(:func:`sb3_keys`: SB3's names, types and defaults, read from the class signature, less
those ``train`` sets itself). A null value of a training key is its default; an unknown
or ill-typed key, sub-keys included, is a ``ValueError`` in one line naming the file and
the key (:func:`parse_spec`), before anything starts. :func:`key_table` renders the
keys (``ppo.yml``'s header is its output).

:func:`train.train.train` takes from ``spec = load_spec(algo, config)``:

* ``{**spec.env_kwargs, **env_kwargs}`` (``--env-kwargs`` over the file's) for the
  training groups, and ``spec.n_envs`` (None: one car a group) into ``check_n_envs``
  with ``spec.source`` for its message;
* ``spec.interface`` (None: the SB3 model acts on the env directly), whose ``kind``
  names the adapter, the keys of that kind filled with their defaults;
* ``spec.warm_start`` (None: no warm start; else every key filled), as
  ``warm_start(model, env, interface, seed=seed, **spec.warm_start)``;
* ``cls(spec.policy, env, seed=seed, device=..., tensorboard_log=..., verbose=0,
  **spec.sb3)``, ``spec.sb3`` with the schedules made (:class:`LinearSchedule`); the
  arguments as written are ``{k: spec.raw[k] for k in spec.sb3}``.
"""

from __future__ import annotations

import functools
import inspect
import math
import textwrap
import types
import typing
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import yaml

from . import ALGO_CLASSES

ALGOS = tuple(ALGO_CLASSES)
HYPERPARAMS_DIR = Path(__file__).parent / "hyperparams"
REQUIRED = "required"  # a Key's default when the key must be given
# the interface kinds whose keys the table below declares; the keys of a kind registered
# by a user (agents.adapters.register_adapter) are checked by its adapter's from_config
INTERFACE_KINDS = ("direct", "rate", "residual", "estimate_residual")
SCHEDULED = ("learning_rate", "clip_range")  # SB3 arguments that may be "lin_X"
# constructor arguments that train.train.train sets itself
SET_BY_TRAIN = ("self", "policy", "env", "tensorboard_log", "verbose", "seed", "device",
                "_init_setup_model")


@dataclass(frozen=True)
class LinearSchedule:
    """``start`` decaying linearly to 0 over the run: SB3's schedule, a function of the
    progress remaining (1 at the start, 0 at the end)."""

    start: float

    def __call__(self, progress_remaining: float) -> float:
        return self.start * progress_remaining


def linear_start(value) -> float | None:
    """X of ``"lin_X"`` (rl-baselines3-zoo's notation) when X is a number > 0, else None."""
    if not isinstance(value, str) or not value.startswith("lin_"):
        return None
    try:
        start = float(value.removeprefix("lin_"))
    except ValueError:
        return None
    return start if math.isfinite(start) and start > 0 else None


def _number(value) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool)


# the types of the key table and what each admits
TYPES: dict[str, Callable[[object], bool]] = {
    "int": lambda v: isinstance(v, int) and not isinstance(v, bool),
    "float": _number,
    "bool": lambda v: isinstance(v, bool),
    "str": lambda v: isinstance(v, str),
    "mapping": lambda v: isinstance(v, dict),
    "null": lambda v: v is None,
    "lin_X": lambda v: linear_start(v) is not None,
    "any": lambda v: True,
}


@dataclass(frozen=True)
class Key:
    """One key of a hyperparameter file. ``type``: names of :data:`TYPES` joined by
    ``" | "``; ``default``: filled in when the key is absent or null (None: it stays
    absent; :data:`REQUIRED`: it must be given; for SB3's arguments, SB3's default,
    which SB3 fills); ``allowed``/``ok``: the values' condition, said in words and
    tested; ``choices``: the valid values, or a function giving them; ``algos``: the
    algorithms whose files hold it; ``kinds``: the interface kinds that take it (empty:
    every kind); ``keys``: a mapping's sub-keys."""

    name: str
    type: str
    doc: str
    default: object = None
    unit: str = ""
    allowed: str = ""
    ok: Callable[[object], bool] = TYPES["any"]
    choices: tuple | Callable[[], tuple] = ()
    algos: tuple[str, ...] = ALGOS
    kinds: tuple[str, ...] = ()
    keys: tuple[Key, ...] = ()

    def valid_choices(self) -> tuple:
        return self.choices() if callable(self.choices) else self.choices

    def check(self, value, fail: Callable[[str], None]) -> None:
        """Call ``fail(message)`` unless ``value`` has the key's type and condition."""
        if not any(TYPES[t](value) for t in self.type.split(" | ")):
            text = f"must be {self.type}, got {value!r}"
            if isinstance(value, str) and _number_text(value):
                text += " (YAML reads 1e-4 as text; write 1.0e-4)"
            fail(text)
        choices = self.valid_choices()
        if choices and value not in choices:
            fail(f"must be one of {list(choices)}, got {value!r}")
        if not self.ok(value):
            fail(f"must be {self.allowed}, got {value!r}")


def _number_text(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def _controllers() -> tuple[str, ...]:
    from agents.controllers import CONTROLLERS

    return tuple(CONTROLLERS)


def _interface_kinds() -> tuple[str, ...]:
    from agents.adapters import ADAPTERS

    return tuple(ADAPTERS)


INTERFACE_KEYS = (
    Key("kind", "str", "direct: the env's own action (pressure or valve); rate: its rate; "
        "residual: a residual on peak_seeking; estimate_residual: one on "
        "peak_estimate_tracking (agents.adapters.ADAPTERS)",
        default=REQUIRED, choices=_interface_kinds),
    Key("scale_observations", "bool", "scale the input by the slip-tracking baseline's "
        "observation statistics on the training groups (saved)", default=False),
    Key("history", "int", "the network also sees the last history - 1 one-step changes",
        default=1, allowed=">= 1", ok=lambda v: v >= 1),
    Key("rate", "float", "the slip target's nudge per second at u = 1", default=REQUIRED,
        unit="[1/s]", allowed="> 0", ok=lambda v: math.isfinite(v) and v > 0,
        kinds=("residual",)),
    Key("offset", "float", "the tracked target's offset at u = 1", default=0.0, unit="[-]",
        allowed="in [0, 0.5)", ok=lambda v: 0 <= v < 0.5,
        kinds=("residual", "estimate_residual")),
    Key("max_step", "float", "the share of p_max the pressure moves per period at u = 1",
        default=REQUIRED, unit="[-]", allowed="in (0, 1]", ok=lambda v: 0 < v <= 1,
        kinds=("rate",)),
)
WARM_START_KEYS = (
    Key("controller", "str", "the expert (agents.controllers)", default="slip_tracking",
        choices=_controllers),
    Key("steps", "int", "control periods recorded", default=2000, allowed=">= 1",
        ok=lambda v: v >= 1),
    Key("epochs", "int", "passes of the fit", default=10, allowed=">= 1",
        ok=lambda v: v >= 1),
    Key("smoothing", "float", "the label smoothing of discrete actions", default=0.3,
        allowed="in [0, 1)", ok=lambda v: 0 <= v < 1),
)
TRAINING_KEYS = (
    Key("n_envs", "int", "cars, split evenly over the training groups (20 for the five "
        "built-in models); absent: one a group", allowed=">= 1", ok=lambda v: v >= 1),
    Key("env_kwargs", "mapping", "env config overrides for every training group (under "
        "--env-kwargs)", default={}),
    Key("policy", "str", "SB3's policy", default="MlpPolicy"),
    Key("interface", "mapping", "what the network sees and how it acts (agents); absent: "
        "it acts on the env", keys=INTERFACE_KEYS),
    Key("warm_start", "mapping", "fit the fresh policy and critic to a controller driving "
        "the cars through the interface (train.warm_start)", algos=("ppo",),
        keys=WARM_START_KEYS),
)
# keys of the flat format and where their setting lives in the nested one
RETIRED = {
    "max_pressure_step": "rate actions are interface: {kind: rate, max_step: ...}",
    "residual_rate": "residual actions are interface: {kind: residual, rate: ...}",
    "residual_offset": "the offset is interface: {kind: residual, offset: ...}",
    "scale_observations": "the scaling is interface: {..., scale_observations: true}",
    "obs_history": "the history is interface: {..., history: ...}",
    **{name: f"{what} are not part of the package (commit 519511c has them)"
       for name, what in (("slip_target", "slip-target actions"),
                          ("residual_gain", "residual gains"),
                          ("residual_penalty", "residual penalties"),
                          ("privileged_critic", "privileged critics"))},
}


def _yaml_type(annotation, name: str) -> str:
    """The key-table type of an SB3 argument's annotation: the parts YAML can write
    (a class, an action noise or a tuple cannot be written: left out), ``lin_X`` for a
    schedule of :data:`SCHEDULED`, ``any`` when nothing is known."""
    parts = typing.get_args(annotation) if isinstance(annotation, types.UnionType) or \
        typing.get_origin(annotation) is typing.Union else (annotation,)
    names = []
    for part in parts:
        origin = typing.get_origin(part) or part
        if origin in (int, float, bool, str):
            names.append(origin.__name__)
        elif origin is type(None):
            names.append("null")
        elif origin is dict:
            names.append("mapping")
        elif origin is Callable and name in SCHEDULED:
            names.append("lin_X")
    return " | ".join(dict.fromkeys(names)) or "any"


def _param_docs(cls) -> dict[str, str]:
    """The first sentence of each ``:param name:`` of a class docstring."""
    docs: dict[str, str] = {}
    for chunk in (cls.__doc__ or "").split(":param ")[1:]:
        name, _, text = chunk.partition(":")
        text = " ".join(text.split(":return")[0].split())
        docs[name.strip()] = text.split(". ")[0].rstrip(".")
    return docs


@functools.cache
def sb3_keys(algo: str) -> tuple[Key, ...]:
    """The SB3 constructor arguments of ``algo``'s class that a file may hold (all but
    :data:`SET_BY_TRAIN`), each with SB3's type, default and doc."""
    from agents.pretrained import sb3_class

    cls = sb3_class(ALGO_CLASSES[algo])
    docs = _param_docs(cls)
    return tuple(
        Key(p.name, _yaml_type(p.annotation, p.name), docs.get(p.name, ""),
            default=None if p.default is inspect.Parameter.empty else p.default,
            algos=(algo,))
        for p in inspect.signature(cls.__init__).parameters.values()
        if p.name not in SET_BY_TRAIN)


class SpecError(ValueError):
    """A bad key of a hyperparameter entry; ``keys``: the dotted names in the entry of the
    key named and of those it conflicts with."""

    def __init__(self, message: str, keys: tuple[str, ...]):
        super().__init__(message)
        self.keys = keys


@dataclass(frozen=True)
class TrainingSpec:
    """A validated hyperparameter entry (module docstring). ``source``: the file's name in
    messages; ``raw``: the entry as read."""

    source: str
    algo: str
    n_envs: int | None
    env_kwargs: dict
    policy: str
    interface: dict | None
    warm_start: dict | None
    sb3: dict
    raw: dict


def _check_algo(algo: str) -> None:
    if algo not in ALGO_CLASSES:
        raise ValueError(f"unknown algorithm {algo!r}; valid: {list(ALGOS)}")


def _mapping_keys(key: Key, value: dict, path: str, fail, kind: str | None = None) -> dict:
    """The sub-keys of mapping ``value`` checked and their defaults filled (an interface's:
    those of its ``kind``)."""
    out = {}
    plugin = kind is not None and kind not in INTERFACE_KINDS
    for name in value:
        sub = next((k for k in key.keys if k.name == name), None)
        if sub is None and plugin:
            out[name] = value[name]  # a registered kind's own key: its adapter checks it
            continue
        if sub is None:
            valid = [k.name for k in key.keys if not k.kinds or kind in k.kinds]
            fail(f"{path}.{name}", f"unknown key; valid: {valid}")
        if sub.kinds and kind not in sub.kinds:
            fail(f"{path}.{name}", f"only with kind {' or '.join(sub.kinds)}, not {kind!r}")
    for sub in key.keys:
        if sub.kinds and kind not in sub.kinds:
            continue
        given = value.get(sub.name)
        if given is None:
            if sub.default == REQUIRED:
                needs = f" with kind {kind}" if sub.kinds else ""
                what = (f"one of {list(sub.valid_choices())}" if sub.choices else
                        f"{sub.type} {sub.allowed} {sub.unit}".strip())
                fail(f"{path}.{sub.name}", f"missing{needs}; give {what}")
            if sub.default is not None:
                out[sub.name] = sub.default
            continue
        sub.check(given, lambda message, name=sub.name: fail(f"{path}.{name}", message))
        out[sub.name] = given
    return out


def parse_spec(algo: str, mapping, source: str = "hyperparameters",
               where: str = "") -> TrainingSpec:
    """Validate the hyperparameter entry ``mapping`` of ``algo`` (module docstring): a
    :class:`SpecError` in one line ``"<source>: <key>: <what is wrong>"``, sub-keys dotted
    and prefixed with ``where`` (a sweep's ``grid.hyperparams``, say)."""
    _check_algo(algo)

    def fail(key: str, message: str, *others: str):
        raise SpecError(f"{source}: {where + '.' if where else ''}{key}: {message}",
                        (key, *others))

    if not isinstance(mapping, dict):
        raise ValueError(f"{source}: {where or 'the entry'}: must be a mapping of keys, got "
                         f"{mapping!r}")
    training = {k.name: k for k in TRAINING_KEYS}
    sb3 = {k.name: k for k in sb3_keys(algo)}
    for name, value in mapping.items():
        if name in sb3:
            sb3[name].check(value, lambda message, name=name: fail(name, message))
        elif name in training:
            if algo not in training[name].algos:
                fail(name, f"only for {' or '.join(training[name].algos)}, not {algo}")
        elif name in RETIRED:
            fail(name, f"unknown key; {RETIRED[name]}")
        else:
            fail(name, f"unknown key of a {ALGO_CLASSES[algo]} entry; valid: "
                 f"{[k for k in training if algo in training[k].algos] + list(sb3)}")
    fields = {}
    for key in TRAINING_KEYS:
        value = mapping.get(key.name)
        if value is None:
            fields[key.name] = dict(key.default) if isinstance(key.default, dict) else \
                key.default
            continue
        key.check(value, lambda message, name=key.name: fail(name, message))
        if key.name == "interface":
            kind = value.get("kind")
            if kind is None:
                fail("interface.kind", f"missing; give one of {list(_interface_kinds())}")
            key.keys[0].check(kind, lambda message: fail("interface.kind", message))
            value = _mapping_keys(key, value, "interface", fail, kind)
        elif key.keys:
            value = _mapping_keys(key, value, key.name, fail)
        fields[key.name] = value
    if fields["env_kwargs"]:
        from envs.config import resolve_config

        try:
            resolve_config(fields["env_kwargs"])
        except (ValueError, TypeError) as err:
            fail("env_kwargs", str(err))
    if fields["warm_start"] is not None and fields["interface"] is None:
        fail("warm_start", "needs an interface: the expert acts through it", "interface")
    made = {name: LinearSchedule(linear_start(value))
            if name in SCHEDULED and isinstance(value, str) else value
            for name, value in mapping.items() if name in sb3}
    return TrainingSpec(source=source, algo=algo, sb3=made, raw=mapping, **fields)


def spec_path(algo: str, path: Path | str | None = None) -> Path:
    """The hyperparameter file: ``path`` as given, else the shipped one of ``algo``."""
    return Path(path) if path is not None else HYPERPARAMS_DIR / f"{algo}.yml"


def load_entry(algo: str, path: Path | str | None = None) -> tuple[str, dict]:
    """``(source, entry)``: the file's name in messages (``path`` as given, else
    ``train/hyperparams/<algo>.yml``) and its entry for the env id, else its ``default``."""
    from envs import ENV_ID

    _check_algo(algo)
    file = spec_path(algo, path)
    source = str(path) if path is not None else f"train/hyperparams/{algo}.yml"
    if not file.is_file():
        raise ValueError(f"hyperparameter file {str(file)!r} does not exist")
    try:
        table = yaml.safe_load(file.read_text()) or {}
    except yaml.YAMLError as err:
        raise ValueError(f"{source}: not valid YAML ({str(err).splitlines()[0]})") from None
    if not isinstance(table, dict):
        raise ValueError(f"{source}: a hyperparameter file maps env ids (or 'default') to "
                         f"entries, got {table!r}")
    entry = table.get(ENV_ID, table.get("default"))
    if not entry:
        raise ValueError(f"{source}: no entry for {ENV_ID!r} nor 'default'")
    return source, entry


def load_spec(algo: str, path: Path | str | None = None) -> TrainingSpec:
    """The validated entry of ``algo``'s hyperparameter file (``path``, else the shipped
    ``train/hyperparams/<algo>.yml``): :func:`load_entry`, then :func:`parse_spec`."""
    source, entry = load_entry(algo, path)
    return parse_spec(algo, entry, source)


def override(entry: dict, overrides: dict) -> dict:
    """``entry`` with ``overrides``: a key replaces the entry's whole, a dotted one
    (``interface.rate``) the sub-key of the entry's mapping (made when absent)."""
    out = dict(entry)
    for name, value in overrides.items():
        head, dot, sub = name.partition(".")
        if dot:
            inner = out.get(head)
            out[head] = {**(inner if isinstance(inner, dict) else {}), sub: value}
        else:
            out[name] = value
    return out


def _describe(key: Key, algos: bool) -> str:
    """``type allowed unit, kinds, algorithms (with ``algos``), default: doc`` of a key."""
    choices = () if callable(key.choices) else key.choices
    head = " | ".join(choices) if choices else " ".join(
        p for p in (key.type, key.allowed, key.unit) if p)
    if key.kinds:
        head += f", {' or '.join(key.kinds)}"
    if algos and key.algos != ALGOS:
        head += f", {' or '.join(ALGO_CLASSES[a] for a in key.algos)} only"
    if key.default == REQUIRED:
        head += ", required"
    elif key.default is not None and key.default != {}:
        default = yaml.safe_dump(key.default, default_flow_style=True).strip()
        head += f", default {default.removesuffix('...').strip()}"
    return f"{head}: {key.doc}" if key.doc else head


def key_table(algo: str, sb3: bool = False, width: int = 92) -> str:
    """The keys of ``algo``'s files as text lines, a key and its description each (wrapped
    to ``width``, sub-keys indented): :data:`TRAINING_KEYS`, and with ``sb3`` the SB3
    arguments (:func:`sb3_keys`). ``ppo.yml``'s header holds ``key_table("ppo", width=88)``
    with ``"#   "`` before each line (tests/test_spec.py)."""
    _check_algo(algo)
    column = 22
    lines: list[str] = []

    def add(key: Key, depth: int, algos: bool) -> None:
        name = "  " * depth + key.name
        pad = max(column - len(name), 2)
        lines.extend(textwrap.wrap(_describe(key, algos), width - 2,
                                   initial_indent=name + " " * pad,
                                   subsequent_indent=" " * column,
                                   break_long_words=False, break_on_hyphens=False))
        for sub in key.keys:
            add(sub, depth + 1, algos)

    for key in TRAINING_KEYS:
        if algo in key.algos:
            add(key, 0, True)
    if sb3:
        for key in sb3_keys(algo):
            add(key, 0, False)
    return "\n".join(lines)
