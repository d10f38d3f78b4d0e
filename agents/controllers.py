"""Classical ABS controllers with the interface of an SB3 policy.

Every controller has ``predict(observation, state=None, episode_start=None,
deterministic=True) -> (actions, state)`` and works on one observation (shape (5,), or
(8,) with a peak estimator) or a batch (shape (N, 5) or (N, 8)); internal memory
(integrators, phases) is per row and belongs to one stop: it is cleared where a row's stop
begins, which the controller learns from the env it was made for or from
``episode_start`` (:mod:`agents.episodes`), and by :meth:`reset`. So one controller
reused over stops in a plain Gymnasium loop acts on each as a fresh one. They are made by
name with :func:`agents.make_controller`, for an env or for its resolved config mapping
(:func:`envs.config.resolve_config`: a controller inside an agent interface,
:mod:`agents.adapters`, has no env). A controller that needs the truth (the oracles)
reads it from the environment it was made with, never from the observation.

Observation entries (``envs.observation.OBSERVATION_NAMES``): 0 wheel speed ``r*omega/v_scale``,
1 ``mu_hat``, 2 ``v_hat/v_scale``, 3 ``slip_hat``, 4 applied pressure ``/p_max``; with the
config key ``peak_estimator`` also 5 ``lambda_star_hat``, 6 ``mu_max_hat``, 7
``lambda_star_std`` (read by :class:`PeakEstimateTracking` only).
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from envs.actions import VALVE_BUILD, VALVE_DUMP, VALVE_HOLD, action_for_pressure
from envs.control_period import (
    OBS_LAMBDA_STAR_HAT,
    OBS_LAMBDA_STAR_STD,
    OBS_MU_HAT,
    OBS_PRESSURE,
    OBS_SLIP_HAT,
    OBS_WHEEL,
)
from envs.friction import SurfaceFrictionModel
from envs.params import VehicleParams

from .episodes import EpisodeStarts


def _env_config(env) -> Mapping:
    """The resolved config of a single env, a vector env or the SB3 adapter, or ``env``
    itself when it is a config mapping."""
    if isinstance(env, Mapping):
        return env
    inner = getattr(env, "unwrapped", env)
    if hasattr(inner, "config"):
        return inner.config
    raise TypeError(f"cannot read the braking config of {env!r}")


def _simulator(env):
    inner = getattr(env, "unwrapped", env)
    return inner.simulator


class Controller:
    """Base: batching, episode starts (:mod:`agents.episodes`) and the pressure-to-action
    map of the env's action mode (:func:`envs.actions.action_for_pressure`)."""

    has_memory = True  # False: the action depends on the observation alone
    reads_truth = False  # True: made for an env, whose true state it reads

    def __init__(self, env) -> None:
        """``env``: a single env, a vector env, the SB3 adapter, or a resolved config
        mapping (then no env tells it where stops begin: ``predict`` needs
        ``episode_start``)."""
        config = _env_config(env)
        if isinstance(env, Mapping):
            if self.reads_truth:
                raise ValueError(f"{type(self).__name__} reads the true state of the env it "
                                 "is made for: give it the env, not a config mapping")
            env = None
        self.env = env
        self.config = config
        self.p_max = config["p_max"]
        self.dt = config["control_dt"]
        self.vehicle = VehicleParams()
        self._memory: dict[str, np.ndarray] = {}
        self._episodes = EpisodeStarts(env, type(self).__name__)

    def reset(self) -> None:
        """Forget every row's memory now."""
        self._memory = {}
        self._episodes.forget()

    def _rows(self, name: str, n: int, fill: float) -> np.ndarray:
        arr = self._memory.get(name)
        if arr is None or arr.shape[0] != n:
            arr = np.full(n, fill)
            self._memory[name] = arr
        return arr

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        obs = np.asarray(observation, dtype=np.float64)
        single = obs.ndim == 1
        obs2 = obs.reshape(1, -1) if single else obs
        starts = self._episodes(obs2, episode_start) if self.has_memory else None
        if self.config["action_mode"] == "valve" and self.native_valves:
            self.clear(starts)
            actions = self.valves(obs2)
        else:
            pressure = self.pressures(obs2, starts)
            applied = obs2[:, OBS_PRESSURE] * self.p_max
            mode = self.config["action_mode"]
            actions = action_for_pressure(mode, pressure, applied, self.config)
        return (actions[0] if single else actions), state

    native_valves = False  # True: valves() is the controller's own valve law

    def valves(self, obs: np.ndarray) -> np.ndarray:
        """Valve actions (``envs.actions``: 0 dump, 1 hold, 2 build; int64 (N,)) of a
        controller with a valve law of its own (``native_valves``)."""
        raise NotImplementedError

    def clear(self, episode_start) -> None:
        """Clear the memory of the rows where ``episode_start`` (bool (N,), or None: none)
        is True."""
        if episode_start is not None:
            starts = np.asarray(episode_start, dtype=bool).reshape(-1)
            for arr in self._memory.values():
                if arr.shape[0] == starts.shape[0]:
                    arr[starts] = np.nan

    def pressures(self, obs: np.ndarray, episode_start=None) -> np.ndarray:
        """The wanted pressures [psi] in ``[0, p_max]`` for a batch of observations (N, 5),
        the memory of the rows where ``episode_start`` is True cleared first."""
        self.clear(episode_start)
        return np.clip(self.pressure(obs), 0.0, self.p_max)

    def pressure(self, obs: np.ndarray) -> np.ndarray:
        """Commanded pressure [psi] for a batch of observations (N, 5)."""
        raise NotImplementedError


