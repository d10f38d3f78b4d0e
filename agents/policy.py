"""An SB3 model trained through an agent interface (:mod:`agents.interfaces`), as a policy
of the plain env: its ``predict`` takes the env's observations (one or a batch), builds
what the network saw in training and returns the env's actions in the adapter's
``action_mode``."""

from __future__ import annotations

import numpy as np

from .episodes import EpisodeStarts
from .interfaces import AgentInterface, InterfaceMemory


class LearnedPolicy:
    """``model`` seen through ``interface``, made for ``env`` (None: no env). Its memory
    (the input history, the adapter's state) belongs to one stop: cleared where a row's
    stop begins, learned from ``env`` or from ``episode_start`` (:mod:`agents.episodes`),
    and by :meth:`reset`."""

    def __init__(self, model, interface: AgentInterface, env=None) -> None:
        names = getattr(getattr(env, "unwrapped", env), "observation_names", None)
        if names is not None:
            interface.inputs.check(np.zeros((1, len(names))), names)
        self.model = model
        self.interface = interface
        self._memory = InterfaceMemory(interface)
        self._episodes = EpisodeStarts(env, type(self).__name__)

    @property
    def action_mode(self) -> str:
        """The env's action mode its actions are for (:mod:`envs.actions`)."""
        return self.interface.adapter.action_mode

    @property
    def env_kwargs(self) -> dict:
        """The env config keys its observation needs: those it was trained with
        (``{"peak_estimator": "rls"}``), and ``peak_estimator`` None when it was trained
        without (the observation's width)."""
        return {"peak_estimator": None, **dict(self.interface.inputs.env_kwargs)}

    @property
    def has_memory(self) -> bool:
        """Whether the action depends on earlier observations of the stop."""
        return self.interface.has_memory

    def reset(self) -> None:
        """Forget the memory of every row now."""
        self._episodes.forget()

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        """SB3's ``predict``: the env's actions for ``observation`` (shape (dim,) or (N,
        dim), ``dim`` the entries it was trained on: 5, or 8 with a peak estimator; a
        ``ValueError`` says which env config gives them), and the model's ``state``."""
        obs = np.asarray(observation, dtype=np.float32)
        rows = obs.reshape(-1, obs.shape[-1])
        self.interface.inputs.check(rows)
        starts = self._episodes(rows, episode_start, required=self.has_memory)
        seen, _ = self._memory.observe(rows, starts)
        action, state = self.model.predict(seen, state=state, episode_start=starts,
                                           deterministic=deterministic)
        action = self._memory.act(rows, action)
        return (action[0] if obs.ndim == 1 else action), state
