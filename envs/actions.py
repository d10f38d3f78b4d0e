"""The env's action modes: each mode's action space and its map to the pressure command,
defined here once (the single env, the vector envs, the controllers and the rate-action
training wrappers import them; the compiled control period calls :func:`command`).

``action_mode`` (config key):

* ``"pressure"``: ``Box(-1, 1, (1,))``; the command ``P = (clip(a, -1, 1) + 1)/2 * p_max``.
* ``"pressure_rate"``: ``Box(-1, 1, (1,))``; the command moves from the applied pressure
  ``P_applied`` by at most ``max_pressure_step * p_max`` per control period:
  ``P = clip(P_applied + max_pressure_step * p_max * clip(u, -1, 1), 0, p_max)``.
* ``"valve"``: ``Discrete(3)``, the inlet/outlet valve pair of an ABS 3/3 modulator:
  ``0`` dump (``P = 0``: outlet open), ``1`` hold (``P = HOLD``: both closed, the
  applied pressure stays), ``2`` build (``P = p_max``, the supply pressure: inlet open).
  The modulator's rate limits set how fast the pressure moves (``actuator="hydraulic"``
  is required: ``MODE_NEEDS``).

What a mode needs of the rest of the config is in ``MODE_NEEDS``, checked by
:func:`check_action_mode` (which :func:`envs.config.resolve_config` calls).

The inverse maps (:func:`action_for_pressure`) give the action that commands a wanted
pressure, for controllers that compute pressures and for the rate-action wrappers.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np
from gymnasium import spaces

from .core import HOLD

ACTION_MODES = ("pressure", "pressure_rate", "valve")
MODE_PRESSURE, MODE_PRESSURE_RATE, MODE_VALVE = range(3)  # ids in the compiled map
VALVE_DUMP, VALVE_HOLD, VALVE_BUILD = range(3)
VALVE_ACTIONS = ("dump", "hold", "build")
# What a mode needs of the rest of the config: mode -> ((key, value, why), ...).
MODE_NEEDS = {
    "valve": (("actuator", "hydraulic", "the valves' flow is the modulator's build_rate and "
               "dump_rate"),),
}


def mode_id(mode: str) -> int:
    """The compiled map's id of ``mode`` (a ``ValueError`` lists the valid modes)."""
    if mode not in ACTION_MODES:
        raise ValueError(f"config key 'action_mode' must be one of {list(ACTION_MODES)}, got "
                         f"{mode!r}")
    return ACTION_MODES.index(mode)


def check_action_mode(config: dict) -> int:
    """The compiled map's id of ``config["action_mode"]``, after checking that the config
    has what the mode needs (``MODE_NEEDS``); a one-line ``ValueError`` names the mode,
    the key it needs, its value and why otherwise."""
    mode = config["action_mode"]
    m = mode_id(mode)
    for key, value, why in MODE_NEEDS.get(mode, ()):
        if config[key] != value:
            raise ValueError(f"config key 'action_mode' {mode!r} needs {key}={value!r} ({why}), "
                             f"got {key}={config[key]!r}")
    return m


def action_space(mode: str) -> spaces.Space:
    """The action space of one car in ``mode``."""
    if mode_id(mode) == MODE_VALVE:
        return spaces.Discrete(3)
    return spaces.Box(-1.0, 1.0, (1,), np.float32)


# Plain IEEE arithmetic, given in full so that a caller compiled with the core's
# multiply-add fusion does not pass it on (numba inherits unset options from the caller).
@nb.njit(cache=True, forceinline=True, _nrt=False, fastmath=False, error_model="python")
def command(mode, a, applied, p_max, max_step):
    """The pressure command [psi] of action ``a`` (a float: the Box's number or the
    valve's 0, 1, 2) in mode id ``mode`` at applied pressure ``applied`` [psi] (module
    docstring; ``HOLD`` for the valve's hold)."""
    if mode == MODE_PRESSURE_RATE:
        u = min(max(a, -1.0), 1.0)
        return min(max(applied + max_step * p_max * u, 0.0), p_max)
    if mode == MODE_VALVE:
        return 0.0 if a < 0.5 else (HOLD if a < 1.5 else p_max)
    return (min(max(a, -1.0), 1.0) + 1.0) * (0.5 * p_max)


@nb.njit(cache=True)
def commands(mode, actions, applied, p_max, max_step):
    """:func:`command` of each of ``actions[N]`` at ``applied[N]`` [psi] (float64 arrays)."""
    out = np.empty(actions.size)
    for i in range(actions.size):
        out[i] = command(mode, actions[i], applied[i], p_max, max_step)
    return out