class FullPressure(Controller):
    """Full pressure all the time: the locking stop of a driver without ABS."""

    has_memory = False

    def pressure(self, obs):
        return np.full(obs.shape[0], self.p_max)


class SlipTracking(Controller):
    """PI control of the estimated slip to ``target_slip`` with observer feed-forward::

        P = r*mu_hat*Fn/kb + kp*e + I,   e = target_slip - slip,   dI/dt = ki*e

    The feed-forward is the pressure whose torque balances the estimated friction; the
    PI terms [psi per unit slip] correct the slip. Anti-windup: the integrator is frozen
    while the command is saturated in the direction of ``e``, and kept within
    ``[-p_max, p_max]``. Defaults tuned on the parameter-based model (peak slip 0.2125):
    ``target_slip = 0.2``, ``kp = 4000``, ``ki = 40000``.
    """

    def __init__(self, env, target_slip: float = 0.2, kp: float = 4000.0,
                 ki: float = 40000.0) -> None:
        super().__init__(env)
        for name, value in (("target_slip", target_slip), ("kp", kp), ("ki", ki)):
            if not np.isfinite(value) or value < 0 or (name == "target_slip" and not 0 < value < 1):
                raise ValueError(f"{type(self).__name__}.{name} out of range, got {value!r}")
        self.target_slip = float(target_slip)
        self.kp = float(kp)
        self.ki = float(ki)

    def slip(self, obs: np.ndarray) -> np.ndarray:
        return obs[:, OBS_SLIP_HAT]

    def pressure(self, obs):
        n = obs.shape[0]
        integ = self._rows("integral", n, 0.0)
        integ[np.isnan(integ)] = 0.0
        e = self.target_slip - self.slip(obs)
        veh = self.vehicle
        feed = veh.r * np.maximum(obs[:, OBS_MU_HAT], 0.0) * veh.Fn / veh.kb
        raw = feed + self.kp * e + integ
        saturated = ((raw >= self.p_max) & (e > 0)) | ((raw <= 0.0) & (e < 0))
        integ += np.where(saturated, 0.0, self.ki * e * self.dt)
        np.clip(integ, -self.p_max, self.p_max, out=integ)
        return raw


class SlipTrackingOracle(SlipTracking):
    """:class:`SlipTracking` on the true slip, read from the env it was made with (not
    from the observation): separates control quality from estimation quality."""

    reads_truth = True

    def slip(self, obs):
        sim = _simulator(self.env)
        slip = sim.slip
        if slip.shape[0] != obs.shape[0]:
            raise ValueError("the oracle must be used on the env it was made with")
        return slip


