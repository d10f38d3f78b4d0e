"""The compiled control period of an episode batch, and what binds a friction model into
compiled code.

A period is one compiled call per model class (:func:`episode_entry`): the action's
pressure command, the core, then the reward terms, the observation and the ``info``
values of every car (the single env, the vector env and the SB3 adapter all go through
it, so a car gives the same bits whichever of them runs it). :func:`model_binding`,
:func:`compile_notice` and ``SOURCES_STAMP`` serve this entry and the
:class:`envs.simulator.Simulator`'s.

Layout: ``info[N_INFO, N]`` holds, per car, the ``INFO_KEYS`` values (``locked`` as 0 or
1), the ``REWARD_TERMS`` and the weighted reward; ``observation[N, 5]`` (float32) the
observation in the order of :data:`envs.observation.OBSERVATION_NAMES`, clipped to
``[OBS_LOW, OBS_HIGH]``. The episode constants ``rc`` are listed by ``RC_FIELDS``.

No ``fastmath`` in the read-outs: the arithmetic is the plain IEEE one of the formulas
below (docs/model.md and the env's docstring), so that it can be checked against numpy bit
for bit.
"""

from __future__ import annotations

import math
import sys
import zlib
from contextlib import contextmanager
from pathlib import Path

import numba as nb
import numpy as np
from numba.core import event, types

from observer.kernel import E_Y, MU_HAT, N_OBS, OMEGA_HAT, OMEGA_MEAS, V_HAT

from . import core
from .actions import command, mode_id
from .friction.base import KERNEL_USER, FrictionModel
from .friction.registry import FRICTION_MODELS
from .road import pieces_now

OBS_WHEEL, OBS_MU_HAT, OBS_V_HAT, OBS_SLIP_HAT, OBS_PRESSURE = range(5)  # the slots
# With a peak estimator, its three slots follow (envs.peak_kernel.PEAK_NAMES; filled by
# envs.batch after the compiled call).
OBS_LAMBDA_STAR_HAT, OBS_MU_MAX_HAT, OBS_LAMBDA_STAR_STD = range(5, 8)
OBS_LOW = np.array([0.0, -3.0, -1.0, -1.0, 0.0], dtype=np.float32)
OBS_HIGH = np.array([2.0, 3.0, 2.0, 1.0, 1.0], dtype=np.float32)
INFO_KEYS = (
    "v", "omega", "slip", "mu", "mu_hat", "v_hat", "omega_hat", "omega_measured",
    "slip_hat", "e_y", "distance", "time", "theta", "pressure", "locked",
)
REWARD_TERMS = ("distance", "lock", "pressure_rate", "energy")
(
    I_V, I_OMEGA, I_SLIP, I_MU, I_MU_HAT, I_V_HAT, I_OMEGA_HAT, I_OMEGA_MEAS, I_SLIP_HAT,
    I_E_Y, I_DISTANCE, I_TIME, I_THETA, I_PRESSURE, I_LOCKED,
) = range(15)
I_TERMS = len(INFO_KEYS)  # first reward term
I_REWARD = I_TERMS + len(REWARD_TERMS)
N_INFO = I_REWARD + 1

RC_FIELDS = (
    "p_max", "control_dt", "lock_slip", "reward_distance_weight", "reward_lock_weight",
    "reward_pressure_rate_weight", "reward_energy_weight", "v_scale", "r", "truth",
    "action_mode", "max_pressure_step",
)
RC_P_MAX, RC_CONTROL_DT, RC_LOCK_SLIP, RC_W_DISTANCE, RC_W_LOCK, RC_W_RATE, RC_W_ENERGY = (
    range(7)
)
RC_V_SCALE, RC_R, RC_TRUTH, RC_ACTION_MODE, RC_MAX_STEP = 7, 8, 9, 10, 11

# Rows of the ``prev[3, N]`` scratch: the state a period starts from.
P_V, P_X, P_PB = range(3)


