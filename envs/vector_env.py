"""The native vector version of ``QuarterCarBraking-v0``: N cars in one compiled call."""

from __future__ import annotations

import gymnasium as gym
import numba as nb
import numpy as np
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from . import control_period
from .actions import action_space
from .batch import BrakingBatch, EpisodeReadout, observation_space
from .config import check_cars, configs_of_cars, default_config, episode_config, resolve_config
from .params import check_count, check_num_threads
from .render import CarFrames, Renderer, render_metadata

_NO_CARS = np.zeros(0, dtype=np.int64)


@nb.njit(cache=True, _nrt=False)
def next_step_flags(info, v_stop, max_steps, elapsed, autoreset, rewards, terminated, truncated):
    """The NEXT_STEP autoreset's bookkeeping after a step, in place; returns how many cars
    restart at the next step. A car that restarted in this step (``autoreset[i]`` on
    entry) gets reward 0, both flags False and ``elapsed`` 0; the others count the step,
    terminate at ``v <= v_stop`` and truncate at ``elapsed >= max_steps`` (if > 0)."""
    n_next = 0
    for i in range(elapsed.size):
        restarted = autoreset[i]
        elapsed[i] = 0 if restarted else elapsed[i] + 1
        te = not restarted and info[control_period.I_V, i] <= v_stop
        tr = not restarted and max_steps > 0 and elapsed[i] >= max_steps
        rewards[i] = 0.0 if restarted else info[control_period.I_REWARD, i]
        terminated[i] = te
        truncated[i] = tr
        autoreset[i] = te or tr
        n_next += te or tr
    return n_next


def sub_env_seeds(seed, n: int) -> list:
    """Per-sub-env seeds: ``S + i`` for an int ``S``, the list itself, or ``None``s."""
    if seed is None:
        return [None] * n
    if isinstance(seed, (int, np.integer)):
        return [int(seed) + i for i in range(n)]
    seeds = list(seed)
    if len(seeds) != n:
        raise ValueError(f"seed must be an int or a list of {n} seeds, got {seed!r}")
    return seeds


