"""A stable-baselines3 ``VecEnv`` backed by the batched braking core.

``make_sb3_vec_env(num_envs, seed=S, **config)`` behaves step for step like SB3's
``DummyVecEnv`` of ``gymnasium.make("QuarterCarBraking-v0", **config)`` envs seeded
``S + i`` (SAME_STEP autoreset: a finished episode's last observation goes to
``info["terminal_observation"]``, ``info["TimeLimit.truncated"]`` flags the time limit,
and the returned observation is the new episode's first), but steps all cars in one
compiled call. ``cars=[{...}, ...]`` gives each car overrides of its own (its road,
surface, speed, noise or observer: ``envs.config.CAR_KEYS``), so that one batch holds
what would otherwise be several. With ``render_mode="rgb_array"`` it renders car 0 (or a
grid of the first ``render_cars``) for SB3's ``VecVideoRecorder``.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium.utils import seeding
from stable_baselines3.common.vec_env.base_vec_env import VecEnv

from envs import MAX_EPISODE_STEPS
from envs.actions import action_space
from envs.batch import BrakingBatch, EpisodeReadout, observation_space
from envs.config import check_cars, configs_of_cars, episode_config, resolve_config
from envs.control_period import I_V
from envs.params import check_count, check_num_threads
from envs.render import Renderer, render_metadata


class BrakingVecEnv(EpisodeReadout, VecEnv):
    """N braking cars as an SB3 ``VecEnv``; see :func:`make_sb3_vec_env`.

    Reset options (``set_options({...})`` before ``reset()``, the same for every sub-env)
    override the config for every car from that reset on, autoresets included, until the
    next ``reset()`` (without options: the construction config). So each car's config is
    fixed from one reset to the next and an autoreset never changes a car that is
    mid-episode.

    ``cars``: one dict of overrides per car (keys of ``envs.config.CAR_KEYS`` only: theta,
    surface, v0, omega_noise, observer and the observer's initial offsets), on top of
    the config; reset options are applied on top of each car's. ``config`` is the shared
    config, ``car_configs`` each car's.

    ``render_mode="rgb_array"``: ``render()`` gives the single env's frame of car 0, or
    the frames of the first ``render_cars`` cars in a grid (:func:`envs.render.tile`);
    ``get_images()`` every car's frame; ``metadata["render_fps"]`` is ``1/control_dt``.
    As in ``DummyVecEnv``, a car that finished at a step shows its new episode."""

    def __init__(self, num_envs: int, max_episode_steps: int | None = MAX_EPISODE_STEPS,
                 full_info: bool = True, num_threads: int = 1, render_mode: str | None = None,
                 render_cars: int = 1, cars: list[dict] | None = None, **config) -> None:
        num_envs = check_count("num_envs", num_envs)
        num_threads = check_num_threads(num_threads)
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode must be 'rgb_array' or None, got {render_mode!r}")
        self.render_mode = render_mode
        self.render_cars = check_count("render_cars", render_cars)
        self._base_config = resolve_config(config)
        self.config = self._base_config
        self._cars = check_cars(cars, num_envs)
        self._batch = BrakingBatch(configs_of_cars(self._cars, self._base_config),
                                   num_envs, num_threads)
        self.max_episode_steps = max_episode_steps
        self.full_info = full_info
        self._rngs: list = [None] * num_envs
        self._elapsed = np.zeros(num_envs, dtype=np.int64)
        self._cars_of = [(self, i) for i in range(num_envs)]  # see end_of_period
        self._actions = None  # set by step_async
        super().__init__(
            num_envs,
            observation_space(self.config),
            action_space(self.config["action_mode"]),
        )
        self.metadata = render_metadata(self.metadata, self.config)
        self._renderer = Renderer(self.config, num_envs) if render_mode else None

    # -- VecEnv API --------------------------------------------------------------
    def reset(self):
        options = self._options[0]
        if any(o != options for o in self._options):
            raise ValueError("BrakingVecEnv: every sub-env must get the same reset options")
        for i in range(self.num_envs):
            if self._seeds[i] is not None or self._rngs[i] is None:
                self._rngs[i], _ = seeding.np_random(self._seeds[i])
        self.config = episode_config(options or None, self._base_config)
        self._batch.reconfigure(configs_of_cars(self._cars, self._base_config, options or None))
        for i in range(self.num_envs):
            self._batch.reset_car(i, self._rngs[i])
        self._elapsed[:] = 0
        self.reset_infos = [self._info(i) for i in range(self.num_envs)]
        self._reset_seeds()
        self._reset_options()
        if self._renderer is not None:
            self.metadata = render_metadata(self.metadata, self.config)
            self._renderer.reconfigure(self.config)
            self._renderer.record(self._batch.info_values)
        return self._batch.observations()

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = self._batch.load_actions(actions)

    def step_wait(self):
        self.step_batch(self._actions)
        obs, rewards, dones, infos = end_of_period([self], self._cars_of, self._elapsed)
        if self._renderer is not None:
            self._renderer.restart(np.flatnonzero(dones))
            self._renderer.record(self._batch.info_values)
        return obs, rewards, dones, infos

    def set_reset_arguments(self, seeds: list, options: list[dict]) -> None:
        """The seed (an int or None) and the reset options (a dict) of each car for the
        next :meth:`reset`: what SB3's ``seed()`` and ``set_options()`` set, given car by
        car (``num_envs`` of each)."""
        if len(seeds) != self.num_envs or len(options) != self.num_envs:
            raise ValueError(f"BrakingVecEnv: set_reset_arguments needs {self.num_envs} seeds "
                             f"and options, got {len(seeds)} and {len(options)}")
        self._seeds = list(seeds)
        self._options = list(options)

    @property
    def is_valve(self) -> bool:
        """Whether the actions are valve actions (``action_mode="valve"``: 0, 1 or 2)."""
        return self._batch.valve

    def step_batch(self, actions: np.ndarray) -> None:
        """Step every car one control period with ``actions`` (float64, shape
        ``(num_envs, 1)``, checked: :func:`envs.batch.load_actions`), without SB3's
        bookkeeping (:func:`end_of_period` does it)."""
        self._batch.step(actions)

    def _restart(self, i: int) -> None:
        """Start car ``i``'s next episode (an autoreset)."""
        self._batch.reset_car(i, self._rngs[i])
        self.reset_infos[i] = self._info(i)

    def render(self, mode: str | None = None) -> np.ndarray | None:
        """Car 0's frame, or the first ``render_cars`` cars' in a grid (``rgb_array``);
        other modes as SB3's ``VecEnv.render``."""
        if self._renderer is not None and (mode or self.render_mode) == "rgb_array":
            return self._renderer.grid(self.render_cars)
        return super().render(mode)

    def get_images(self) -> list[np.ndarray | None]:
        """Every car's frame (``None`` for each without ``render_mode``)."""
        if self._renderer is None:
            return [None] * self.num_envs
        return [self._renderer.frame(i) for i in range(self.num_envs)]

    def _info(self, i: int) -> dict:
        return self._batch.info(i) if self.full_info else {}

    def close(self) -> None:
        pass

    def get_attr(self, attr_name: str, indices=None) -> list[Any]:
        return [getattr(self, attr_name) for _ in self._get_indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices=None) -> None:
        if list(self._get_indices(indices)) != list(range(self.num_envs)):
            raise ValueError("BrakingVecEnv: attributes are shared by all sub-envs")
        setattr(self, attr_name, value)

    def env_method(self, method_name: str, *method_args, indices=None, **method_kwargs):
        return [getattr(self, method_name)(*method_args, **method_kwargs)
                for _ in self._get_indices(indices)]

    def env_is_wrapped(self, wrapper_class, indices=None) -> list[bool]:
        return [False for _ in self._get_indices(indices)]

    @property
    def observation_names(self) -> tuple[str, ...]:
        """The observation's entry names under the current config's ``observation`` mode."""
        return self._batch.observation_names

    @property
    def simulator(self):
        return self._batch.sim

    @property
    def car_configs(self) -> list[dict]:
        """Every car's resolved config (the shared ``config`` with the car's overrides)."""
        return self._batch.car_configs


def end_of_period(envs: list[BrakingVecEnv], cars_of: list[tuple], elapsed: np.ndarray):
    """SB3's step results ``(obs, rewards, dones, infos)`` of the cars of ``envs``, env
    after env, once each env's batch has stepped a period, with SAME_STEP autoreset (module
    docstring). ``cars_of[i]``: car ``i``'s ``(env, index in env)``; ``elapsed``: the
    cars' step counts (int64), counted here and set to 0 where a car restarts. The envs
    share ``max_episode_steps`` and ``full_info``."""
    batches = [env._batch for env in envs]
    terminated = np.concatenate([b.info_values[I_V] <= b.sim.v_stop for b in batches])
    obs = np.concatenate([b.observation_values for b in batches])
    rewards = np.concatenate([b.reward for b in batches]).astype(np.float32)
    elapsed += 1
    first = envs[0]
    dones = terminated
    if first.max_episode_steps is not None:
        truncated = elapsed >= first.max_episode_steps
        dones = terminated | truncated
    if first.full_info:
        infos = [b.info(i) for b in batches for i in range(b.n)]
        for info in infos:
            info["TimeLimit.truncated"] = False
    else:
        infos = [{"TimeLimit.truncated": False} for _ in range(elapsed.size)]
    for i in np.flatnonzero(dones):
        infos[i]["TimeLimit.truncated"] = bool(not terminated[i])
        infos[i]["terminal_observation"] = obs[i].copy()
        env, j = cars_of[i]
        env._restart(j)
        elapsed[i] = 0
        obs[i] = env._batch.observation_values[j]
    return obs, rewards, dones, infos


def make_sb3_vec_env(num_envs: int = 8, seed: int | None = None, full_info: bool = True,
                     max_episode_steps: int | None = MAX_EPISODE_STEPS, num_threads: int = 1,
                     render_mode: str | None = None, render_cars: int = 1,
                     cars: list[dict] | None = None, **config) -> BrakingVecEnv:
    """An SB3 ``VecEnv`` of ``num_envs`` braking cars under one config (the keys of
    :func:`envs.config.default_config`); car ``i`` seeded ``seed + i``.

    ``full_info=False`` skips building the per-car ``info`` dicts (only
    ``TimeLimit.truncated`` and ``terminal_observation`` are filled in), for training
    throughput; ``VecMonitor`` and ``evaluate_policy`` work either way.

    ``num_threads``: how many of numba's threads step the cars (contiguous groups of
    cars, one per thread; the results are the same to the bit). 1 by default, which
    leaves the other cores to the learner (PyTorch).

    ``render_mode="rgb_array"``, ``render_cars``: frames for SB3's ``VecVideoRecorder``
    (:class:`BrakingVecEnv`).

    ``cars``: one dict of overrides per car, keys of ``envs.config.CAR_KEYS`` (for example
    ``[{"theta": 1.0}, {"theta": 4.0, "omega_noise": 0.03}]``); car ``i`` behaves as car
    ``i`` of a batch of its own config would, to the bit."""
    env = BrakingVecEnv(num_envs, max_episode_steps=max_episode_steps, full_info=full_info,
                        num_threads=num_threads, render_mode=render_mode,
                        render_cars=render_cars, cars=cars, **config)
    if seed is not None:
        env.seed(seed)
    return env
