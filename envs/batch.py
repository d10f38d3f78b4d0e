"""N braking episodes on one compiled simulator: what the single env, the native vector
env and the SB3 adapter share (episode sampling, observation, reward, info).

Each car draws everything random (its road, its initial speed, its wheel-speed noise)
from its own generator, so car ``i`` of a batch seeded ``S + i`` reproduces a single car
seeded ``S + i`` exactly. The cars of one batch may have configs of their own that differ
in the ``CAR_KEYS`` (road, surface, speed, noise, observer): one compiled call steps them
all, with what a separate batch per config would give to the bit.
"""

from __future__ import annotations

import numpy as np
from gymnasium import spaces

from observer.kernel import N_OBS

from . import control_period, core, peak_kernel
from .actions import MODE_VALVE, check_valves, mode_id
from .actuator import ACTUATOR_KEYS
from .config import CAR_KEYS
from .control_period import INFO_KEYS, N_INFO, REWARD_TERMS
from .friction.base import N_SURFACE
from .friction.potential import FrictionPotential
from .friction.presets import SurfaceFrictionModel
from .observation import observation_names
from .peak_estimator import GRID_SIZE, N_PEAK, PEAK_HIGH, PEAK_LOW, PEAK_NAMES
from .road import RandomSurface, RoadProfile, SurfaceProfile, piece_table
from .simulator import Simulator

_PHYSICS_KEYS = ("friction_model", "control_dt", "physics_dt", "v_stop") + ACTUATOR_KEYS


