"""What the network sees: the env's observation through a fixed affine scaling
(:class:`ObservationScale`), with the changes over its last ``history`` observations
(:class:`ObservationHistory`), followed by the extra features of the adapter
(:mod:`agents.adapters`; none for most kinds)::

    x = [scale(o_t), scale(o_t) - scale(o_(t-1)), ..., features]

From the changes the network can read how ``mu_hat`` answers a change of slip: the slope
that tells the rising side of the friction curve from the falling one, which no single
observation shows. :class:`Inputs` (the scaling and the history) is saved with the model.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from gymnasium import spaces

from envs.observation import OBSERVATION_NAMES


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

    def __eq__(self, other) -> bool:
        return (isinstance(other, ObservationScale) and np.array_equal(self.center, other.center)
                and np.array_equal(self.scale, other.scale))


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


@dataclass(frozen=True)
class Inputs:
    """What the network sees of the observation (module doc): the scaling ``scale``
    (None: the observation as it is) and the ``history`` (1: the observation alone), of
    the env observation named ``names`` (default: the five entries,
    :data:`envs.observation.OBSERVATION_NAMES`), which the env config keys ``env_kwargs``
    (a tuple of ``(key, value)`` pairs, for example ``(("peak_estimator", "rls"),)``)
    give."""

    scale: ObservationScale | None = None
    history: int = 1
    names: tuple[str, ...] = OBSERVATION_NAMES
    env_kwargs: tuple = ()

    def __post_init__(self) -> None:
        if self.scale is not None and not isinstance(self.scale, ObservationScale):
            raise ValueError(f"inputs scale must be an ObservationScale or None, got "
                             f"{self.scale!r}")
        ObservationHistory(self.history)  # validates
        if self.scale is not None and self.scale.center.shape != (len(self.names),):
            raise ValueError(f"inputs scale has {self.scale.center.size} entries for an "
                             f"observation of {len(self.names)} ({list(self.names)})")

    def check(self, obs: np.ndarray, names=None) -> None:
        """A ``ValueError`` in one line unless ``obs`` (N, dim) has this observation's
        width (and, given, the env's ``names`` are these)."""
        if obs.shape[-1] != len(self.names) or (names is not None
                                                and tuple(names) != self.names):
            got = (f"{obs.shape[-1]} entries" if names is None
                   else f"the entries {list(names)}")
            need = ", ".join(f"{k}={v!r}" for k, v in self.env_kwargs) or "the default config"
            raise ValueError(f"the policy was trained on the observation {list(self.names)} "
                             f"({len(self.names)} entries), got {got}: make its env with "
                             f"{need}")

    def scaled(self, obs: np.ndarray) -> np.ndarray:
        """``obs`` mapped by the scaling, or unchanged when there is none."""
        return obs if self.scale is None else self.scale(obs)

    def space(self, observation_space: spaces.Box, feature_bounds: np.ndarray) -> spaces.Box:
        """The network's observation space for the env's ``observation_space``: the
        scaled bounds, the changes within the bounds' spread, then the features within
        ``+-feature_bounds``."""
        low, high = observation_space.low, observation_space.high
        if self.scale is not None:
            low, high = self.scale(low), self.scale(high)
        spread = np.tile(high - low, self.history - 1)
        bound = np.asarray(feature_bounds, dtype=np.float32)
        return spaces.Box(np.concatenate([low, -spread, -bound]),
                          np.concatenate([high, spread, bound]), dtype=np.float32)

    def to_dict(self) -> dict:
        """The saved record; ``names`` and ``env_kwargs`` only when not the defaults."""
        out = {"scale": None if self.scale is None else self.scale.to_dict(),
               "history": self.history}
        if self.names != OBSERVATION_NAMES or self.env_kwargs:
            out["names"] = list(self.names)
            out["env_kwargs"] = dict(self.env_kwargs)
        return out

    @classmethod
    def from_dict(cls, data: dict) -> Inputs:
        scale = data["scale"]
        return cls(None if scale is None else ObservationScale(**scale), data["history"],
                   tuple(data.get("names", OBSERVATION_NAMES)),
                   tuple(data.get("env_kwargs", {}).items()))