class PeakTrackingOracle(SlipTracking):
    """The bound of slip control: :class:`SlipTracking` of the true slip to the exact
    constrained-optimal slip of the current model, speed and road, all read from the env
    it was made with (never from the observation)::

        target(v, theta) = argmax of mu_steady(s, v, theta) over s in [s_min, s_max],
        s_min = 0.02,  s_max = lock_slip - slip_margin

    (the ABS ideal's slip, docs/model.md 8, kept ``slip_margin`` below the lock threshold so
    that tracking it does not count as locked). The argmax is taken on a 2001-point slip
    grid at 241 speeds from 0 to 60 m/s per model and theta met (cached; a surface model's
    per car, on the car's own surface), and interpolated in speed. The tracked target
    follows it by at most ``target_rate`` [1/s] per second, from ``min(best, START)`` at
    the episode's start (``START`` = 0.2, the slip-tracking baseline's target), so that
    the PI does not overshoot into lock-up on a jump of its target."""

    reads_truth = True
    S_MIN = 0.02
    START = 0.2  # [-] the first target at most: the slip-tracking baseline's
    _SLIPS = 2001
    SPEEDS = np.linspace(0.0, 60.0, 241)  # [m/s] the speeds of :meth:`table`

    def __init__(self, env, slip_margin: float = 0.05, target_rate: float = 2.0,
                 kp: float = 4000.0, ki: float = 40000.0) -> None:
        lock_slip = _env_config(env)["lock_slip"]
        if not np.isfinite(slip_margin) or not 0 <= slip_margin < lock_slip - self.S_MIN:
            raise ValueError(
                f"PeakTrackingOracle.slip_margin must be in [0, lock_slip - {self.S_MIN}), "
                f"got {slip_margin!r}"
            )
        super().__init__(env, target_slip=lock_slip - slip_margin, kp=kp, ki=ki)
        if not np.isfinite(target_rate) or target_rate <= 0:
            raise ValueError(f"PeakTrackingOracle.target_rate must be > 0, got {target_rate!r}")
        self.s_max = lock_slip - slip_margin
        self.target_rate = float(target_rate)
        self._targets: dict[tuple, np.ndarray] = {}  # (model, theta): best slip per speed
        self._cars = None  # (model, every car's road, its table) of the last cars_best_slip

    def slip(self, obs):
        return SlipTrackingOracle.slip(self, obs)

    def best_slip(self, model, v: np.ndarray, theta: np.ndarray, records=None) -> np.ndarray:
        """The target slip of every car at speeds ``v`` [m/s] on roads ``theta``;
        ``records``: a surface model's parameters per car (``Simulator.surface_params``:
        each car on its own surface)."""
        out = np.empty(v.shape[0])
        keys = np.asarray(theta, dtype=float)[:, None]
        if records is not None:
            keys = np.column_stack([keys, records])
        roads, car_road = np.unique(keys, axis=0, return_inverse=True)
        for j, road in enumerate(roads):
            rows = car_road.ravel() == j
            out[rows] = np.interp(v[rows], self.SPEEDS, self.table(model, road))
        return out

    def table(self, model, road) -> np.ndarray:
        """The best slip at the speeds ``SPEEDS`` (241 from 0 to 60 m/s) on ``road``: its
        theta, then for a surface model the car's parameter record (cached)."""
        car_model = model if len(road) == 1 else model.with_record(road[1:])
        key = (car_model, float(road[0]))
        if key not in self._targets:
            slips = np.linspace(self.S_MIN, self.s_max, self._SLIPS)
            mu = car_model.mu_steady(slips[None, :], self.SPEEDS[:, None], float(road[0]))
            self._targets[key] = slips[np.argmax(mu, axis=1)]
        return self._targets[key]

    def cars_best_slip(self) -> np.ndarray:
        """:meth:`best_slip` of every car of the env the oracle was made with, now: each
        car's :meth:`table` is looked up again only where its road (or the model) has
        changed since the last call."""
        sim = _simulator(self.env)
        roads = sim.theta[:, None]
        if isinstance(sim.model, SurfaceFrictionModel):
            roads = np.column_stack([roads, sim.surface_params])
        known = self._cars
        if known is None or known[0] is not sim.model or known[1].shape != roads.shape:
            known = self._cars = (sim.model, roads.copy(), [None] * len(roads))
            changed = range(len(roads))
        else:
            changed = np.flatnonzero(np.any(roads != known[1], axis=1))
        for i in changed:
            known[1][i] = roads[i]
            known[2][i] = self.table(sim.model, roads[i])
        return np.array([np.interp(v, self.SPEEDS, table)
                         for v, table in zip(sim.v, known[2], strict=True)])

    def pressure(self, obs):
        target = self._rows("target", obs.shape[0], np.nan)
        fresh = np.isnan(target)
        best = self.cars_best_slip()
        target[fresh] = np.minimum(best[fresh], self.START)
        step = self.target_rate * self.dt
        target += np.clip(best - target, -step, step)
        self.target_slip = target
        return super().pressure(obs)