def episode_constants(config: dict, r: float) -> np.ndarray:
    """``rc`` from a resolved config and the wheel radius ``r`` [m] (``truth``: 1 when
    the observation holds the truth instead of the estimates; ``action_mode``: its id,
    :func:`envs.actions.mode_id`)."""
    extra = {"r": r, "truth": float(config["observation"] == "truth"),
             "action_mode": float(mode_id(config["action_mode"]))}
    return np.array([extra[k] if k in extra else config[k] for k in RC_FIELDS],
                    dtype=np.float64)


# The read-outs' compile options, given in full so that a caller compiled with other
# options (the core's multiply-add fusion) does not pass them on: plain IEEE arithmetic.
_PLAIN = {"_nrt": False, "fastmath": False, "error_model": "python"}


@nb.njit(cache=True, inline="always")
def _clip(x, low, high):
    """``x`` clipped to ``[low, high]`` (the bounds are numba constants: the arrays
    ``OBS_LOW`` and ``OBS_HIGH`` are frozen in at compile time)."""
    return min(max(x, float(low)), float(high))


@nb.njit(cache=True, **_PLAIN)
def read_state(plant, obs, theta, rc, info, observation, i):
    """The state read-outs of car ``i`` (its ``INFO_KEYS`` and observation); returns
    whether it is locked (``slip > lock_slip``)::

        slip     = (v - r*omega)/v
        slip_hat = (v_hat' - r*omega_measured)/v_hat',  v_hat' = max(v_hat, 1e-3 m/s)

    The observation holds ``mu_hat``, ``v_hat`` and ``slip_hat``, or with ``rc[RC_TRUTH]``
    the true ``mu``, ``v`` and ``slip`` in the same slots (the wheel speed stays the
    measured one)."""
    r = rc[RC_R]
    v = plant[i, core.V]
    omega = plant[i, core.OMEGA]
    slip = (v - r * omega) / v
    omega_m = obs[i, OMEGA_MEAS]
    v_hat = obs[i, V_HAT]
    v_hat_pos = max(v_hat, 1e-3)
    slip_hat = (v_hat_pos - r * omega_m) / v_hat_pos
    pb = plant[i, core.PB]
    locked = slip > rc[RC_LOCK_SLIP]
    info[I_V, i] = v
    info[I_OMEGA, i] = omega
    info[I_SLIP, i] = slip
    info[I_MU, i] = plant[i, core.MU]
    info[I_MU_HAT, i] = obs[i, MU_HAT]
    info[I_V_HAT, i] = v_hat
    info[I_OMEGA_HAT, i] = obs[i, OMEGA_HAT]
    info[I_OMEGA_MEAS, i] = omega_m
    info[I_SLIP_HAT, i] = slip_hat
    info[I_E_Y, i] = obs[i, E_Y]
    info[I_DISTANCE, i] = plant[i, core.X]
    info[I_TIME, i] = plant[i, core.T]
    info[I_THETA, i] = theta[i]
    info[I_PRESSURE, i] = pb
    info[I_LOCKED, i] = 1.0 if locked else 0.0
    scale = rc[RC_V_SCALE]
    truth = rc[RC_TRUTH] > 0.5
    mu_o = plant[i, core.MU] if truth else obs[i, MU_HAT]
    v_o = v if truth else v_hat
    slip_o = slip if truth else slip_hat
    observation[i, OBS_WHEEL] = _clip(r * omega_m / scale, OBS_LOW[0], OBS_HIGH[0])
    observation[i, OBS_MU_HAT] = _clip(mu_o, OBS_LOW[1], OBS_HIGH[1])
    observation[i, OBS_V_HAT] = _clip(v_o / scale, OBS_LOW[2], OBS_HIGH[2])
    observation[i, OBS_SLIP_HAT] = _clip(slip_o, OBS_LOW[3], OBS_HIGH[3])
    observation[i, OBS_PRESSURE] = _clip(pb / rc[RC_P_MAX], OBS_LOW[4], OBS_HIGH[4])
    return locked


@nb.njit(cache=True, **_PLAIN)
def read_reset(plant, obs, theta, rc, info, observation, i):
    """Read-outs of car ``i`` at the start of an episode: reward terms and reward 0."""
    read_state(plant, obs, theta, rc, info, observation, i)
    for k in range(I_TERMS, N_INFO):
        info[k, i] = 0.0


