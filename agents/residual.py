"""Residual actions on ``peak_seeking``: the agent nudges the extremum seeker's slip target.

Every control period the seeker (:class:`agents.controllers.PeakSeeking`, default
parameters) first updates its slope estimate with the observation; the agent sees the
observation (scaled, with its history, as the rate interface's: :mod:`agents.pressure_rate`)
and two inputs of the seeker,

    seeker_target  (target - 0.2) / 0.1    the slip target before the dither,
    seeker_climb   clip(b / scale, -1, 1)  the normalised slope it climbs,

and its action ``u`` in [-1, 1] moves the target on top of the seeker's own step, by a
nudge and by scaling that step::

    target += gain*dt*climb*G**u + rate*dt*u,   within [s_min, s_max = lock_slip - slip_margin]

(``G``: ``residual_gain``, 1 by default: no scaling; ``rate``: ``residual_rate``, 0 when
only ``G`` is given). The scaling only speeds up or slows down the seeker along its own
slope estimate: where that estimate is 0 (in the warm-up, or at a flat peak) it does
nothing, so an agent with ``rate`` 0 cannot lead the target against the evidence.

then the seeker's PI brakes to ``clip(target + offset*u, s_min, s_max)`` plus the
dither (``offset`` 0 by default: the nudge alone). ``u = 0`` is ``peak_seeking`` itself,
so a fresh policy (SB3 starts its action mean near 0) stops as the seeker does, and what
the agent learns is where to lead it: down at once on a slippery road, up on a curve
whose peak lies high, and faster than the dither can tell after a surface change.
Because the nudge moves the target, a state, its effect lasts; the seeker climbs on from
wherever the agent puts it. The offset acts at once and is not kept: the seeker's climb,
measured where the slip is, cancels a lasting offset, so it shapes the transients only.
The seeker runs with ``tau_mu`` 0 (the env's default; the policy does not know the
env's observer).

On the valves (the env's ``action_mode="valve"``, :mod:`envs.actions`) the residual is
discrete, for a categorical head: the agent's action ``a`` in ``Discrete(3)`` is
``u = a - 1`` (0 lowers the target, 1 is the seeker's own, 2 raises it), and the seeker's
pressure goes to the valves through the env's pressure-to-valve map
(:func:`envs.actions.valve_action`, with a period's build and dump ``valve_steps``
[psi]). ``a = 1`` is ``peak_seeking`` in the valve mode to the bit.

With ``privileged_critic`` the training VecEnv gives the critic two more inputs that the
env does not observe (``PRIVILEGED_INPUTS``, clipped to +-5)::

    oracle_slip  (s_best - 0.2) / 0.1      the best slip now,
    oracle_gap   (s_best - target) / 0.1   how far the seeker's target lies from it,

``s_best`` the target of :class:`agents.controllers.PeakTrackingOracle` (the argmax of the
car's true steady friction at its true speed and road), at most ``s_max``. The actor's
features mask them (:class:`agents.asymmetric.AsymmetricActorCriticPolicy`), so the
trained policy acts on the observation alone; on the plain env it is given zeros there.

The interface, ``rate``, ``G``, ``offset``, ``p_max``, ``control_dt``, ``lock_slip``,
``valve_steps`` and ``privileged_critic`` included, is saved with the model.
"""

from __future__ import annotations

from dataclasses import dataclass
from types import SimpleNamespace

import numpy as np

from envs.actions import VALVE_HOLD, box_action, check_valves, valve_action
from envs.readout import OBS_PRESSURE
from observer.params import ObserverParams

from .controllers import PeakSeeking, PeakTrackingOracle
from .pressure_rate import ObservationScale, PressureRateVecEnv, RatePolicy, check_number

TARGET_CENTER, TARGET_SPREAD = 0.2, 0.1  # [-] the seeker_target input's affine map
INPUTS = ("seeker_target", "seeker_climb")  # what the agent sees besides the observation
PRIVILEGED_INPUTS = ("oracle_slip", "oracle_gap")  # what only the critic sees (module doc)
PRIVILEGED_BOUND = 5.0  # [-] |input| at most