class PeakEstimateTracking(SlipTracking):
    """:class:`SlipTracking` of ``slip_hat`` to the peak slip estimated online by the env's
    peak estimator (config key ``peak_estimator``, :mod:`envs.peak_estimator`), read from
    the observation alone (slots ``OBS_LAMBDA_STAR_HAT`` and ``OBS_LAMBDA_STAR_STD``;
    under ``observation="truth"`` the true ``lambda*`` and 0). Per car and control period
    (``dt`` = ``control_dt`` [s])::

        margin  = base_margin + std_gain*lambda_star_std                  [-]
        wanted  = clip(lambda_star_hat - margin, S_MIN, lock_slip - lock_margin)
        target  = min(wanted, START)                      at the stop's first period
        target += clip(wanted - target, -target_rate*dt, target_rate*dt)  every period

    and the PI of :class:`SlipTracking` (feed-forward ``r*mu_hat*Fn/kb``, ``kp``, ``ki``)
    tracks ``target + dither*sin(2*pi*k*dt/dither_period)`` (``k`` the periods since the
    stop's start). The margin keeps the target on the stable side of the peak by more where
    the estimate is uncertain; the rate limit and the start below ``START`` (0.2, the
    slip-tracking baseline's target) keep the PI from overshooting into lock-up on a jump
    of the estimate, as in :class:`PeakTrackingOracle`; ``lock_margin`` keeps the target
    below the lock threshold by the oracle's ``slip_margin``. The dither excites the
    estimator: a slip held still gives its fit samples at one slip only, and the rise of
    ``mu`` as the speed falls then reads as a peak at or below the held slip, which the
    target follows down.

    Defaults, tuned with ``peak_estimator="rls"`` (whose fit settings were tuned on the
    same stops) on 30 stops that neither evaluation suite has (every surface preset from
    27 m/s; the seed models at theta 1.5 and 3 from 32 m/s; theta and surface changes and
    3 % noise stops of their own: ``benchmarks/peak_tuning.py``): ``base_margin = 0``,
    ``std_gain = 0`` (the fit's ``lambda_star_std`` is small while it is wrong, and grows
    with the dither: a gain of 0.5 or more lengthened the stops), ``target_rate = 4 /s``,
    ``dither = 0.01`` over ``dither_period = 0.8 s`` (mean gap to the oracle on those
    stops 0.37 %; 0.46 % without the dither), ``lock_margin = 0.05``, ``kp = 4000``,
    ``ki = 40000`` (:class:`SlipTracking`'s).
    """

    S_MIN = PeakTrackingOracle.S_MIN
    START = PeakTrackingOracle.START

    def __init__(self, env, base_margin: float = 0.0, std_gain: float = 0.0,
                 target_rate: float = 4.0, lock_margin: float = 0.05, dither: float = 0.01,
                 dither_period: float = 0.8, kp: float = 4000.0, ki: float = 40000.0) -> None:
        config = _env_config(env)
        if config.get("peak_estimator") is None:
            raise ValueError("PeakEstimateTracking reads the peak estimate of the observation: "
                             "set the env's config key peak_estimator (e.g. 'rls'), got None")
        lock_slip = config["lock_slip"]
        checks = (("base_margin", base_margin, -lock_slip < base_margin < lock_slip,
                   "in (-lock_slip, lock_slip)"),
                  ("std_gain", std_gain, std_gain >= 0, ">= 0"),
                  ("target_rate", target_rate, target_rate > 0, "> 0"),
                  ("lock_margin", lock_margin, 0 <= lock_margin < lock_slip - self.S_MIN,
                   f"in [0, lock_slip - {self.S_MIN})"),
                  ("dither", dither, 0 <= dither < self.S_MIN, f"in [0, {self.S_MIN})"),
                  ("dither_period", dither_period, dither_period > 0, "> 0"))
        for name, value, ok, allowed in checks:
            if not (np.isfinite(value) and ok):
                raise ValueError(f"PeakEstimateTracking.{name} must be {allowed}, got {value!r}")
        super().__init__(env, target_slip=self.START, kp=kp, ki=ki)
        self.base_margin, self.std_gain = float(base_margin), float(std_gain)
        self.target_rate, self.lock_margin = float(target_rate), float(lock_margin)
        self.s_max = lock_slip - self.lock_margin
        self.dither = float(dither)
        self.dither_step = 2.0 * np.pi * self.dt / dither_period  # [rad per period]

    def wanted_slip(self, obs: np.ndarray) -> np.ndarray:
        """``clip(lambda_star_hat - base_margin - std_gain*lambda_star_std, S_MIN, s_max)``
        [-] per row of ``obs`` (N, 8)."""
        if obs.shape[1] <= OBS_LAMBDA_STAR_STD:
            raise ValueError(f"PeakEstimateTracking needs observations with the peak slots "
                             f"(8 entries), got {obs.shape[1]}: set peak_estimator")
        margin = self.base_margin + self.std_gain * obs[:, OBS_LAMBDA_STAR_STD]
        return np.clip(obs[:, OBS_LAMBDA_STAR_HAT] - margin, self.S_MIN, self.s_max)

    @property
    def target(self) -> np.ndarray:
        """Every row's slip target before the dither [-]."""
        return self._memory["target"]

    def track(self, obs: np.ndarray, offset=0.0) -> np.ndarray:
        """Move every row's target (class doc); returns the PI's pressures [psi] for
        ``obs``, tracking the target plus ``offset`` [-] (a residual agent's; within
        ``[S_MIN, s_max]``, not kept) plus the dither."""
        wanted = self.wanted_slip(obs)
        n = obs.shape[0]
        target, count = self._rows("target", n, np.nan), self._rows("count", n, np.nan)
        fresh = np.isnan(target)
        target[fresh] = np.minimum(wanted[fresh], self.START)
        count[fresh] = 0.0
        step = self.target_rate * self.dt
        target += np.clip(wanted - target, -step, step)
        count += 1.0
        tracked = np.clip(target + offset, self.S_MIN, self.s_max)  # target itself is within
        self.target_slip = tracked + self.dither * np.sin(self.dither_step * count)
        return super().pressure(obs)

    def pressure(self, obs):
        return self.track(obs)