@nb.njit(cache=True, **_PLAIN)
def read_period(plant, obs, theta, rc, v0, d_ref, prev, info, observation, lo, hi):
    """Read-outs of cars ``lo`` to ``hi - 1`` after a period that started from ``prev``;
    the terms (the env's docstring) and their weighted sum ``w_d*distance + w_l*lock +
    w_p*pressure_rate + w_e*energy``::

        distance      = -(x - x_prev)/d_ref,       d_ref = v0^2/(2 g)
        lock          = -control_dt if locked else 0
        pressure_rate = -|pb - pb_prev|/p_max
        energy        = (v_prev^2 - v^2)/v0^2
    """
    for i in range(lo, hi):
        locked = read_state(plant, obs, theta, rc, info, observation, i)
        v = plant[i, core.V]
        v_prev = prev[P_V, i]
        distance = -(plant[i, core.X] - prev[P_X, i]) / d_ref[i]
        lock = -rc[RC_CONTROL_DT] if locked else -0.0
        rate = -abs(plant[i, core.PB] - prev[P_PB, i]) / rc[RC_P_MAX]
        energy = (v_prev * v_prev - v * v) / (v0[i] * v0[i])
        info[I_TERMS, i] = distance
        info[I_TERMS + 1, i] = lock
        info[I_TERMS + 2, i] = rate
        info[I_TERMS + 3, i] = energy
        info[I_REWARD, i] = (
            rc[RC_W_DISTANCE] * distance
            + rc[RC_W_LOCK] * lock
            + rc[RC_W_RATE] * rate
            + rc[RC_W_ENERGY] * energy
        )


@nb.njit(cache=True, _nrt=False)
def all_finite(actions):
    """Whether every entry of ``actions[N, 1]`` is finite."""
    for i in range(actions.shape[0]):
        if not math.isfinite(actions[i, 0]):
            return False
    return True


def _sources_stamp() -> int:
    """A checksum of the modules whose compiled code the cached entries hold besides
    their own (numba keys a cached function by its own file only, and a cached closure
    also by the values it holds, which include this stamp): an edit to the core, the
    action map or the road lookup compiles the entries again."""
    here = Path(__file__).resolve().parent
    return zlib.crc32(b"".join((here / name).read_bytes()
                               for name in ("core.py", "actions.py", "road.py")))


SOURCES_STAMP = _sources_stamp()


def model_binding(model_cls: type[FrictionModel]) -> tuple:
    """``(kernel_id, compiled force, has_state)``: what :func:`envs.core.advance` needs to
    know of a friction model class, for compiled closures to bind as constants. A
    built-in kernel never calls ``force`` (the core has the formula): None then, so that
    the closures hold only numbers and numba caches them on disk."""
    kid = model_cls.kernel_id
    force = model_cls.compiled()[1] if kid == KERNEL_USER else None
    return kid, force, model_cls.has_state


class _CompileNotice(event.Listener):
    """Says once on stderr that ``what`` is being compiled, at the first compile that
    numba starts (its ``numba:compile`` event: a cache miss, never a load from the disk
    cache)."""

    compiled = 0  # kernels this process has compiled: the first one also compiles the
    # helpers every model shares

    def __init__(self, what: str, cached: bool) -> None:
        self.what = what
        self.cached = cached
        self.said = False

    def on_start(self, event) -> None:
        if self.said:
            return
        self.said = True
        about = 12 if _CompileNotice.compiled == 0 else 6  # 2-core CI machine
        _CompileNotice.compiled += 1
        after = "cached afterwards" if self.cached else "again in every process"
        print(f"envs: compiling {self.what} (first use, about {about} s; {after})",
              file=sys.stderr, flush=True)

    def on_end(self, event) -> None:
        pass


@contextmanager
def compile_notice(what: str, cached: bool = True):
    """Within the block, if numba compiles anything, say once on stderr that ``what`` is
    being compiled (``"the lugre_pseudo_static kernel"``) and that it takes seconds;
    nothing when it all comes from numba's disk cache. ``cached``: whether numba keeps
    the result on disk (not for a user model's kernel)."""
    with event.install_listener("numba:compile", _CompileNotice(what, cached)):
        yield


