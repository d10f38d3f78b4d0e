"""Several batched braking env groups (different friction models, roads, noise) behind
one stable-baselines3 ``VecEnv``, for training randomised over all of them."""

from __future__ import annotations

from typing import Any

import numpy as np
from stable_baselines3.common.vec_env.base_vec_env import VecEnv

from .sb3_vec_env import BrakingVecEnv


class MixedBrakingVecEnv(VecEnv):
    """Concatenation of :class:`BrakingVecEnv` groups; sub-env indices run group after
    group. ``seed(S)`` seeds car ``i`` (over all groups) with ``S + i``."""

    def __init__(self, groups: list[BrakingVecEnv]) -> None:
        if not groups:
            raise ValueError("MixedBrakingVecEnv needs at least one group")
        self.groups = groups
        self.render_mode = None
        self._bounds = np.cumsum([0] + [g.num_envs for g in groups])
        super().__init__(int(self._bounds[-1]), groups[0].observation_space,
                         groups[0].action_space)

    def _slices(self):
        return [slice(a, b) for a, b in zip(self._bounds[:-1], self._bounds[1:], strict=True)]

    def reset(self):
        for g, sl in zip(self.groups, self._slices(), strict=True):
            g._seeds = self._seeds[sl]
            g._options = self._options[sl]
        obs = np.concatenate([g.reset() for g in self.groups])
        self.reset_infos = [i for g in self.groups for i in g.reset_infos]
        self._reset_seeds()
        self._reset_options()
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        actions = np.asarray(actions).reshape(self.num_envs, -1)
        for g, sl in zip(self.groups, self._slices(), strict=True):
            g.step_async(actions[sl])

    def step_wait(self):
        parts = [g.step_wait() for g in self.groups]
        obs = np.concatenate([p[0] for p in parts])
        rewards = np.concatenate([p[1] for p in parts])
        dones = np.concatenate([p[2] for p in parts])
        infos = [i for p in parts for i in p[3]]
        return obs, rewards, dones, infos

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