def check_rate(rate: float, gain: float = 1.0) -> float:
    """``rate`` [1/s] as a float > 0 (>= 0 with a ``gain`` > 1), else ``ValueError`` naming
    the value."""
    if gain > 1.0:
        return check_number("residual_rate", rate, lambda x: x >= 0,
                            "a number >= 0 [1/s] with residual_gain")
    return check_number("residual_rate", rate, lambda x: x > 0,
                        "a number > 0 [1/s] (or >= 0 with residual_gain > 1)")


def check_gain(gain: float) -> float:
    """``gain`` (the climb's scale at ``u = 1``) as a float in [1, 100], else
    ``ValueError`` naming the value."""
    return check_number("residual_gain", gain, lambda x: 1 <= x <= 100,
                        "a number in [1, 100] (1: no scaling)")


def check_offset(offset: float) -> float:
    """``offset`` [-] as a float in [0, 0.5), else ``ValueError`` naming the value."""
    return check_number("residual_offset", offset, lambda x: 0 <= x < 0.5,
                        "a number in [0, 0.5)")


def check_penalty(penalty: float) -> float:
    """``penalty`` (per period, at ``|u| = 1``) as a float >= 0, else ``ValueError``
    naming the value."""
    return check_number("residual_penalty", penalty, lambda x: x >= 0, "a number >= 0")


def check_valve_steps(valve_steps) -> tuple[float, float] | None:
    """``valve_steps`` (a period's build and dump [psi], both > 0) as a float pair, or
    None; else ``ValueError`` naming the value."""
    if valve_steps is None:
        return None
    if isinstance(valve_steps, (list, tuple)) and len(valve_steps) == 2:
        return tuple(check_number("valve_steps", x, lambda v: v > 0, "two numbers > 0 [psi]")
                     for x in valve_steps)
    raise ValueError(f"valve_steps must be two numbers > 0 [psi], got {valve_steps!r}")


class SeekerResidual:
    """The seeker and the residual map of the module doc, for a batch of cars; on the
    valves when ``valve_steps`` (build, dump [psi per period]) is given."""

    def __init__(self, rate: float, p_max: float, control_dt: float, lock_slip: float,
                 offset: float = 0.0, valve_steps=None, gain: float = 1.0) -> None:
        self.gain = check_gain(gain)
        self.rate = check_rate(rate, self.gain)
        self.offset = check_offset(offset)
        self.valve_steps = check_valve_steps(valve_steps)
        self.p_max = float(p_max)
        self.dt = float(control_dt)
        config = {"p_max": self.p_max, "control_dt": self.dt, "action_mode": "pressure",
                  "lock_slip": float(lock_slip), "observer": ObserverParams()}
        self.seeker = PeakSeeking(SimpleNamespace(config=config))

    def inputs(self, obs: np.ndarray, starts: np.ndarray) -> np.ndarray:
        """The seeker's inputs (``INPUTS``, float32 (N, 2)) after it has seen ``obs``
        (``starts``: the rows whose episode begins at ``obs``)."""
        rows = np.asarray(obs, dtype=np.float64).reshape(-1, obs.shape[-1])
        climb = self.seeker.observe(rows, starts)
        target = (self.seeker.target - TARGET_CENTER) / TARGET_SPREAD
        return np.column_stack([target, climb]).astype(np.float32)

    def residual(self, actions) -> np.ndarray:
        """The residual ``u`` in [-1, 1] of the agent's ``actions``: clipped, or on the
        valves the class minus one."""
        u = np.asarray(actions, dtype=np.float64).reshape(-1)
        if self.valve_steps is None:
            return np.clip(u, -1.0, 1.0)
        check_valves(u[:, None])
        return u - VALVE_HOLD

    def __call__(self, obs: np.ndarray, actions) -> np.ndarray:
        """The env's actions: the targets moved by ``rate*dt*u`` and the seeker's step
        scaled by ``G**u``, then the PI to the target plus ``offset*u``, as pressure
        actions or, on the valves, valve actions."""
        rows = np.asarray(obs, dtype=np.float64).reshape(-1, obs.shape[-1])
        u = self.residual(actions)
        nudge = self.rate * self.dt * u
        if self.gain != 1.0:
            seeker = self.seeker
            nudge += seeker.gain * seeker.dt * seeker.climb * (self.gain ** u - 1.0)
        pressure = self.seeker.track(rows, nudge, self.offset * u)
        if self.valve_steps is None:
            return box_action(pressure, self.p_max)
        return valve_action(pressure, rows[:, OBS_PRESSURE] * self.p_max, *self.valve_steps)


