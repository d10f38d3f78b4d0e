"""Valve actions for a learner: the env's own ``action_mode="valve"`` (``Discrete(3)``:
0 dump, 1 hold, 2 build, on the hydraulic modulator, :mod:`envs.actions`), passed through
unchanged, with the input scaling and history of the rate interface
(:mod:`agents.pressure_rate`) in front of the network. A discrete-head learner (PPO's
categorical policy, DQN) picks the valves itself; nothing sets a pressure for it. The
interface is saved with the model like the others.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .pressure_rate import ObservationScale, PressureRateVecEnv, RatePolicy


def _valves(actions) -> np.ndarray:
    """The agent's valve actions as the env takes them (int64 (N,); the env checks them)."""
    return np.asarray(actions).reshape(-1).astype(np.int64)


class ValveVecEnv(PressureRateVecEnv):
    """An SB3 ``VecEnv`` of a valve-mode env seen through the scaling and history; the
    agent's valve actions go to the env as they are."""

    def __init__(self, venv, obs_scale=None, history: int = 1):
        super().__init__(venv, 1.0, obs_scale, history)  # no rate: the valves move Pb

    def env_action(self, obs, actions, starts):
        return _valves(actions)


class ValvePolicy(RatePolicy):
    """An SB3 model trained on valve actions, as a policy of a valve-mode env."""

    action_mode = "valve"

    def __init__(self, model, obs_scale=None, history: int = 1, env=None):
        super().__init__(model, 1.0, obs_scale, history, env)

    def env_action(self, rows, actions, starts):
        return _valves(actions)


@dataclass(frozen=True)
class ValveInterface:
    """How a valve agent meets the env: the input scaling and the history; saved with the
    model (``to_dict``), rebuilt by :func:`agents.interfaces.interface_from_dict`."""

    obs_scale: ObservationScale | None = None
    history: int = 1

    def wrap(self, venv) -> ValveVecEnv:
        """The training VecEnv: the valve-mode ``venv`` seen through this interface."""
        return ValveVecEnv(venv, self.obs_scale, self.history)

    def policy(self, model, env=None) -> ValvePolicy:
        """``model`` as a policy of a valve-mode env (made for ``env``: :class:`RatePolicy`)."""
        return ValvePolicy(model, self.obs_scale, self.history, env)

    def to_dict(self) -> dict:
        scale = None if self.obs_scale is None else self.obs_scale.to_dict()
        return {"valve": True, "obs_scale": scale, "history": self.history}
