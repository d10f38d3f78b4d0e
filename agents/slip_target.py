"""Slip-target actions: the agent chooses the slip, a PI brakes to it.

The action ``u`` in [-1, 1] is a slip target ``s* = low + (u + 1)/2 * (high - low)``
handed, every control period, to the ``slip_tracking`` law (:class:`SlipTracking`: PI on
the estimated slip with the observer's feed-forward, its integrator per car and cleared
at each episode start), which sets the pressure. ``u = 0`` with the default range
``[0.02, 0.38]`` is the target 0.2 of ``slip_tracking``, so a fresh policy starts near
the baseline, and the agent learns where the peak of the road it brakes on lies; the PI
keeps the wheel stable. The network sees what the rate interface's does (scaling,
history; :mod:`agents.pressure_rate`). The interface, the PI's ``p_max`` and
``control_dt`` included, is saved with the model.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from types import SimpleNamespace

import numpy as np

from envs.actions import box_action

from .controllers import SlipTracking
from .pressure_rate import ObservationScale, PressureRateVecEnv, RatePolicy


def check_range(low: float, high: float) -> tuple[float, float]:
    """``(low, high)`` as floats with ``0 < low < high < 1``, else ``ValueError``."""
    ok = all(isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)
             for x in (low, high))
    if not ok or not 0 < low < high < 1:
        raise ValueError(f"slip_target must be (low, high) with 0 < low < high < 1, got "
                         f"{(low, high)!r}")
    return float(low), float(high)


class SlipTargetMap:
    """The pressure actions of slip-target actions: targets mapped from ``[-1, 1]`` to
    ``[low, high]``, then the ``slip_tracking`` PI at the observation (module doc)."""

    def __init__(self, low: float, high: float, p_max: float, control_dt: float) -> None:
        self.low, self.high = check_range(low, high)
        self.p_max = float(p_max)
        config = {"p_max": self.p_max, "control_dt": float(control_dt),
                  "action_mode": "pressure"}
        self.pi = SlipTracking(SimpleNamespace(config=config))

    def targets(self, actions) -> np.ndarray:
        u = np.clip(np.asarray(actions, dtype=np.float64).reshape(-1), -1.0, 1.0)
        return self.low + 0.5 * (u + 1.0) * (self.high - self.low)

    def __call__(self, obs: np.ndarray, actions, starts: np.ndarray) -> np.ndarray:
        rows = np.asarray(obs, dtype=np.float64).reshape(-1, obs.shape[-1])
        self.pi.target_slip = self.targets(actions)  # one target per row (broadcasts)
        return box_action(self.pi.pressures(rows, episode_start=starts), self.p_max)


class SlipTargetVecEnv(PressureRateVecEnv):
    """An SB3 ``VecEnv`` of braking cars taking slip-target actions (module doc)."""

    def __init__(self, venv, slip_map: SlipTargetMap, obs_scale=None, history: int = 1):
        super().__init__(venv, 1.0, obs_scale, history)  # the PI, not a rate, sets Pb
        self.slip_map = slip_map

    def env_action(self, obs, actions, starts):
        return self.slip_map(obs, actions, starts)


class SlipTargetPolicy(RatePolicy):
    """An SB3 model trained on slip-target actions, as a policy of the plain env."""

    has_memory = True  # the PI's integrators

    def __init__(self, model, slip_map: SlipTargetMap, obs_scale=None, history: int = 1,
                 env=None):
        super().__init__(model, 1.0, obs_scale, history, env)
        self.slip_map = slip_map

    def env_action(self, rows, actions, starts):
        return self.slip_map(rows, actions, starts)


@dataclass(frozen=True)
class SlipTargetInterface:
    """How a slip-target agent meets the env (module doc); saved with the model
    (``to_dict``), rebuilt by :func:`agents.interfaces.interface_from_dict`."""

    low: float
    high: float
    p_max: float
    control_dt: float
    obs_scale: ObservationScale | None = None
    history: int = 1

    def __post_init__(self) -> None:
        check_range(self.low, self.high)

    def _map(self) -> SlipTargetMap:
        return SlipTargetMap(self.low, self.high, self.p_max, self.control_dt)

    def wrap(self, venv) -> SlipTargetVecEnv:
        """The training VecEnv: ``venv`` taking slip-target actions."""
        return SlipTargetVecEnv(venv, self._map(), self.obs_scale, self.history)

    def policy(self, model, env=None) -> SlipTargetPolicy:
        """``model`` as a policy of the plain env (made for ``env``: :class:`RatePolicy`)."""
        return SlipTargetPolicy(model, self._map(), self.obs_scale, self.history, env)

    def to_dict(self) -> dict:
        scale = None if self.obs_scale is None else self.obs_scale.to_dict()
        return {"slip_target": [self.low, self.high], "p_max": self.p_max,
                "control_dt": self.control_dt, "obs_scale": scale, "history": self.history}