def braking_envs(venv) -> list:
    """The braking envs that hold the cars of ``venv``, in car order, through SB3's
    ``VecEnvWrapper``s: the groups of a :class:`agents.mixed_vec_env.MixedBrakingVecEnv`,
    the single envs of SB3's ``DummyVecEnv``, or ``venv`` itself (an
    :class:`agents.sb3_vec_env.BrakingVecEnv`)."""
    while not hasattr(venv, "groups") and not hasattr(venv, "envs") and hasattr(venv, "venv"):
        venv = venv.venv
    return list(getattr(venv, "groups", getattr(venv, "envs", [venv])))


class PrivilegedInputs:
    """``PRIVILEGED_INPUTS`` (module doc) of the cars of a braking VecEnv
    (:func:`braking_envs`), read from its simulators' true state, against ``seeker``'s
    targets."""

    def __init__(self, venv, seeker: PeakSeeking) -> None:
        self.oracles = [PeakTrackingOracle(env) for env in braking_envs(venv)]
        self.seeker = seeker

    def __call__(self) -> np.ndarray:
        """float32 (N, 2): ``oracle_slip`` and ``oracle_gap`` of every car now."""
        best = np.concatenate([oracle.cars_best_slip() for oracle in self.oracles])
        best = np.minimum(best, self.seeker.s_max)
        inputs = np.column_stack([best - TARGET_CENTER, best - self.seeker.target])
        return np.clip(inputs / TARGET_SPREAD, -PRIVILEGED_BOUND, PRIVILEGED_BOUND).astype(
            np.float32)


class ResidualVecEnv(PressureRateVecEnv):
    """An SB3 ``VecEnv`` of braking cars taking residual actions (module doc). A finished
    episode's ``terminal_observation`` carries the seeker's inputs of the period before.
    The reward is the env's minus ``penalty*u^2`` (a training term that keeps the agent at
    the seeker, ``u = 0``, where leaving it gains less). With ``privileged`` (a
    :class:`PrivilegedInputs` of ``venv``) its inputs follow the seeker's."""

    def __init__(self, venv, residual: SeekerResidual, obs_scale=None, history: int = 1,
                 penalty: float = 0.0, privileged: PrivilegedInputs | None = None):
        super().__init__(venv, 1.0, obs_scale, history)  # the seeker, not a rate, sets Pb
        self.residual = residual
        self.penalty = check_penalty(penalty)
        self.privileged = privileged
        self._cost = np.zeros(self.num_envs, dtype=np.float32)  # penalty*u^2 of the step
        low, high = self.observation_space.low, self.observation_space.high
        extra = [3.0, 1.0]  # |seeker_target| <= 2.5, |climb| <= 1
        if privileged is not None:
            extra += [PRIVILEGED_BOUND] * len(PRIVILEGED_INPUTS)
        extra = np.array(extra, dtype=np.float32)
        self.observation_space = type(self.observation_space)(
            np.concatenate([low, -extra]), np.concatenate([high, extra]), dtype=np.float32)
        self._inputs: np.ndarray | None = None

    def _with_inputs(self, stacked: np.ndarray, starts: np.ndarray) -> np.ndarray:
        self._inputs = self.residual.inputs(self._obs, starts)
        if self.privileged is not None:
            self._inputs = np.concatenate([self._inputs, self.privileged()], axis=1)
        return np.concatenate([stacked, self._inputs], axis=1)

    def reset(self):
        stacked = super().reset()
        return self._with_inputs(stacked, self._starts)

    def step_wait(self):
        before = self._inputs
        stacked, rewards, dones, infos = super().step_wait()
        if self.penalty:
            rewards = rewards - self._cost
        for i in np.flatnonzero(dones):
            infos[i]["terminal_observation"] = np.concatenate(
                [infos[i]["terminal_observation"], before[i]])
        return self._with_inputs(stacked, self._starts), rewards, dones, infos

    def env_action(self, obs, actions, starts):
        if self.penalty:
            self._cost = (self.penalty * self.residual.residual(actions) ** 2).astype(np.float32)
        return self.residual(obs, actions)