class PeakSeeking(SlipTracking):
    """Adaptive slip control on the observation alone: lock-in extremum seeking. The slip
    target carries a sinusoidal dither; the responses of ``slip_hat`` and ``mu_hat`` at
    the dither's frequency give the local slope of the friction curve, and the target
    climbs it, to the peak.

    Per car and control period ``k`` (``dt`` = ``control_dt``), with ``phi_k = 2*pi*k*dt/
    dither_period`` and the first-order low-pass gain ``g(tau) = 1 - exp(-dt/tau)``:

    * the slip is given the lag of the observer's ``mu_hat`` filter (``tau_mu``, none when
      0), so that both signals reach the demodulation alike: ``s += g(tau_mu)*(slip_hat
      - s)``;
    * both are high-passed, ``s_bar += g(hp_tau)*(s - s_bar)``, ``mu_bar += g(hp_tau)*
      (mu_hat - mu_bar)``, and demodulated in two phases::

          S += g(avg_tau)*((s - s_bar)*exp(-i*phi_k) - S)
          M += g(avg_tau)*((mu_hat - mu_bar)*exp(-i*phi_k) - M)

      so ``S`` and ``M`` are the complex amplitudes of the dither's response in slip and
      in ``mu`` whatever the lag of the slip loop, and the wheel-speed noise, which is
      uncorrelated with the dither, averages out of both;
    * the slope ``b = Re(M*conj(S))/|S|^2`` where the slip follows the dither,
      ``|S| > min_response*dither/2``, else 0; its scatter ``sigma_b`` is the root of an
      exponential average (``scatter_tau``) of ``(b - b_mean)^2``, ``b_mean`` the
      exponential average of ``b``;
    * the target climbs the slope at a rate normalised by the scatter, so that noisy
      slope estimates move it little::

          target += gain*dt*clip(b/(slope_scale + scatter*sigma_b), -1, 1)

      within ``[s_min, lock_slip - slip_margin]``, from ``start``;
    * the PI of :class:`SlipTracking` tracks ``target + dither*sin(phi_{k+1})``.

    For the first ``warmup`` seconds (the slip's rise from 0) the target stays at
    ``start``, the high-pass means follow the signals and ``S``, ``M`` stay 0.

    Defaults: start 0.2 (the slip-tracking target), gain 0.5 /s, slope_scale 0.5,
    scatter 4, scatter_tau 0.5 s, dither 0.019 over 0.4 s (the slip loop follows it at
    40 m/s and ``mu_hat`` through a 50 ms filter), hp_tau 0.1 s, avg_tau 0.4 s,
    min_response 0.25, warmup 0.3 s, s_min 0.02, slip_margin 0.05."""

    def __init__(self, env, start: float = 0.2, gain: float = 0.5, slope_scale: float = 0.5,
                 scatter: float = 4.0, scatter_tau: float = 0.5, dither: float = 0.019,
                 dither_period: float = 0.4, hp_tau: float = 0.1, avg_tau: float = 0.4,
                 min_response: float = 0.25, warmup: float = 0.3, s_min: float = 0.02,
                 slip_margin: float = 0.05, kp: float = 4000.0, ki: float = 40000.0) -> None:
        config = _env_config(env)
        s_max = config["lock_slip"] - slip_margin
        checks = (("start", start, s_min <= start <= s_max), ("gain", gain, gain > 0),
                  ("slope_scale", slope_scale, slope_scale > 0),
                  ("scatter", scatter, scatter >= 0), ("scatter_tau", scatter_tau, scatter_tau > 0),
                  ("dither", dither, 0 <= dither < s_min),
                  ("dither_period", dither_period, dither_period > 0),
                  ("hp_tau", hp_tau, hp_tau > 0), ("avg_tau", avg_tau, avg_tau > 0),
                  ("min_response", min_response, min_response >= 0),
                  ("warmup", warmup, warmup >= 0), ("s_min", s_min, 0 < s_min < s_max))
        for name, value, ok in checks:
            if not (np.isfinite(value) and ok):
                raise ValueError(f"PeakSeeking.{name} out of range, got {value!r}")
        super().__init__(env, target_slip=start, kp=kp, ki=ki)
        self.start, self.gain, self.slope_scale = float(start), float(gain), float(slope_scale)
        self.scatter, self.dither = float(scatter), float(dither)
        self.s_min, self.s_max = float(s_min), float(s_max)
        self.min_response = float(min_response)
        self.dither_step = 2.0 * np.pi * self.dt / dither_period  # [rad per period]
        self.warmup_periods = int(round(warmup / self.dt))
        tau_mu = config["observer"].tau_mu
        self.mu_lag = 1.0 if tau_mu == 0 else self._low_pass(tau_mu)
        self.hp_gain, self.avg_gain = self._low_pass(hp_tau), self._low_pass(avg_tau)
        self.scatter_gain = self._low_pass(scatter_tau)

    def _low_pass(self, tau: float) -> float:
        """The gain per control period of a first-order low-pass of time constant tau [s]."""
        return 1.0 - np.exp(-self.dt / tau)

    def observe(self, obs: np.ndarray, episode_start=None) -> np.ndarray:
        """Update every row's slope estimate with the observations ``obs`` (N, 5), the memory
        of the rows where ``episode_start`` is True cleared first; returns the climb
        ``clip(b/(slope_scale + scatter*sigma_b), -1, 1)`` per row (0 in the warm-up)
        that :meth:`track` moves the target by. A residual agent
        (:class:`agents.adapters.ResidualAdapter`) sees it before it acts."""
        self.clear(episode_start)
        n = obs.shape[0]
        slip_hat, mu_hat = obs[:, OBS_SLIP_HAT].astype(np.float64), obs[:, OBS_MU_HAT]
        starts = {"target": self.start, "slip": slip_hat, "slip_mean": slip_hat,
                  "mu_mean": mu_hat, "s_re": 0.0, "s_im": 0.0, "m_re": 0.0, "m_im": 0.0,
                  "slope_mean": 0.0, "slope_var": 0.0, "count": 0.0}
        rows = {k: self._rows(k, n, np.nan) for k in starts}
        fresh = np.isnan(rows["target"])
        for key, value in starts.items():
            rows[key][fresh] = value if np.isscalar(value) else value[fresh]
        slip = rows["slip"]
        slip += self.mu_lag * (slip_hat - slip)
        warm = rows["count"] < self.warmup_periods
        hp = np.where(warm, 1.0, self.hp_gain)
        slip_mean, mu_mean = rows["slip_mean"], rows["mu_mean"]
        slip_mean += hp * (slip - slip_mean)
        mu_mean += hp * (mu_hat - mu_mean)
        phase = self.dither_step * rows["count"]
        cos, sin = np.cos(phase), -np.sin(phase)  # exp(-i*phase)
        w = np.where(warm, 0.0, self.avg_gain)
        for key, value in (("s_re", cos * (slip - slip_mean)), ("s_im", sin * (slip - slip_mean)),
                           ("m_re", cos * (mu_hat - mu_mean)), ("m_im", sin * (mu_hat - mu_mean))):
            rows[key] += w * (value - rows[key])
        s_re, s_im, m_re, m_im = (rows[k] for k in ("s_re", "s_im", "m_re", "m_im"))
        response = s_re * s_re + s_im * s_im  # |S|^2
        follows = response > (0.5 * self.min_response * self.dither) ** 2
        slope = np.where(follows, (m_re * s_re + m_im * s_im) / np.where(follows, response, 1.0),
                         0.0)
        u = np.where(warm, 0.0, self.scatter_gain)
        slope_mean, slope_var = rows["slope_mean"], rows["slope_var"]
        slope_mean += u * (slope - slope_mean)
        slope_var += u * ((slope - slope_mean) ** 2 - slope_var)
        scale = self.slope_scale + self.scatter * np.sqrt(slope_var)
        self.climb = np.clip(slope / scale, -1.0, 1.0)  # of the last observe, per row
        return self.climb

    @property
    def target(self) -> np.ndarray:
        """Every row's slip target before the dither [-]."""
        return self._memory["target"]

    def track(self, obs: np.ndarray, nudge=0.0, offset=0.0) -> np.ndarray:
        """Move the targets by ``gain*dt*climb`` (of the last :meth:`observe`) plus
        ``nudge`` [-] (a residual agent's), within ``[s_min, s_max]``; returns the PI's
        pressures [psi] in ``[0, p_max]`` for ``obs``, tracking the target plus
        ``offset`` [-] (within ``[s_min, s_max]``; not kept) plus the dither."""
        target = self.target
        target[:] = np.clip(target + self.gain * self.dt * self.climb + nudge,
                            self.s_min, self.s_max)
        count = self._memory["count"]
        count += 1.0
        tracked = np.clip(target + offset, self.s_min, self.s_max)
        self.target_slip = tracked + self.dither * np.sin(self.dither_step * count)
        return np.clip(super().pressure(obs), 0.0, self.p_max)

    def pressure(self, obs):
        self.observe(obs)
        return self.track(obs)


