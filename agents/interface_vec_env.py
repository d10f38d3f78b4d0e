"""The training VecEnv of an agent interface (:mod:`agents.interfaces`), for every kind."""

from __future__ import annotations

import numpy as np
from stable_baselines3.common.vec_env import VecEnvWrapper

from .interfaces import AgentInterface, InterfaceMemory


class InterfaceVecEnv(VecEnvWrapper):
    """An SB3 ``VecEnv`` of braking cars ``venv`` seen and driven through ``interface``:
    the agent observes the network's input and acts in the adapter's action space; the
    reward and info are the wrapped env's. A finished episode's ``terminal_observation``
    is the network's input at it (with the adapter's features of the period before)."""

    def __init__(self, venv, interface: AgentInterface) -> None:
        self.interface = interface
        self._memory = InterfaceMemory(interface)
        super().__init__(venv, observation_space=interface.observation_space(
            venv.observation_space), action_space=self._memory.adapter.action_space)
        self._obs: np.ndarray | None = None

    @property
    def adapter(self):
        """The adapter this env's actions go through (its memory is this env's cars')."""
        return self._memory.adapter

    @property
    def raw_observation(self) -> np.ndarray:
        """The wrapped env's last observation (what a controller of the plain env sees)."""
        if self._obs is None:
            raise RuntimeError("InterfaceVecEnv: call reset() first")
        return self._obs

    def reset(self):
        self._obs = self.venv.reset()
        seen, _ = self._memory.observe(self._obs, np.ones(self.num_envs, dtype=bool))
        return seen

    def step_async(self, actions: np.ndarray) -> None:
        if self._obs is None:
            raise RuntimeError("InterfaceVecEnv: call reset() before step()")
        self.venv.step_async(self._memory.act(self._obs, actions))

    def step_wait(self):
        obs, rewards, dones, infos = self.venv.step_wait()
        self._obs = obs  # after an autoreset: the new episode's first observation
        done = np.flatnonzero(dones)
        last = None
        if done.size:
            last = obs.copy()
            for i in done:
                last[i] = infos[i]["terminal_observation"]
        seen, ended = self._memory.observe(obs, np.asarray(dones, dtype=bool), last)
        for i in done:
            infos[i]["terminal_observation"] = ended[i]
        return seen, rewards, dones, infos