def box_action(pressure, p_max: float) -> np.ndarray:
    """``pressure`` mode's action ``2 P/p_max - 1`` for pressures ``P[N]`` [psi], float32
    of shape (N, 1)."""
    p = np.asarray(pressure, dtype=np.float64).reshape(-1, 1)
    return (2.0 * p / p_max - 1.0).astype(np.float32)


def rate_action(pressure, applied, p_max: float, max_step: float) -> np.ndarray:
    """``pressure_rate`` mode's action ``clip((P - P_applied)/(max_step p_max), -1, 1)``
    towards pressures ``P[N]`` from ``applied[N]`` [psi], float32 of shape (N, 1)."""
    p = np.asarray(pressure, dtype=np.float64).reshape(-1, 1)
    now = np.asarray(applied, dtype=np.float64).reshape(-1, 1)
    return np.clip((p - now) / (max_step * p_max), -1.0, 1.0).astype(np.float32)


def valve_action(pressure, applied, build_step: float, dump_step: float) -> np.ndarray:
    """``valve`` mode's action towards pressures ``P[N]`` from ``applied[N]`` [psi]:
    build where ``P`` exceeds ``P_applied`` by more than half a period's build
    ``build_step`` [psi], dump where it is below by more than half a period's dump
    ``dump_step``, hold otherwise; int64 of shape (N,)."""
    p = np.asarray(pressure, dtype=np.float64).reshape(-1)
    now = np.asarray(applied, dtype=np.float64).reshape(-1)
    valve = np.full(p.shape, VALVE_HOLD, dtype=np.int64)
    valve[p - now > 0.5 * build_step] = VALVE_BUILD
    valve[now - p > 0.5 * dump_step] = VALVE_DUMP
    return valve


def valve_steps(config: dict) -> tuple[float, float]:
    """A control period's build and dump [psi] at the resolved ``config``'s modulator
    rates: ``(build_rate * control_dt, dump_rate * control_dt)``."""
    dt = config["control_dt"]
    return config["build_rate"] * dt, config["dump_rate"] * dt


def action_for_pressure(mode: str, pressure, applied, config: dict) -> np.ndarray:
    """The actions that command pressures ``pressure[N]`` [psi] from ``applied[N]`` [psi]
    in ``mode`` under the resolved ``config`` (its ``p_max``, ``max_pressure_step``,
    ``control_dt`` and modulator rates): :func:`box_action`, :func:`rate_action` or
    :func:`valve_action` (with a period's build and dump at the rates)."""
    m = mode_id(mode)
    if m == MODE_PRESSURE:
        return box_action(pressure, config["p_max"])
    if m == MODE_PRESSURE_RATE:
        return rate_action(pressure, applied, config["p_max"], config["max_pressure_step"])
    return valve_action(pressure, applied, *valve_steps(config))


def _shown(action) -> str:
    shown = " ".join(repr(action).split())
    return shown if len(shown) <= 60 else shown[:57] + "..."


def action_value(mode: int, action) -> float:
    """The one number of a single car's ``action`` in mode id ``mode``: any finite number
    for the Box modes (a float, a 1-element list or an array of shape (1,)), 0, 1 or 2
    for ``valve`` (an int, a NumPy integer, a 0-d or (1,) array); a ``ValueError`` naming
    the action and the accepted forms otherwise (NaN, infinity, other shapes, strings,
    booleans, complex numbers, ``None``)."""
    try:
        values = np.asarray(action)
    except (ValueError, TypeError):  # ragged nested lists
        values = None
    if values is not None and values.shape in ((), (1,)) and values.dtype.kind in "iuf":
        a = float(values.item())
        if mode == MODE_VALVE and a in (0.0, 1.0, 2.0):
            return a
        if mode != MODE_VALVE and math.isfinite(a):
            return a
    if mode == MODE_VALVE:
        raise ValueError(
            "action must be one valve action: 0 (dump), 1 (hold) or 2 (build), as an int or "
            f"an array of shape () or (1,); got {_shown(action)} ({type(action).__name__})"
        )
    raise ValueError(
        "action must be one finite number: a float, a 1-element list or an array of "
        f"shape (1,) (clipped to [-1, 1]); got {_shown(action)} ({type(action).__name__})"
    )


def check_valves(actions: np.ndarray) -> None:
    """A ``ValueError`` naming the sub-envs whose entry of ``actions[N, 1]`` is not a valve
    action (0, 1 or 2)."""
    a = actions[:, 0]
    bad = np.flatnonzero((a != 0.0) & (a != 1.0) & (a != 2.0))
    if bad.size:
        raise ValueError(
            f"valve actions must be 0 (dump), 1 (hold) or 2 (build); sub-envs "
            f"{bad[:8].tolist()} got {a[bad[:8]].tolist()}" + (" ..." if bad.size > 8 else "")
        )