def chunk_bounds(n: int, chunks: int) -> np.ndarray:
    """Boundaries ``b[0] = 0 < ... < b[T] = n`` of ``T = min(chunks, n)`` near-equal
    contiguous groups of cars (int64): the threaded entry's units of work."""
    t = max(min(chunks, n), 1)
    return np.array([c * n // t for c in range(t + 1)], dtype=np.int64)


def car_configs(config, n: int) -> list[dict]:
    """``n`` resolved configs, one per car, from one config (every car's) or a list of
    ``n``; a ``ValueError`` names the count or the key outside ``CAR_KEYS`` that differs."""
    configs = [config] * n if isinstance(config, dict) else list(config)
    if len(configs) != n:
        raise ValueError(f"a batch of {n} cars needs {n} configs, got {len(configs)}")
    first = configs[0]
    for i, cfg in enumerate(configs):
        if cfg is first:
            continue
        differ = [k for k in first if k not in CAR_KEYS and cfg[k] != first[k]]
        if differ:
            raise ValueError(
                f"the cars of one batch may differ only in {list(CAR_KEYS)}; car {i} differs "
                f"from car 0 in {differ}"
            )
    return configs


class _Road:
    """One distinct config of a batch's cars and what stepping them needs of it: their
    theta and surface profiles, the surface records, whether they are noisy."""

    def __init__(self, config: dict, model) -> None:
        self.config = config
        theta, surface = config["theta"], config["surface"]
        self.profile = theta if isinstance(theta, RoadProfile) else None
        self.surface_profile = surface if isinstance(surface, SurfaceProfile) else None
        self.surface_choice = isinstance(surface, tuple)  # a preset drawn per episode
        self.random_surface = surface if isinstance(surface, RandomSurface) else None
        self.model = model
        self.surfaces = self._surface_table(surface, model)
        self.noisy = config["omega_noise"] > 0

    @staticmethod
    def _surface_table(surface, model) -> np.ndarray | None:
        """The surface model's parameter records, one row per piece of the ``surface``
        config (its own parameters when None); None for the other models."""
        if not isinstance(model, SurfaceFrictionModel):
            return None
        if surface is None or isinstance(surface, RandomSurface):
            return model.surface_vector()[None, :]
        if isinstance(surface, SurfaceProfile):
            names = surface.names
        else:
            names = surface if isinstance(surface, tuple) else (surface,)
        return np.array([model.surface_vector(name) for name in names])


def _roads(configs: list[dict], model) -> tuple[list[_Road], list[int]]:
    """The configs of a batch as :class:`_Road` objects, one per distinct dict (equal
    overrides share one, :func:`envs.config.configs_of_cars`), and each car's road."""
    index: dict[int, int] = {}  # id of a config dict -> its road
    roads: list[_Road] = []
    for cfg in configs:
        if id(cfg) not in index:
            index[id(cfg)] = len(roads)
            roads.append(_Road(cfg, model))
    return roads, [index[id(cfg)] for cfg in configs]


def _simulator(config: dict, n: int) -> Simulator:
    """The batch's simulator: its state arrays and shared physics. The batch steps each
    group of cars with the group's own observer constants and noise level
    (``BrakingBatch._physics_groups``), not with the simulator's (car 0's at its build)."""
    return Simulator(
        config["friction_model"], n, observer=config["observer"],
        control_dt=config["control_dt"], physics_dt=config["physics_dt"],
        v_stop=config["v_stop"], omega_noise=config["omega_noise"],
        **{key: config[key] for key in ACTUATOR_KEYS},
    )


def observation_bounds(config: dict) -> tuple[np.ndarray, np.ndarray]:
    """``(low, high)`` of the observation (float32) under a resolved config: the five
    entries' ``OBS_LOW`` and ``OBS_HIGH``, then with a peak estimator its slots'
    ``PEAK_LOW`` and ``PEAK_HIGH``."""
    if config["peak_estimator"] is None:
        return control_period.OBS_LOW, control_period.OBS_HIGH
    return (np.concatenate([control_period.OBS_LOW, PEAK_LOW]),
            np.concatenate([control_period.OBS_HIGH, PEAK_HIGH]))


def observation_space(config: dict) -> spaces.Box:
    """The observation space of one car under a resolved config."""
    low, high = observation_bounds(config)
    return spaces.Box(low, high, dtype=np.float32)


# The info keys of a peak estimator: its outputs, then the true friction potential.
PEAK_INFO_KEYS = PEAK_NAMES + ("lambda_star", "mu_max")


def _info_dict(values: list) -> dict:
    """The ``info`` dict from one car's column of ``info_values`` (as Python floats)."""
    (
        v, omega, slip, mu, mu_hat, v_hat, omega_hat, omega_m, slip_hat, e_y, x, t,
        theta, pb, locked, d, lock, rate, energy, _,
    ) = values
    return {
        "v": v,
        "omega": omega,
        "slip": slip,
        "mu": mu,
        "mu_hat": mu_hat,
        "v_hat": v_hat,
        "omega_hat": omega_hat,
        "omega_measured": omega_m,
        "slip_hat": slip_hat,
        "e_y": e_y,
        "distance": x,
        "time": t,
        "theta": theta,
        "pressure": pb,
        "locked": locked > 0.5,
        "reward_terms": {"distance": d, "lock": lock, "pressure_rate": rate, "energy": energy},
    }


def load_actions(actions, out: np.ndarray, valve: bool) -> np.ndarray:
    """Copy a batch of actions (``n = len(out)`` numbers, shape (n,) or (n, 1)) into
    ``out`` (float64, (n, 1)) and return it; a ``ValueError`` names what is wrong unless
    they are ``n`` finite numbers (``n`` of 0, 1 and 2 when ``valve``)."""
    n = out.shape[0]
    a = np.asarray(actions)
    if a.dtype.kind not in "biuf":
        what = "valve actions (0, 1 or 2)" if valve else "finite numbers in [-1, 1]"
        raise ValueError(
            f"actions must be {n} {what} (an array of shape "
            f"({n}, 1) or ({n},)), got {a.tolist()!r:.80} of dtype {a.dtype}"
        )
    if a.size != n or (a.ndim == 2 and a.shape[1] != 1) or a.ndim > 2:
        raise ValueError(f"actions must have shape ({n}, 1), got {a.shape}")
    np.copyto(out, a.reshape(n, 1), casting="same_kind")
    if valve:
        check_valves(out)
    elif not control_period.all_finite(out):
        bad = np.flatnonzero(~np.isfinite(out[:, 0]))
        raise ValueError(
            f"actions must be finite numbers; sub-envs {bad[:8].tolist()} got "
            f"{out[bad[:8], 0].tolist()}" + (" ..." if bad.size > 8 else "")
        )
    return out


class EpisodeReadout:
    """What a front-end stepping a :class:`BrakingBatch` (``self._batch``) shows of its
    cars' episodes, so that a policy made for it tells where each car's stops begin
    (:mod:`agents.episodes`)."""

    @property
    def episodes(self) -> np.ndarray:
        """int64 (N,): the episodes each car has begun (resets and autoresets)."""
        return self._batch.episodes

    @property
    def observation_values(self) -> np.ndarray:
        """float32 (N, 5), or (N, 8) with a peak estimator: the observations last
        returned (by a reset or a step)."""
        return self._batch.observation_values


class BrakingBatch:
    """The episodes of ``n`` cars under one resolved config (see :mod:`envs.config`), or
    under one per car (a list of ``n``) that differ only in the ``CAR_KEYS``; ``config``
    is car 0's, whose keys outside ``CAR_KEYS`` are every car's, ``car_configs`` each
    car's.

    Every control period is one compiled call (:func:`envs.control_period.episode_entry`) that
    also fills ``info_values[N_INFO, n]`` and ``observation_values[n, 5]``, from which the
    read-outs below are built. The call runs the cars in contiguous groups of one observer
    and noise level each. With ``num_threads > 1`` it splits them further into that many
    contiguous groups (at most ``n``) and runs the groups on numba's threads; the results
    are the same to the bit."""

    def __init__(self, config, n: int, num_threads: int = 1) -> None:
        self.n = n
        self._chunks = chunk_bounds(n, num_threads)
        self._threaded = self._chunks.size > 2
        self.rngs: list[np.random.Generator | None] = [None] * n
        self.episodes = np.zeros(n, dtype=np.int64)  # episodes each car has begun (reset_car)
        self.v0 = np.ones(n)
        self.d_ref = np.ones(n)  # [m] v0^2/(2g): scale of the distance reward
        self.info_values = np.zeros((N_INFO, n))
        self.peak = None  # the config's peak estimator (set by _adopt)
        self.reward = self.info_values[control_period.I_REWARD]  # views, shape (n,)
        self.reward_terms = {
            k: self.info_values[control_period.I_TERMS + j] for j, k in enumerate(REWARD_TERMS)
        }
        self._actions = np.zeros((n, 1))  # filled by load_actions and step_one
        self._cmd = np.zeros(n)
        self._prev = np.zeros((3, n))
        self._st = np.zeros(core.N_SCRATCH * n)  # the core's scratch, flat (see episode_entry)
        self._ob = np.zeros(N_OBS * n)
        self.car_configs = car_configs(config, n)
        self.config = self.car_configs[0]
        self._adopt(self.car_configs, rebuild=True)

    def __getstate__(self) -> dict:
        state = self.__dict__.copy()
        del state["_step"], state["_call"]  # compiled: rebuilt on unpickling
        return state

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        self._step, self._call = self._entry(), None

    def _entry(self):
        return control_period.episode_entry(type(self.sim.model), threaded=self._threaded)

    # -- configuration -----------------------------------------------------------
    def reconfigure(self, config) -> None:
        """Adopt a new resolved config for every car (one, or a list of one per car);
        rebuilds the simulator if its shared physics changed, which discards every car's
        state. Only for a reset of every car: the front-ends call it from ``reset``, never
        from an autoreset. The action mode sets the action space, so it cannot change here
        (``ValueError``)."""
        configs = car_configs(config, self.n)
        if configs[0]["action_mode"] != self.config["action_mode"]:
            raise ValueError(
                f"reset options cannot change 'action_mode' ({self.config['action_mode']!r} "
                f"to {configs[0]['action_mode']!r}): it sets the action space; make a new env"
            )
        self._adopt(configs, rebuild=any(configs[0][k] != self.config[k] for k in _PHYSICS_KEYS))

    def _adopt(self, configs: list[dict], rebuild: bool) -> None:
        config = configs[0]
        if rebuild:
            self.sim = _simulator(config, self.n)
        self._adopt_peak(configs, rebuild)
        self._physics_groups(configs)
        if rebuild:
            self._step = self._entry()
        self._rc = control_period.episode_constants(config, self.sim.vehicle.r)
        self._call = None  # the arguments' types may change: _run finds the overload again
        self.car_configs = configs
        self.config = config
        self.action_mode = mode_id(config["action_mode"])
        self.valve = self.action_mode == MODE_VALVE  # the actions are valve actions
        self._roads, self._car_road = _roads(configs, self.sim.model)
        self._theta_pieces = self._pieces(
            lambda road: road.profile, lambda road: road.profile.thetas[:, None], 1)
        self._surface_pieces = self._pieces(lambda road: road.surface_profile,
                                            lambda road: road.surfaces, N_SURFACE)
        self._noisy = [i for i in range(self.n) if configs[i]["omega_noise"] > 0]
        self._noise = np.zeros((self.n, self.sim.n_sub))
        self._no_noise = np.zeros((self.n, self.sim.n_sub))

    def _adopt_peak(self, configs: list[dict], rebuild: bool) -> None:
        """The peak estimator's arrays: its per-car state, outputs ``peak_values[n, 3]``
        and slip lags, the truth's tables, and an observation with its slots. The
        observation's width is set at the first config: a later one may not add or drop
        the estimator (``ValueError``)."""
        config = configs[0]
        peak = config["peak_estimator"]
        width = 5 if peak is None else 5 + N_PEAK
        if not hasattr(self, "observation_values"):
            self.observation_values = np.zeros((self.n, width), dtype=np.float32)
        elif self.observation_values.shape[1] != width:
            raise ValueError(
                f"reset options cannot change 'peak_estimator' between None and an estimator "
                f"({self.peak!r} to {peak!r}): it sets the observation space; make a new env")
        if peak is None:
            self.peak = None
            self._entry_observation = self.observation_values
            return
        if self.peak is None or peak.state_width != self._peak_state.shape[1]:
            self._peak_state = np.zeros((self.n, peak.state_width))
            self.peak_values = np.zeros((self.n, N_PEAK))
            self._entry_observation = np.zeros((self.n, 5), dtype=np.float32)
        self.peak = peak
        dt = config["control_dt"]
        taus = np.array([cfg["observer"].tau_mu for cfg in configs])
        self._lag_gain = np.where(taus > 0, -np.expm1(-dt / np.where(taus > 0, taus, 1.0)), 1.0)
        if rebuild or (self.potential.model, self.potential.lock_slip) != (
                self.sim.model, config["lock_slip"]):
            self.potential = FrictionPotential(self.sim.model, config["lock_slip"])
        truth = config["observation"] == "truth"
        rows = (control_period.I_SLIP, control_period.I_MU, control_period.I_V) if truth else (
            control_period.I_SLIP_HAT, control_period.I_MU_HAT, control_period.I_V_HAT)
        self._peak_inputs = tuple(self.info_values[r] for r in rows)

    def peak_features(self) -> np.ndarray:
        """The learned correction's inputs of every car now (``(n, F)``,
        :func:`envs.peak_kernel.fit_features`), from the estimator's state: the training
        data of :class:`envs.peak_estimator.LearnedPeakEstimator`'s network."""
        if self.peak is None:
            raise ValueError("peak_features needs a config with a peak_estimator")
        _, mu, v = self._peak_inputs
        features = np.empty((self.n, peak_kernel.feature_width(GRID_SIZE)))
        peak_kernel.fit_features(self._peak_state, self.peak.fit, mu, v,
                                 self.peak_values.copy(), features)
        return features

    def peak_coefficients(self, i: int) -> tuple[float, float, float]:
        """``(c1, c2, c3)`` of car ``i``'s fitted curve (:meth:`envs.peak_estimator.
        PeakEstimator.coefficients`)."""
        if self.peak is None:
            raise ValueError("peak_coefficients needs a config with a peak_estimator")
        return self.peak.coefficients(self._peak_state, i)

    def friction_potential(self) -> tuple[np.ndarray, np.ndarray]:
        """``(lambda*, mu_max)`` of every car now: the true friction potential at its
        speed and road (:class:`envs.friction.potential.FrictionPotential`)."""
        sim = self.sim
        return self.potential.at(sim.v, sim.theta, sim.surface_params)

    def _peak_slots(self, rows=slice(None)) -> None:
        """The observation of ``rows``: the entry's five entries, then the estimator's
        outputs, or under ``observation="truth"`` the true ``lambda*`` and ``mu_max``
        (standard deviation 0), clipped to the slots' bounds."""
        values = self.peak_values[rows]
        if self.config["observation"] == "truth":
            lam, mu = self.friction_potential()
            values = np.column_stack([lam[rows], mu[rows], np.zeros_like(lam[rows])])
        peak_kernel.fill_slots(self._entry_observation[rows], values, PEAK_LOW, PEAK_HIGH,
                               self.observation_values[rows])

    def _pieces(self, profile_of, values_of, width: int) -> tuple:
        """``(rows, starts, values)`` of :func:`envs.road.pieces_now` for the cars whose
        road has a profile (``profile_of(road)``, its pieces' values ``values_of(road)``,
        shape ``(pieces, width)``); no rows when none has."""
        cars = [(i, self._roads[r]) for i, r in enumerate(self._car_road)
                if profile_of(self._roads[r]) is not None]
        if not cars:
            return np.zeros(0, dtype=np.int64), np.zeros((0, 1)), np.zeros((0, 1, width))
        rows = np.array([i for i, _ in cars], dtype=np.int64)
        starts = piece_table([profile_of(road).starts for _, road in cars])
        values = np.zeros((len(cars), starts.shape[1], values_of(cars[0][1]).shape[1]))
        for j, (_, road) in enumerate(cars):
            v = values_of(road)
            values[j, : len(v)] = v
        return rows, starts, values

    def _physics_groups(self, configs: list[dict]) -> None:
        """The bounds of the compiled call's groups (a new group wherever the observer or
        the noise level changes from one car to the next, and at every thread chunk),
        with each group's observer constants and settings."""
        keys = [(cfg["observer"], cfg["omega_noise"]) for cfg in configs]
        starts = {0} | {i for i in range(1, self.n) if keys[i] != keys[i - 1]}
        self._bounds = np.array(sorted(starts | set(self._chunks.tolist())), dtype=np.int64)
        lows = self._bounds[:-1]
        self._oc, self._settings = self.sim.group_constants(
            [keys[i][0] for i in lows], [keys[i][1] for i in lows])

    # -- episodes ----------------------------------------------------------------
    def reset_car(self, i: int, rng: np.random.Generator) -> None:
        """Start car ``i``'s episode: sample its road (theta, and the surface preset when
        the config gives several, or its coefficients on a :class:`RandomSurface`) and
        speed from ``rng``; counts it in ``episodes[i]``."""
        self.rngs[i] = rng
        self.episodes[i] += 1
        road = self._roads[self._car_road[i]]
        cfg = road.config
        theta = cfg["theta"]
        if isinstance(theta, tuple):
            theta0 = float(rng.uniform(*theta))
        elif isinstance(theta, RoadProfile):
            theta0 = theta.pieces[0][1]
        else:
            theta0 = theta
        v0 = cfg["v0"]
        v0 = float(rng.uniform(*v0)) if isinstance(v0, tuple) else v0
        sim = self.sim
        sim.reset(
            v0=v0, theta=theta0, v_hat0_offset=cfg["v_hat0_offset"],
            omega_hat0_offset=cfg["omega_hat0_offset"], index=i,
        )
        if road.random_surface is not None:
            sim.surface_params[i] = road.random_surface.draw(road.model, rng)
        elif road.surface_choice:
            sim.surface_params[i] = road.surfaces[rng.integers(len(road.surfaces))]
        elif road.surfaces is not None:
            sim.surface_params[i] = road.surfaces[0]
        self.v0[i] = v0
        self.d_ref[i] = v0 * v0 / (2.0 * sim.vehicle.g)
        control_period.read_reset(
            sim.plant, sim.obs, sim.theta, self._rc, self.info_values,
            self._entry_observation, i,
        )
        if self.peak is not None:
            self.peak.reset(self._peak_state, self.peak_values, i, self._peak_inputs[1][i])
            self._peak_slots(slice(i, i + 1))

    def load_actions(self, actions) -> np.ndarray:
        """:func:`load_actions` into the batch's own float64 array (n, 1), returned."""
        return load_actions(actions, self._actions, self.valve)

    def step(self, actions: np.ndarray, frozen: np.ndarray | None = None) -> None:
        """Apply ``actions`` (from :meth:`load_actions`) for one control period (a car has
        terminated when ``info_values[I_V] <= sim.v_stop``).

        Cars listed in ``frozen`` (indices, set at rest by the caller) draw no noise."""
        noise = self._no_noise
        if self._noisy:
            noise = self._noise
            skip = () if frozen is None else set(frozen.tolist())
            for i in self._noisy:
                if i in skip:
                    noise[i] = 0.0
                else:
                    self.rngs[i].standard_normal(out=noise[i])
        self._run(actions, noise)

    def step_one(self, action: float):
        """:meth:`step` for a batch of one car from a Python float (the single env's hot
        path). Returns ``(observation, reward, terminated, info)``."""
        sim = self.sim
        noisy = self._roads[0].noisy
        noise = self.rngs[0].standard_normal((1, sim.n_sub)) if noisy else self._no_noise
        self._actions[0, 0] = action
        self._run(self._actions, noise)
        values = self.info_values[:, 0].tolist()  # one read of the car's column
        terminated = values[control_period.I_V] <= sim.v_stop
        info = _info_dict(values) if self.peak is None else self.info(0)
        return self.observation_values[0].copy(), values[control_period.I_REWARD], terminated, info

    def _args(self, actions: np.ndarray, noise: np.ndarray) -> tuple:
        """The arguments of the compiled period call (:func:`control_period.episode_entry`)."""
        sim = self.sim
        return (
            sim.model_vector, sim.vehicle_vector, self._oc, sim.plant, sim.obs, self._cmd,
            sim.theta, sim.surface_params, noise, self._settings, self._st, self._ob, actions,
            self._rc, self.v0, self.d_ref, self._prev, self.info_values,
            self._entry_observation, self._bounds, self._theta_pieces, self._surface_pieces,
        )

    def _run(self, actions: np.ndarray, noise: np.ndarray) -> None:
        """One compiled call (:func:`control_period.episode_entry`). After the first, it goes to
        the compiled overload directly (:func:`control_period.compiled_overload`): the batch owns
        every argument (C-contiguous arrays, and tuples of them, for ``actions`` and
        ``noise`` too), and their types change only where :meth:`_adopt` rebuilds them,
        which finds the overload again."""
        args = self._args(actions, noise)
        if self._call is None:
            self._step(*args)
            self._call = control_period.compiled_overload(self._step, args)
        else:
            self._call(*args)
        if self.peak is not None:
            slip, mu, v = self._peak_inputs
            self.peak.update(self._peak_state, slip, mu, v, self._lag_gain,
                             self.config["control_dt"], self.peak_values, 0, self.n)
            self._peak_slots()

    # -- read-outs ---------------------------------------------------------------
    @property
    def observation_names(self) -> tuple[str, ...]:
        """The names of the observation's entries: the estimates', or the truth's when
        the config's ``observation`` is ``"truth"``; then the peak estimator's slots."""
        return observation_names(self.config["observation"], self.peak)

    def observations(self) -> np.ndarray:
        """float32 array (n, 5), or (n, 8) with a peak estimator, in
        :attr:`observation_names` order, clipped to the bounds."""
        return self.observation_values.copy()

    def observation(self, i: int) -> np.ndarray:
        """Car ``i``'s observation (float32, shape (5,) or (8,))."""
        return self.observation_values[i].copy()

    def _peak_info(self) -> dict:
        """With a peak estimator, the ``PEAK_INFO_KEYS`` of every car (arrays (n,))."""
        if self.peak is None:
            return {}
        lam, mu = self.friction_potential()
        values = dict(zip(PEAK_NAMES, self.peak_values.T.copy(), strict=True))
        return {**values, "lambda_star": lam, "mu_max": mu}

    def info(self, i: int) -> dict:
        """The ``info`` dict of car ``i`` (true state, estimates and reward terms; with a
        peak estimator also ``PEAK_INFO_KEYS``)."""
        info = _info_dict(self.info_values[:, i].tolist())
        for key, values in self._peak_info().items():
            info[key] = float(values[i])
        return info

    def infos(self) -> dict:
        """Vector-env ``info``: each key of :meth:`info` as an array of shape (n,), and
        ``reward_terms`` as a dict of such arrays."""
        values = self.info_values.copy()  # one copy; the arrays are rows of it
        info = dict(zip(INFO_KEYS, values, strict=False))
        info["locked"] = values[control_period.I_LOCKED] > 0.5
        terms = values[control_period.I_TERMS :]
        info["reward_terms"] = dict(zip(REWARD_TERMS, terms, strict=False))
        info.update(self._peak_info())
        return info
