"""The agent interface: what the network sees (:class:`agents.inputs.Inputs`) and how its
action becomes the env's (an adapter of :data:`agents.adapters.ADAPTERS`), saved with the
model as one record with its kind and a format version::

    {"kind": "residual", "version": 2,
     "inputs": {"scale": {"center": [...], "scale": [...]} or null, "history": 3},
     "adapter": {"rate": 0.1, "offset": 0.05, "p_max": 8000.0, ...}}

:func:`interface_from_dict` loads it through the registry. Records without ``version``
(format 1, ``rate_interface`` of older models) are read by their keys: ``residual_rate``
is a residual, ``valve: true`` the direct valves, ``max_step`` rate actions. The kinds
that format 1 also knew and the package no longer ships (slip-target actions, the
residual's gain and penalty, the privileged critic) are refused naming the commit that
has them, :data:`RETIRED_COMMIT`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from gymnasium import spaces

from .adapters import (
    Adapter,
    DirectAdapter,
    RateAdapter,
    ResidualAdapter,
    adapter_class,
)
from .inputs import Inputs, ObservationHistory, ObservationScale

FORMAT_VERSION = 2  # of AgentInterface.to_dict
RETIRED_COMMIT = "519511c"  # the last commit with the retired interfaces


@dataclass(frozen=True)
class AgentInterface:
    """The network's inputs and the adapter of its actions (module doc); ``adapter`` is
    the template each consumer copies (:meth:`agents.adapters.Adapter.fresh`)."""

    inputs: Inputs
    adapter: Adapter

    def __post_init__(self) -> None:
        if not isinstance(self.inputs, Inputs) or not isinstance(self.adapter, Adapter):
            raise ValueError(f"AgentInterface takes Inputs and an Adapter, got "
                             f"{self.inputs!r} and {self.adapter!r}")

    @property
    def kind(self) -> str:
        return self.adapter.kind

    @property
    def has_memory(self) -> bool:
        """Whether the action depends on earlier observations of the stop."""
        return self.inputs.history > 1 or self.adapter.has_memory

    def observation_space(self, env_space: spaces.Box) -> spaces.Box:
        """What the network sees of an env with observation space ``env_space``."""
        return self.inputs.space(env_space, self.adapter.feature_bounds)

    def to_dict(self) -> dict:
        return {"kind": self.kind, "version": FORMAT_VERSION, "inputs": self.inputs.to_dict(),
                "adapter": self.adapter.to_dict()}


def interface_from_dict(data: dict) -> AgentInterface:
    """The interface of a saved record (module doc); a ``ValueError`` in one line for an
    unknown kind or version, or a retired interface."""
    if not isinstance(data, dict):
        raise ValueError(f"an agent interface record is a mapping, got {data!r}")
    if "version" not in data:
        return _from_version_1(data)
    if data["version"] != FORMAT_VERSION:
        raise ValueError(f"agent interface version must be {FORMAT_VERSION}, got "
                         f"{data['version']!r}")
    cls = adapter_class(data.get("kind"))
    return AgentInterface(Inputs.from_dict(data["inputs"]), cls.from_dict(data["adapter"]))


def _from_version_1(data: dict) -> AgentInterface:
    """A format-1 record (``rate_interface``), told apart by its keys."""
    retired = [name for name, used in (
        ("slip-target actions (slip_target)", "slip_target" in data),
        ("residual_gain", data.get("residual_gain", 1.0) != 1.0),
        ("residual_penalty", bool(data.get("residual_penalty"))),
        ("privileged_critic", data.get("privileged_critic", False) is True),
    ) if used]
    if retired:
        raise ValueError(f"the agent interface of {' and '.join(retired)} was retired; it is "
                         f"in commit {RETIRED_COMMIT} of the project")
    scale = data.get("obs_scale")
    inputs = Inputs(None if scale is None else ObservationScale(**scale), data.get("history", 1))
    if "residual_rate" in data:
        adapter = ResidualAdapter(data["residual_rate"], data.get("residual_offset", 0.0),
                                  data["p_max"], data["control_dt"], data["lock_slip"],
                                  data.get("valve_steps"))
    elif data.get("valve"):
        adapter = DirectAdapter("valve")
    elif "max_step" in data:
        adapter = RateAdapter(data["max_step"])
    else:
        raise ValueError(f"an agent interface record without 'version' (format 1) has "
                         f"residual_rate, valve or max_step; got the keys {sorted(data)}")
    return AgentInterface(inputs, adapter)


def saved_interface(model) -> AgentInterface | None:
    """The interface saved with an SB3 model (``agent_interface``, or ``rate_interface``
    of format 1), or None when it acts on the env directly."""
    data = getattr(model, "agent_interface", None)
    if data is None:
        data = getattr(model, "rate_interface", None)
    return None if data is None else interface_from_dict(data)


class InterfaceMemory:
    """One consumer's memory of ``interface`` for a batch of rows: the input history and
    a fresh adapter. Where a row's episode begins is handled here, for every kind."""

    def __init__(self, interface: AgentInterface) -> None:
        self.inputs = interface.inputs
        self.adapter = interface.adapter.fresh()
        self.frames = ObservationHistory(interface.inputs.history)
        self._features: np.ndarray | None = None  # the adapter's, at the last observation

    def observe(self, obs: np.ndarray, starts: np.ndarray, last: np.ndarray | None = None):
        """``(seen, ended)``: the network's input at the env's observations ``obs`` (N, 5),
        the rows of ``starts`` (bool (N,)) beginning an episode there, and, given ``last``
        (a VecEnv's observations with its terminal ones in the rows of ``starts``), its
        input at ``last`` with the features of the period before (else None)."""
        x = self.inputs.scaled(obs)
        ended = None
        if np.any(starts):
            ended = self.frames.push(x if last is None else self.inputs.scaled(last))
            stacked = self.frames.start(x, np.flatnonzero(starts))
            self.adapter.reset(starts)
            ended = None if last is None else np.concatenate([ended, self._features], axis=1)
        else:
            stacked = self.frames.push(x)
        self._features = self.adapter.features(obs)
        return np.concatenate([stacked, self._features], axis=1), ended

    def act(self, obs: np.ndarray, action) -> np.ndarray:
        """The env's actions for the network's ``action`` at ``obs``."""
        return self.adapter.to_env(obs, action)
