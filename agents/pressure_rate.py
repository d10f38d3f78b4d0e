"""Pressure-rate actions: the agent moves the brake pressure instead of setting it.

A rate action ``u`` in [-1, 1] changes the commanded pressure by at most ``max_step``
(a fraction of ``p_max``) per control period, like the build and dump valves of an ABS
modulator: the env's own ``action_mode="pressure_rate"`` map (:mod:`envs.actions`)::

    P_cmd / p_max = clip(P_applied / p_max + max_step * u, 0, 1)

The wrappers here put it in front of a ``pressure``-mode env, for SB3 training with the
input scaling and history below saved with the model.

The applied pressure is observation entry 4 (``pressure``, ``P_applied / p_max``), so
the command needs nothing but the observation: a policy trained on rate actions is an
ordinary policy of ``QuarterCarBraking-v0`` once wrapped in :class:`RatePolicy`.
Learning is easier this way: exploration noise jitters the pressure around its current
value instead of jumping across the whole range (which locks the wheel at once).

What the network sees may also differ from the env's observation, in two ways saved with
the model: a fixed affine scaling (:class:`ObservationScale`) and the changes over the last
``history`` observations (:class:`ObservationHistory`), from which it can read how
``mu_hat`` answers a change of slip: the slope that tells the rising side of the
friction curve from the falling one, which no single observation shows.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from gymnasium import spaces
from stable_baselines3.common.vec_env import VecEnvWrapper

from envs.actions import MODE_PRESSURE_RATE, box_action, commands
from envs.readout import OBS_PRESSURE

from .episodes import EpisodeStarts


def check_number(name: str, value, ok, allowed: str) -> float:
    """``value`` as a float when it is a finite number (not a bool) with ``ok(value)``,
    else ``ValueError``: ``"<name> must be <allowed>, got <value>"``."""
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not (
        math.isfinite(value) and ok(value)
    ):
        raise ValueError(f"{name} must be {allowed}, got {value!r}")
    return float(value)


def check_max_step(max_step: float) -> float:
    """``max_step`` as a float in (0, 1], else ``ValueError`` naming the value."""
    return check_number("max_pressure_step", max_step, lambda x: 0 < x <= 1,
                        "a number in (0, 1]")


def pressure_action(observation: np.ndarray, rate: np.ndarray, max_step: float) -> np.ndarray:
    """The env's pressure action ``2*P_cmd/p_max - 1`` (float32, shape (N, 1) or (1,))
    for rate actions ``rate`` in [-1, 1] (clipped) at ``observation``."""
    obs = np.asarray(observation, dtype=np.float64)
    u = np.asarray(rate, dtype=np.float64).reshape(-1)
    level = commands(MODE_PRESSURE_RATE, u, obs[..., OBS_PRESSURE].reshape(-1), 1.0, max_step)
    return box_action(level, 1.0).reshape(obs.shape[:-1] + (1,))  # P_cmd/p_max as an action


class ObservationScale:
    """A fixed affine map of the observation, ``(obs - center)/scale``, so that every entry
    the network sees has spread of order one (the slip and the pressure move by a few
    hundredths where it matters). Frozen once measured, it is saved with the model."""

    def __init__(self, center, scale) -> None:
        self.center = np.asarray(center, dtype=np.float32)
        self.scale = np.asarray(scale, dtype=np.float32)
        if (self.center.shape != self.scale.shape or not np.all(np.isfinite(self.center))
                or not np.all(self.scale > 0)):
            raise ValueError(f"ObservationScale needs finite centers and positive scales, "
                             f"got {center!r} and {scale!r}")

    @classmethod
    def measure(cls, observations: np.ndarray, floor: float = 1e-2) -> ObservationScale:
        """Mean and standard deviation (at least ``floor``) of sampled observations."""
        obs = np.asarray(observations, dtype=np.float64).reshape(-1, observations.shape[-1])
        return cls(obs.mean(axis=0), np.maximum(obs.std(axis=0), floor))

    def __call__(self, observation) -> np.ndarray:
        return ((np.asarray(observation, dtype=np.float32) - self.center) / self.scale)

    def to_dict(self) -> dict:
        return {"center": self.center.tolist(), "scale": self.scale.tolist()}


def scaled(obs: np.ndarray, obs_scale: ObservationScale | None) -> np.ndarray:
    """``obs`` mapped by ``obs_scale``, or unchanged when there is none."""
    return obs if obs_scale is None else obs_scale(obs)


class ObservationHistory:
    """The last ``history`` observations ``x_t, x_(t-1), ...`` of each of ``n`` rows, shape
    (n, history * dim): newest first, then the one-step differences
    ``x_t - x_(t-1), x_(t-1) - x_(t-2), ...`` (the same information as the frames, but
    with the changes at their own scale). A new episode's row is filled with its first
    observation (differences 0)."""

    def __init__(self, history: int) -> None:
        if isinstance(history, bool) or not isinstance(history, int) or history < 1:
            raise ValueError(f"history must be an integer >= 1, got {history!r}")
        self.history = history
        self._frames: np.ndarray | None = None  # (n, history, dim), oldest first

    def start(self, obs: np.ndarray, rows=None) -> np.ndarray:
        """Begin the episodes of ``rows`` (default: all, for a fresh batch) at ``obs``."""
        obs = np.asarray(obs, dtype=np.float32)
        if rows is None or self._frames is None or self._frames.shape[0] != obs.shape[0]:
            self._frames = np.repeat(obs[:, None, :], self.history, axis=1)
        else:
            self._frames[rows] = obs[rows, None, :]
        return self.stacked()

    def push(self, obs: np.ndarray) -> np.ndarray:
        """Append one observation per row; returns the stacked history."""
        if self._frames is None or self._frames.shape[0] != obs.shape[0]:
            return self.start(obs)
        self._frames[:, :-1] = self._frames[:, 1:]
        self._frames[:, -1] = obs
        return self.stacked()

    def stacked(self) -> np.ndarray:
        frames = self._frames[:, ::-1]  # newest first
        parts = [frames[:, 0]]
        parts += [frames[:, k] - frames[:, k + 1] for k in range(self.history - 1)]
        return np.concatenate(parts, axis=1)


class PressureRateVecEnv(VecEnvWrapper):
    """An SB3 ``VecEnv`` of braking cars taking rate actions (module docstring). Reward and
    info are the wrapped env's; the agent's observation is the wrapped env's, mapped by
    ``obs_scale`` when one is given, with its last ``history - 1`` changes
    (:class:`ObservationHistory`); the raw one sets the pressure."""

    def __init__(self, venv, max_step: float, obs_scale: ObservationScale | None = None,
                 history: int = 1) -> None:
        low, high = venv.observation_space.low, venv.observation_space.high
        if obs_scale is not None:
            low, high = obs_scale(low), obs_scale(high)
        self.frames = ObservationHistory(history)
        spread = np.tile(high - low, history - 1)
        observation_space = spaces.Box(np.concatenate([low, -spread]),
                                       np.concatenate([high, spread]), dtype=np.float32)
        super().__init__(venv, observation_space=observation_space)
        self.max_step = check_max_step(max_step)
        self.obs_scale = obs_scale
        self._obs: np.ndarray | None = None

    @property
    def raw_observation(self) -> np.ndarray:
        """The wrapped env's last observation (what a controller of the plain env sees)."""
        if self._obs is None:
            raise RuntimeError("PressureRateVecEnv: call reset() first")
        return self._obs

    def _scaled(self, obs: np.ndarray) -> np.ndarray:
        return scaled(obs, self.obs_scale)

    def reset(self):
        self._obs = self.venv.reset()
        self._starts = np.ones(self.num_envs, dtype=bool)
        return self.frames.start(self._scaled(self._obs))

    def step_async(self, actions: np.ndarray) -> None:
        if self._obs is None:
            raise RuntimeError("PressureRateVecEnv: call reset() before step()")
        self.venv.step_async(self.env_action(self._obs, actions, self._starts))

    def env_action(self, obs: np.ndarray, actions: np.ndarray, starts: np.ndarray):
        """The wrapped env's pressure actions for the agent's ``actions`` at the raw
        observations ``obs`` (``starts``: the rows whose episode begins at ``obs``)."""
        return pressure_action(obs, actions, self.max_step)

    def step_wait(self):
        obs, rewards, dones, infos = self.venv.step_wait()
        self._obs = obs  # after an autoreset: the new episode's first observation
        self._starts = np.asarray(dones, dtype=bool)
        done = np.flatnonzero(dones)
        if done.size:
            last = obs.copy()
            for i in done:
                last[i] = infos[i]["terminal_observation"]
            ended = self.frames.push(self._scaled(last))
            for i in done:
                infos[i]["terminal_observation"] = ended[i]
            return self.frames.start(self._scaled(obs), done), rewards, dones, infos
        return self.frames.push(self._scaled(obs)), rewards, dones, infos


