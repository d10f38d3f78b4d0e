"""Several batched braking env groups (different friction models, roads, noise) behind
one stable-baselines3 ``VecEnv``, for training randomised over all of them."""

from __future__ import annotations

from typing import Any

import numpy as np
from stable_baselines3.common.vec_env.base_vec_env import VecEnv

from envs.batch import load_actions

from .sb3_vec_env import BrakingVecEnv, end_of_period


class MixedBrakingVecEnv(VecEnv):
    """Concatenation of :class:`BrakingVecEnv` groups; sub-env indices run group after
    group. ``seed(S)`` seeds car ``i`` (over all groups) with ``S + i``.

    A step checks the actions once, runs each group's compiled call on its rows, and does
    the SAME_STEP bookkeeping once for every car (:func:`agents.sb3_vec_env.end_of_period`):
    the same results as stepping the groups one by one. The groups must share the action
    space, ``max_episode_steps`` and ``full_info``."""

    def __init__(self, groups: list[BrakingVecEnv]) -> None:
        if not groups:
            raise ValueError("MixedBrakingVecEnv needs at least one group")
        first = groups[0]
        for k, g in enumerate(groups):
            differ = [name for name in ("action_space", "max_episode_steps", "full_info")
                      if getattr(g, name) != getattr(first, name)]
            if differ:
                raise ValueError(f"MixedBrakingVecEnv: group {k} differs from group 0 in "
                                 f"{differ}; the groups must share them")
        self.groups = groups
        self.render_mode = None
        self._bounds = np.cumsum([0] + [g.num_envs for g in groups])
        super().__init__(int(self._bounds[-1]), first.observation_space, first.action_space)
        self._elapsed = np.zeros(self.num_envs, dtype=np.int64)  # every car's steps
        self._actions = np.zeros((self.num_envs, 1))
        self._valve = first.is_valve
        self._cars_of = [(g, j) for g in groups for j in range(g.num_envs)]
        self._rows = [self._actions[sl] for sl in self._slices()]  # each group's actions

    def _slices(self):
        return [slice(a, b) for a, b in zip(self._bounds[:-1], self._bounds[1:], strict=True)]

    def reset(self):
        for g, sl in zip(self.groups, self._slices(), strict=True):
            g.set_reset_arguments(self._seeds[sl], self._options[sl])
        obs = np.concatenate([g.reset() for g in self.groups])
        self._elapsed[:] = 0
        self.reset_infos = [i for g in self.groups for i in g.reset_infos]
        self._reset_seeds()
        self._reset_options()
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        load_actions(actions, self._actions, self._valve)

    def step_wait(self):
        for g, rows in zip(self.groups, self._rows, strict=True):
            g.step_batch(rows)
        return end_of_period(self.groups, self._cars_of, self._elapsed)

    @property
    def episodes(self) -> np.ndarray:
        """int64 (N,): the episodes each car has begun, group after group
        (:attr:`BrakingVecEnv.episodes`)."""
        return np.concatenate([g.episodes for g in self.groups])

    @property
    def observation_values(self) -> np.ndarray:
        """float32 (N, 5): the observations last returned, group after group."""
        return np.concatenate([g.observation_values for g in self.groups])

    def close(self) -> None:
        for g in self.groups:
            g.close()

    def get_attr(self, attr_name: str, indices=None) -> list[Any]:
        return [getattr(self, attr_name) for _ in self._get_indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices=None) -> None:
        setattr(self, attr_name, value)

    def env_method(self, method_name: str, *args, indices=None, **kwargs):
        return [getattr(self, method_name)(*args, **kwargs) for _ in self._get_indices(indices)]

    def env_is_wrapped(self, wrapper_class, indices=None) -> list[bool]:
        return [False for _ in self._get_indices(indices)]