def kernel_name(model_cls: type[FrictionModel], threaded: bool = False) -> str:
    """How :func:`compile_notice` names a model's kernel."""
    kind = "threaded " if threaded else ""
    if model_cls.kernel_id == KERNEL_USER:
        return f"the {kind}kernel of user model {model_cls.name!r}"
    return f"the {kind}{model_cls.name} kernel"


_ENTRIES: dict[tuple, object] = {}

_F1, _F2, _F3 = types.float64[::1], types.float64[:, ::1], types.float64[:, :, ::1]
_PIECES = types.Tuple((types.int64[::1], _F2, _F3))  # (rows, starts, values)
# The types of :func:`episode_entry`'s arguments, as a batch gives them (envs.batch:
# ``BrakingBatch._args``): C-contiguous float64 arrays, float32 observations, int64 bounds.
ENTRY_TYPES = (
    _F1, _F1, _F2, _F2, _F2, _F1, _F1, _F2, _F2, _F2, _F1, _F1, _F2, _F1, _F1, _F1, _F2, _F2,
    types.float32[:, ::1], types.int64[::1], _PIECES, _PIECES,
)


def compiled_overload(dispatcher, args: tuple):
    """The compiled function of numba ``dispatcher`` for the types of ``args`` (compiled
    already), callable from Python without the dispatcher's type resolution of every
    argument on every call (22 of them for :func:`episode_entry`). Only for arguments of
    those same types (dtype, dimensions, layout): the overload does not check them."""
    return dispatcher.overloads[tuple(nb.typeof(a) for a in args)].entry_point


def episode_entry(model_cls, threaded: bool = False):
    """The compiled control period of an episode batch for one friction model class::

        step(fp, veh, oc, plant, obs, cmd, theta, surface, noise, settings, st, ob,
             actions, rc, v0, d_ref, prev, info, observation, bounds, theta_pieces,
             surface_pieces)

    first sets the theta and surface records of the cars on a road profile to the piece
    in force at each car's distance (``*_pieces``: the ``(rows, starts, values)`` of
    :func:`envs.road.pieces_now`; no rows: none), then maps ``actions[N, 1]`` (finite) to
    the pressure command ``cmd`` of the config's action mode
    (:func:`envs.actions.command`), runs the core (:func:`envs.core.advance`) and
    :func:`read_period`, on each group of cars ``[bounds[c], bounds[c + 1])`` in turn
    (the groups of :class:`envs.batch.BrakingBatch`), or, when ``threaded``, on numba's
    threads at once (``parallel=True``: one fork and join per period). Group
    ``c`` runs with its own observer constants ``oc[c]`` and settings ``settings[c]``
    (rows of ``(groups, N_OC)`` and ``(groups, N_SETTINGS)`` arrays), so that one call
    steps cars of different observers and wheel-speed noise. ``st``
    and ``ob`` are the core's scratch as flat arrays of ``N_SCRATCH*N`` and ``N_OBS*N``
    floats; a group works on its own contiguous piece of them. The cars are independent
    and each group is a batch of the same kernel, so the grouping and the threads change
    no bit of the result.

    It calls the core itself, not the Simulator's entry. For a built-in kernel the entry
    holds only numbers (:func:`model_binding`) and numba caches it on disk with the core;
    a user model's is compiled once per process.

    The entry is compiled (or loaded from numba's cache) here, for the argument types of
    a batch (``ENTRY_TYPES``), once per model class, threading and process; a compile
    says so once on stderr (:func:`compile_notice`)."""
    key = (model_cls, threaded)
    if key not in _ENTRIES:
        kid, force, has_state = model_binding(model_cls)
        make = _threaded_entry if threaded else _serial_entry
        step = make(kid, force, has_state)
        with compile_notice(kernel_name(model_cls, threaded), cached=force is None):
            step.compile(ENTRY_TYPES)
        _ENTRIES[key] = step
    return _ENTRIES[key]


