"""The agent interfaces, rebuilt from the dict saved with a model (``rate_interface``).

Each interface maps what a network outputs to the env's actions and what the env observes
to what the network sees: rate actions (:mod:`agents.pressure_rate`), slip targets
(:mod:`agents.slip_target`), residuals on ``peak_seeking`` (:mod:`agents.residual`) and
valves (:mod:`agents.valve`).
"""

from __future__ import annotations

from .pressure_rate import ObservationScale, RateInterface
from .residual import ResidualInterface
from .slip_target import SlipTargetInterface
from .valve import ValveInterface

Interface = RateInterface | SlipTargetInterface | ResidualInterface | ValveInterface


def interface_from_dict(data: dict) -> Interface:
    """The interface whose ``to_dict`` gave ``data``: told apart by the key that only it
    has (``slip_target``, ``residual_rate``, ``valve``; else rate actions)."""
    scale = data.get("obs_scale")
    scale = None if scale is None else ObservationScale(**scale)
    history = data.get("history", 1)
    if "slip_target" in data:
        low, high = data["slip_target"]
        return SlipTargetInterface(low, high, data["p_max"], data["control_dt"], scale, history)
    if "residual_rate" in data:
        return ResidualInterface(data["residual_rate"], data["p_max"], data["control_dt"],
                                 data["lock_slip"], scale, history,
                                 data.get("residual_offset", 0.0),
                                 data.get("valve_steps"), data.get("residual_penalty", 0.0),
                                 data.get("residual_gain", 1.0),
                                 data.get("privileged_critic", False))
    if data.get("valve"):
        return ValveInterface(scale, history)
    return RateInterface.from_dict(data)