class RatePolicy:
    """An SB3 model trained on rate actions, seen as a policy of the plain env: its
    ``predict`` takes the env's observations (one or a batch), builds what the network saw
    in training (scaling, history) and returns pressure actions. Its memory (the history,
    and a subclass's controller state) belongs to one stop: cleared where a row's stop
    begins, learned from ``env`` (the env it is made for) or from ``episode_start``
    (:mod:`agents.episodes`), and by :meth:`reset`."""

    action_mode = "pressure"  # the env's action mode its actions are for (envs.actions)

    def __init__(self, model, max_step: float, obs_scale: ObservationScale | None = None,
                 history: int = 1, env=None) -> None:
        self.model = model
        self.max_step = check_max_step(max_step)
        self.obs_scale = obs_scale
        self.frames = ObservationHistory(history)
        self._started = False
        self._episodes = EpisodeStarts(env, type(self).__name__)

    @property
    def has_memory(self) -> bool:
        """Whether the action depends on earlier observations of the stop."""
        return self.frames.history > 1

    def reset(self) -> None:
        """Forget the memory of every row now."""
        self._started = False
        self._episodes.forget()

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        obs = np.asarray(observation, dtype=np.float32)
        rows = obs.reshape(-1, obs.shape[-1])
        starts = self._episodes(rows, episode_start, required=self.has_memory)
        rows_seen = scaled(rows, self.obs_scale)
        if not self._started:
            seen = self.frames.start(rows_seen)
            self._started = True
            starts = np.ones(rows.shape[0], dtype=bool)
        elif np.any(starts):
            self.frames.push(rows_seen)
            seen = self.frames.start(rows_seen, np.flatnonzero(starts))
        else:
            seen = self.frames.push(rows_seen)
        rate, state = self.model.predict(self.network_input(rows, seen, starts), state=state,
                                         episode_start=starts, deterministic=deterministic)
        action = self.env_action(rows, rate, starts)
        return (action[0] if obs.ndim == 1 else action), state

    def network_input(self, rows: np.ndarray, seen: np.ndarray, starts: np.ndarray):
        """What the network sees: the scaled, stacked observations ``seen`` (subclasses
        add inputs computed from the raw observations ``rows``)."""
        return seen

    def env_action(self, rows: np.ndarray, actions: np.ndarray, starts: np.ndarray):
        """The env's pressure actions for the network's ``actions`` at observations
        ``rows`` (``starts``: the rows whose episode begins there)."""
        return pressure_action(rows, actions, self.max_step)