class RuleBasedABS(Controller):
    """A production-style ABS cycle on wheel deceleration and slip thresholds.

    Phases per car, from the measured wheel speed (low-pass filtered with
    ``filter_tau``, then differenced over one period: the deceleration ``a_w`` [m/s^2])
    and the estimated slip:

    * release (pressure down at ``release_rate``) when ``slip > slip_high`` or
      ``a_w < -decel_high``;
    * build (pressure up at ``build_rate``) when ``slip < slip_low`` and
      ``a_w > -decel_low``;
    * otherwise a slow, pulsed build at ``slow_build_rate`` that probes towards the peak
      until the next release (the "hold" of production systems, which step the pressure
      up in small increments).

    Rates in psi/s; defaults: slip 0.1 / 0.25, deceleration 15 / 40 m/s^2,
    build 30000, slow build 6000, release 60000 psi/s, filter 20 ms; the first period
    builds from 0.

    In ``action_mode="valve"`` the phases drive the valves directly (its native
    interface; the modulator's rates then set the build and release rates): release
    dumps, build builds, and the slow build pulses the inlet valve, building in the
    periods where the accumulated ``slow_build_rate*dt`` reaches one period's build
    ``build_rate*control_dt`` of the modulator and holding in the others.
    """

    native_valves = True

    def __init__(self, env, slip_low: float = 0.1, slip_high: float = 0.25,
                 decel_low: float = 15.0, decel_high: float = 40.0,
                 build_rate: float = 30000.0, release_rate: float = 60000.0,
                 slow_build_rate: float = 6000.0, filter_tau: float = 0.02) -> None:
        super().__init__(env)
        if not np.isfinite(filter_tau) or filter_tau < 0:
            raise ValueError(f"RuleBasedABS.filter_tau must be >= 0, got {filter_tau!r}")
        self.filter_gain = 1.0 if filter_tau == 0 else 1.0 - np.exp(-self.dt / filter_tau)
        self.slip_low, self.slip_high = float(slip_low), float(slip_high)
        self.decel_low, self.decel_high = float(decel_low), float(decel_high)
        self.build_rate, self.release_rate = float(build_rate), float(release_rate)
        self.slow_build_rate = float(slow_build_rate)
        if not 0 < self.slip_low < self.slip_high < 1:
            raise ValueError("RuleBasedABS needs 0 < slip_low < slip_high < 1")
        self.v_scale = _env_config(env)["v_scale"]

    def phases(self, obs) -> tuple[np.ndarray, np.ndarray]:
        """The ``(release, build)`` masks of the cars this period (the rest: slow build);
        updates the filtered wheel speed."""
        n = obs.shape[0]
        prev = self._rows("wheel", n, np.nan)
        fresh = np.isnan(prev)
        measured = obs[:, OBS_WHEEL] * self.v_scale
        last = np.where(fresh, measured, prev)
        wheel = last + self.filter_gain * (measured - last)
        decel = np.where(fresh, 0.0, (wheel - last) / self.dt)
        slip = obs[:, OBS_SLIP_HAT]
        release = (slip > self.slip_high) | (decel < -self.decel_high)
        build = (slip < self.slip_low) & (decel > -self.decel_low) & ~release
        prev[:] = wheel
        return release, build

    def pressure(self, obs):
        cmd = self._rows("command", obs.shape[0], np.nan)
        cmd[np.isnan(cmd)] = 0.0
        release, build = self.phases(obs)
        cmd += self.dt * np.where(
            release, -self.release_rate, np.where(build, self.build_rate, self.slow_build_rate)
        )
        np.clip(cmd, 0.0, self.p_max, out=cmd)
        return cmd.copy()

    def valves(self, obs):
        credit = self._rows("credit", obs.shape[0], np.nan)  # [psi] of slow build owed
        credit[np.isnan(credit)] = 0.0
        release, build = self.phases(obs)
        slow = ~release & ~build
        credit[slow] += self.slow_build_rate * self.dt
        pulse = slow & (credit >= self.config["build_rate"] * self.dt)
        credit[pulse] -= self.config["build_rate"] * self.dt
        credit[~slow] = 0.0
        valve = np.full(obs.shape[0], VALVE_HOLD, dtype=np.int64)
        valve[release] = VALVE_DUMP
        valve[build | pulse] = VALVE_BUILD
        return valve


CONTROLLERS = {
    "slip_tracking": SlipTracking,
    "slip_tracking_oracle": SlipTrackingOracle,
    "full_pressure": FullPressure,
    "rule_based": RuleBasedABS,
    "peak_tracking_oracle": PeakTrackingOracle,
    "peak_seeking": PeakSeeking,
    "peak_estimate_tracking": PeakEstimateTracking,
}


def make_controller(name: str, env, **params) -> Controller:
    """A controller by name (``CONTROLLERS``: ``slip_tracking``, ``slip_tracking_oracle``,
    ``full_pressure``, ``rule_based``, ``peak_tracking_oracle``, ``peak_seeking``,
    ``peak_estimate_tracking``: needs the config key ``peak_estimator``) for
    ``env`` (single, vector or SB3 adapter, or a resolved config mapping), acting in the
    env's action mode."""
    try:
        cls = CONTROLLERS[name]
    except KeyError:
        raise ValueError(f"unknown controller {name!r}; valid: {sorted(CONTROLLERS)}") from None
    return cls(env, **params)