class ResidualPolicy(RatePolicy):
    """An SB3 model trained on residual actions, as a policy of the plain env; one trained
    with a privileged critic (``privileged``) is given zeros for the inputs its actor
    masks."""

    has_memory = True  # the seeker's state

    def __init__(self, model, residual: SeekerResidual, obs_scale=None, history: int = 1,
                 privileged: bool = False, env=None):
        super().__init__(model, 1.0, obs_scale, history, env)
        self.residual = residual
        self.privileged = bool(privileged)

    @property
    def action_mode(self) -> str:
        """The env's action mode its actions are for: ``"valve"`` on the valves."""
        return "pressure" if self.residual.valve_steps is None else "valve"

    def network_input(self, rows, seen, starts):
        parts = [seen, self.residual.inputs(rows, starts)]
        if self.privileged:
            parts.append(np.zeros((seen.shape[0], len(PRIVILEGED_INPUTS)), np.float32))
        return np.concatenate(parts, axis=1)

    def env_action(self, rows, actions, starts):
        return self.residual(rows, actions)


@dataclass(frozen=True)
class ResidualInterface:
    """How a residual agent meets the env (module doc); saved with the model
    (``to_dict``), rebuilt by :func:`agents.interfaces.interface_from_dict`."""

    rate: float
    p_max: float
    control_dt: float
    lock_slip: float
    obs_scale: ObservationScale | None = None
    history: int = 1
    offset: float = 0.0
    valve_steps: tuple[float, float] | None = None
    penalty: float = 0.0  # training only (ResidualVecEnv); the policy ignores it
    gain: float = 1.0  # G of the module doc: the seeker's step scaled by G**u
    privileged: bool = False  # the critic also sees PRIVILEGED_INPUTS in training

    def __post_init__(self) -> None:
        check_rate(self.rate, check_gain(self.gain))
        if not isinstance(self.privileged, bool):
            raise ValueError(f"privileged_critic must be true or false, got {self.privileged!r}")
        check_offset(self.offset)
        check_penalty(self.penalty)
        object.__setattr__(self, "valve_steps", check_valve_steps(self.valve_steps))

    def _residual(self) -> SeekerResidual:
        return SeekerResidual(self.rate, self.p_max, self.control_dt, self.lock_slip,
                              self.offset, self.valve_steps, self.gain)

    def wrap(self, venv) -> ResidualVecEnv:
        """The training VecEnv: ``venv`` taking residual actions."""
        residual = self._residual()
        privileged = PrivilegedInputs(venv, residual.seeker) if self.privileged else None
        return ResidualVecEnv(venv, residual, self.obs_scale, self.history, self.penalty,
                              privileged)

    def policy(self, model, env=None) -> ResidualPolicy:
        """``model`` as a policy of the plain env (made for ``env``: :class:`RatePolicy`)."""
        return ResidualPolicy(model, self._residual(), self.obs_scale, self.history,
                              self.privileged, env)

    def to_dict(self) -> dict:
        scale = None if self.obs_scale is None else self.obs_scale.to_dict()
        return {"residual_rate": self.rate, "residual_offset": self.offset, "p_max": self.p_max,
                "control_dt": self.control_dt, "lock_slip": self.lock_slip,
                "obs_scale": scale, "history": self.history,
                "valve_steps": None if self.valve_steps is None else list(self.valve_steps),
                "residual_penalty": self.penalty, "residual_gain": self.gain,
                "privileged_critic": self.privileged}