@dataclass(frozen=True)
class RateInterface:
    """How a rate agent meets the env: ``max_step``, the input scaling and the history.
    Saved with the model (``to_dict``) so that :func:`agents.pretrained.as_env_policy`
    rebuilds the same :class:`RatePolicy`."""

    max_step: float
    obs_scale: ObservationScale | None = None
    history: int = 1

    def __post_init__(self) -> None:
        check_max_step(self.max_step)
        ObservationHistory(self.history)  # validates

    def wrap(self, venv) -> PressureRateVecEnv:
        """The training VecEnv: ``venv`` taking rate actions, seen through this interface."""
        return PressureRateVecEnv(venv, self.max_step, self.obs_scale, self.history)

    def policy(self, model, env=None) -> RatePolicy:
        """``model`` as a policy of the plain env (made for ``env``: :class:`RatePolicy`)."""
        return RatePolicy(model, self.max_step, self.obs_scale, self.history, env)

    def to_dict(self) -> dict:
        scale = None if self.obs_scale is None else self.obs_scale.to_dict()
        return {"max_step": self.max_step, "obs_scale": scale, "history": self.history}

    @classmethod
    def from_dict(cls, data: dict) -> RateInterface:
        scale = data.get("obs_scale")
        return cls(data["max_step"], None if scale is None else ObservationScale(**scale),
                   data.get("history", 1))
