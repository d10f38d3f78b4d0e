"""Where a policy's memory ends: the rows of its observations that begin a new stop.

A policy with memory (a controller's integrators and phases, the extremum seeker's state,
a learned policy's input history) must forget a row's memory where that row's stop
begins, so that one instance reused over stops acts on each exactly as a fresh one. It
learns of the starts in one of two ways:

* ``episode_start`` (SB3's convention: True where the observation is the first of an
  episode), when the caller gives it;
* the env it was made for, in a plain Gymnasium loop that gives none: every braking
  front-end (the single env, the native vector env, the SB3 adapters) counts the episodes
  each car has begun (``episodes``) and keeps the observations it returned last
  (``observation_values``). When the observation given to ``predict`` is that env's
  current one, a row whose count changed since the policy's last look begins a stop:
  resets, autoresets of either vector front-end and reset options alike.

Given both, a row begins a stop where either says so. A policy's first look (since it
was made or reset) begins every row's stop. Where neither can tell after that (no env, or
an observation that is not the env's, and no ``episode_start``), ``predict`` raises
``ValueError`` rather than guess.
"""

from __future__ import annotations

import numpy as np


def braking_front_end(env):
    """The braking front-end under ``env``'s Gymnasium or SB3 wrappers, or None when there
    is none (no ``episodes`` and ``observation_values``)."""
    while env is not None:
        if hasattr(env, "episodes") and hasattr(env, "observation_values"):
            return env
        inner = getattr(env, "venv", None)  # an SB3 VecEnvWrapper
        if inner is None:
            inner = getattr(env, "env", None)  # a Gymnasium wrapper
        env = inner
    return None


class EpisodeStarts:
    """The episode starts of the rows of ``predict``'s observations (module doc) for a
    policy named ``owner`` made for ``env`` (None: no env)."""

    def __init__(self, env, owner: str) -> None:
        self.front = braking_front_end(env)
        self.owner = owner
        self._seen: np.ndarray | None = None  # the front-end's episode counts, last look
        self._fresh = True  # no look since made or reset

    def __call__(self, obs: np.ndarray, episode_start=None, required: bool = True):
        """bool (N,): the rows of ``obs`` (N, dim) that begin a stop. Where nothing tells,
        ``ValueError``, or no starts when not ``required`` (a policy without memory)."""
        n = obs.shape[0]
        given = None
        if episode_start is not None:
            given = np.asarray(episode_start, dtype=bool).reshape(-1)
            if given.shape[0] != n:
                raise ValueError(f"{self.owner}.predict: episode_start has {given.shape[0]} "
                                 f"entries for {n} observations")
        front, fresh = self.front, self._fresh
        self._fresh = False
        if front is not None and np.array_equal(front.observation_values, obs):
            counts = front.episodes
            seen = self._seen
            starts = (np.ones(n, dtype=bool) if fresh or seen is None
                      or seen.shape != counts.shape else counts != seen)
            self._seen = counts.copy()
            return starts if given is None else starts | given
        if fresh:
            return np.ones(n, dtype=bool)
        if given is not None:
            return given
        if not required:
            return np.zeros(n, dtype=bool)
        if front is None:
            raise ValueError(
                f"{self.owner} has memory of the stop it drives and was made without a "
                f"braking env, so it cannot tell where a new stop begins: make it for the "
                f"env (load_pretrained(name, env=env), make_controller(name, env)) or give "
                f"predict episode_start (True at each episode's first observation)")
        raise ValueError(
            f"{self.owner} was given an observation that is not the current one of the env "
            f"it was made for, and no episode_start, so it cannot tell where a new stop "
            f"begins: step the env it was made for, or give predict episode_start")

    def forget(self) -> None:
        """Treat every row as beginning a stop at the next look (after ``reset()``)."""
        self._fresh = True