class QuarterCarBrakingVectorEnv(EpisodeReadout, VectorEnv):
    """``gymnasium.make_vec("QuarterCarBraking-v0", num_envs=N, **config)``.

    All N cars share one config (the keys of :func:`envs.config.default_config`), each
    with its own overrides of the ``CAR_KEYS`` when ``cars`` is given (below), and are
    stepped by one call of the compiled core. Sub-env ``i`` draws its roads, speeds and
    noise from its own generator: seeded with ``S`` the vector env reproduces, car by
    car, single envs seeded ``S + i``.

    ``num_threads`` (default 1): how many of numba's threads step the cars, each a
    contiguous group of them (at most one car per thread: ``num_threads`` above
    ``num_envs`` changes nothing). The results are the same to the bit for every value.
    The first threaded step compiles for about 5 s more. With numba's ``omp`` threading
    layer on GNU OpenMP, a process must not ``fork`` once it has stepped threaded (use
    the ``spawn`` start method for ``AsyncVectorEnv`` or ``SubprocVecEnv`` then).

    Autoreset mode: ``AutoresetMode.NEXT_STEP`` (Gymnasium's default). The step that ends
    a sub-env's episode returns its last observation with ``terminated`` or ``truncated``
    set; its next ``step`` ignores the action, resets it and returns the first
    observation of the new episode with reward 0 and both flags False.

    ``info`` holds every key of the single env's info as an array of shape (N,) (with
    Gymnasium's ``_key`` masks, the same read-only all-true array for every key),
    ``reward_terms`` as a dict of arrays (with its own masks, as ``SyncVectorEnv``
    gives).

    ``render_mode="rgb_array"``: ``render()`` returns the frames of every car at this
    step (:class:`envs.render.CarFrames`: a sequence of ``num_envs`` frames, each drawn
    when first indexed, so that recording car 0 of many costs one frame a step), each
    the single env's frame of its car (an autoreset car's strip chart starts again with
    its new episode); ``metadata["render_fps"]`` is ``1/control_dt``. Gymnasium's
    ``gymnasium.wrappers.vector.RecordVideo`` records them (``record_first_only=True``
    for car 0 alone, else a grid of all).

    ``reset(options={...})`` overrides the config (any key) for every sub-env, for the
    episodes that reset starts *and for their autoresets*, until the next ``reset``
    (a ``reset`` without options returns to the config given at construction). So every
    car runs under one config at any time, and an autoreset never changes a car that is
    mid-episode. Sub-env ``i`` then reproduces, bit for bit, a single env seeded
    ``S + i`` that is given the same options at each of its resets. (Gymnasium's
    ``SyncVectorEnv`` autoresets without the options instead.)

    ``cars=[{...}, ...]``: one dict of overrides per car, keys of ``envs.config.CAR_KEYS``
    only (theta, surface, v0, omega_noise, observer and the observer's initial offsets),
    on top of the config; reset options go on top of each car's. Car ``i`` then
    reproduces a single env of its own config seeded ``S + i``. ``config`` is the shared
    config, ``car_configs`` each car's.
    """

    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP, "render_modes": ["rgb_array"],
                "render_fps": render_metadata({}, default_config())["render_fps"]}

    def __init__(self, num_envs: int = 1, max_episode_steps: int | None = None,
                 render_mode: str | None = None, num_threads: int = 1,
                 cars: list[dict] | None = None, **config) -> None:
        if render_mode not in (None, *self.metadata["render_modes"]):
            raise ValueError(f"render_mode must be one of {self.metadata['render_modes']} or "
                             f"None, got {render_mode!r}")
        self.render_mode = render_mode
        num_envs = check_count("num_envs", num_envs)
        if max_episode_steps is not None and max_episode_steps < 1:
            raise ValueError(f"max_episode_steps must be >= 1 or None, got {max_episode_steps!r}")
        self.num_envs = num_envs
        self.max_episode_steps = max_episode_steps
        self._base_config = resolve_config(config)
        self.config = self._base_config
        self._cars = check_cars(cars, num_envs)
        self._batch = BrakingBatch(configs_of_cars(self._cars, self._base_config),
                                   self.num_envs, check_num_threads(num_threads))
        self.single_action_space = action_space(self.config["action_mode"])
        self.single_observation_space = observation_space(self.config)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self._rngs = [None] * self.num_envs
        self._elapsed = np.zeros(self.num_envs, dtype=np.int64)
        self._autoreset = np.zeros(self.num_envs, dtype=bool)
        self._n_resetting = 0
        self._all_true = np.ones(self.num_envs, dtype=bool)
        self._all_true.flags.writeable = False
        self._masks = self._term_masks = None
        self.metadata = render_metadata(self.metadata, self.config)
        self._renderer = Renderer(self.config, self.num_envs) if render_mode else None

    def reset(self, *, seed=None, options: dict | None = None):
        super().reset(seed=seed if isinstance(seed, (int, type(None))) else None)
        for i, s in enumerate(sub_env_seeds(seed, self.num_envs)):
            if s is not None or self._rngs[i] is None:
                self._rngs[i], _ = seeding.np_random(s)
        self.config = episode_config(options, self._base_config)
        self._batch.reconfigure(configs_of_cars(self._cars, self._base_config, options))
        for i in range(self.num_envs):
            self._batch.reset_car(i, self._rngs[i])
        self._elapsed[:] = 0
        self._autoreset[:] = False
        self._n_resetting = 0
        if self._renderer is not None:
            self.metadata = render_metadata(self.metadata, self.config)
            self._renderer.reconfigure(self.config)
            self._renderer.record(self._batch.info_values)
        return self._batch.observations(), self._with_masks(self._batch.infos())

    def step(self, actions):
        a = self._batch.load_actions(actions)
        batch = self._batch
        resetting = np.flatnonzero(self._autoreset) if self._n_resetting else _NO_CARS
        if resetting.size:  # these cars restart: freeze them through this call
            batch.sim.plant[resetting, 0] = batch.sim.v_stop  # the core skips them
        batch.step(a, resetting)
        for i in resetting:
            batch.reset_car(int(i), self._rngs[i])
        rewards = np.empty(self.num_envs)
        terminated = np.empty(self.num_envs, dtype=bool)
        truncated = np.empty(self.num_envs, dtype=bool)
        self._n_resetting = next_step_flags(
            batch.info_values, batch.sim.v_stop, self.max_episode_steps or 0, self._elapsed,
            self._autoreset, rewards, terminated, truncated,
        )
        if self._renderer is not None:
            self._renderer.restart(resetting)
            self._renderer.record(batch.info_values)
        return batch.observations(), rewards, terminated, truncated, self._with_masks(batch.infos())

    def render(self) -> CarFrames | None:
        """The frames of every car at this step (class docstring), or ``None`` (with a
        warning) without ``render_mode``."""
        if self._renderer is None:
            gym.logger.warn("render() called without a render_mode; pass render_mode=...")
            return None
        return CarFrames(self._renderer)

    @property
    def observation_names(self) -> tuple[str, ...]:
        """The observation's entry names under the current config's ``observation`` mode."""
        return self._batch.observation_names

    @property
    def simulator(self):
        """The underlying :class:`envs.simulator.Simulator` (all N cars)."""
        return self._batch.sim

    @property
    def car_configs(self) -> list[dict]:
        """Every car's resolved config (the shared ``config`` with the car's overrides)."""
        return self._batch.car_configs

    def _with_masks(self, info: dict) -> dict:
        """Gymnasium's ``_key`` masks (every sub-env has every key), nested dicts
        included. One all-true array serves them all; it is read-only, so that changing
        a mask in place raises instead of changing the others."""
        if self._masks is None:  # the keys are the same at every step
            self._masks = {f"_{k}": self._all_true for k in info}
            self._term_masks = {f"_{k}": self._all_true for k in info["reward_terms"]}
        info["reward_terms"].update(self._term_masks)
        info.update(self._masks)
        return info