def compile_ahead(models=None, threaded: bool = False) -> None:
    """Compile (or load from numba's disk cache) the episode entry of each friction model
    named in ``models`` (default: every registered one), so that no env compiles later
    in this process, nor, the cache being on disk, in the next ones."""
    names = list(FRICTION_MODELS) if models is None else list(models)
    for name in names:
        episode_entry(FRICTION_MODELS[name], threaded)


@nb.njit(inline="always")
def _commands(lo, hi, plant, cmd, actions, rc, prev):
    """The pressure commands of cars ``[lo, hi)`` and the state their period starts from."""
    mode = int(rc[RC_ACTION_MODE])
    for i in range(lo, hi):
        cmd[i] = command(mode, actions[i, 0], plant[i, core.PB], rc[RC_P_MAX], rc[RC_MAX_STEP])
        prev[P_V, i] = plant[i, core.V]
        prev[P_X, i] = plant[i, core.X]
        prev[P_PB, i] = plant[i, core.PB]


@nb.njit(inline="always")
def _scratch(st, ob, lo, hi):
    """The core's scratch of cars ``[lo, hi)``: their pieces of the flat ``st`` and ``ob``."""
    m = hi - lo
    return (st[core.N_SCRATCH * lo : core.N_SCRATCH * hi].reshape((core.N_SCRATCH, m)),
            ob[N_OBS * lo : N_OBS * hi].reshape((N_OBS, m)))


# Two factories, not one with ``parallel=threaded``: numba keys a cached closure by its
# code and the values it holds, not by its compile options. The model's id is used in
# the closure itself (not handed to a helper) so that the core sees it as a constant.
def _serial_entry(kid, force, has_state):
    stamp = SOURCES_STAMP

    @nb.njit(cache=force is None, **core.KERNEL_OPTIONS)
    def step(fp, veh, oc, plant, obs, cmd, theta, surface, noise, settings, st, ob, actions, rc,
             v0, d_ref, prev, info, observation, bounds, theta_pieces, surface_pieces):
        _ = stamp  # a value of the closure: part of numba's cache key
        distance = plant[:, core.X]
        pieces_now(distance, *theta_pieces, theta.reshape((theta.size, 1)))
        pieces_now(distance, *surface_pieces, surface)
        for c in range(bounds.size - 1):
            lo, hi = bounds[c], bounds[c + 1]
            _commands(lo, hi, plant, cmd, actions, rc, prev)
            st_c, ob_c = _scratch(st, ob, lo, hi)
            core.advance_inline(kid, force, fp, has_state, veh, oc[c], plant[lo:hi],
                                obs[lo:hi], cmd[lo:hi], theta[lo:hi], surface[lo:hi],
                                noise[lo:hi], settings[c], st_c, ob_c)
            read_period(plant, obs, theta, rc, v0, d_ref, prev, info, observation, lo, hi)

    return step


def _threaded_entry(kid, force, has_state):
    stamp = SOURCES_STAMP

    @nb.njit(_nrt=False, parallel=True, cache=force is None)
    def step(fp, veh, oc, plant, obs, cmd, theta, surface, noise, settings, st, ob, actions, rc,
             v0, d_ref, prev, info, observation, bounds, theta_pieces, surface_pieces):
        _ = stamp  # a value of the closure: part of numba's cache key
        distance = plant[:, core.X]
        pieces_now(distance, *theta_pieces, theta.reshape((theta.size, 1)))
        pieces_now(distance, *surface_pieces, surface)
        for c in nb.prange(bounds.size - 1):
            lo, hi = bounds[c], bounds[c + 1]
            _commands(lo, hi, plant, cmd, actions, rc, prev)
            st_c, ob_c = _scratch(st, ob, lo, hi)
            core.advance(kid, force, fp, has_state, veh, oc[c], plant[lo:hi], obs[lo:hi],
                         cmd[lo:hi], theta[lo:hi], surface[lo:hi], noise[lo:hi], settings[c],
                         st_c, ob_c)
            read_period(plant, obs, theta, rc, v0, d_ref, prev, info, observation, lo, hi)

    return step
