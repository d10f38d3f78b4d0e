"""The friction potential of a road, the truth a peak estimator is scored against
(docs/model.md section 11): at speed ``v`` on road ``theta`` (and, for a surface model, the
car's parameter record) the constrained best slip and the peak of the steady curve::

    lambda*(v) = argmax over 0 < slip <= lock_slip of mu_ss(slip; v, road),
    mu_max(v)  = mu_ss(lambda*(v); v, road)

tabulated by :meth:`envs.friction.base.FrictionModel.peaks` at ``SPEEDS`` and
interpolated linearly in speed.
"""

from __future__ import annotations

import numpy as np

from .base import FrictionModel
from .presets import SurfaceFrictionModel

SPEEDS = np.linspace(0.0, 60.0, 241)  # [m/s] the tables' speeds (0.25 m/s apart)
KEPT_ROADS = 1024  # roads whose tables are kept (randomised roads draw a new one per stop)
_STEP = SPEEDS[1] - SPEEDS[0]


class FrictionPotential:
    """``lambda*`` and ``mu_max`` of each car of a batch, at its speed and road.

    ``model``: the friction model; ``lock_slip``: the bound of the best slip. The tables
    of a road are built once (``peaks`` at the 241 speeds) and kept (the last
    ``KEPT_ROADS``); :meth:`at` looks up every car, building a car's tables again only where
    its road changed."""

    def __init__(self, model: FrictionModel, lock_slip: float) -> None:
        self.model = model
        self.lock_slip = float(lock_slip)
        self.surfaces = isinstance(model, SurfaceFrictionModel)
        self._tables: dict[tuple, tuple[np.ndarray, np.ndarray]] = {}
        self._keys: np.ndarray | None = None  # (n, road key) of the cars' tables
        self._lam: np.ndarray | None = None  # (n, len(SPEEDS))
        self._mu: np.ndarray | None = None

    def tables(self, theta: float, record=None) -> tuple[np.ndarray, np.ndarray]:
        """``(lambda*, mu_max)`` at ``SPEEDS`` on road ``theta`` (a surface model: on the
        parameter record ``record``, ``Simulator.surface_params[i]``)."""
        key = (float(theta),) if record is None else (float(theta), *map(float, record))
        if key not in self._tables:
            if len(self._tables) >= KEPT_ROADS:
                self._tables.clear()  # the cars' own rows are kept in _lam and _mu
            model = self.model
            if record is not None and self.surfaces:
                model = model.with_record(record)
            self._tables[key] = model.peaks(SPEEDS, float(theta), self.lock_slip)
        return self._tables[key]

    def at(self, v, theta, records=None) -> tuple[np.ndarray, np.ndarray]:
        """``(lambda*, mu_max)`` of every car at speeds ``v`` [m/s] on roads ``theta`` (one
        per car), ``records`` a surface model's per-car parameters (None otherwise)."""
        v = np.asarray(v, dtype=float)
        keys = np.asarray(theta, dtype=float).reshape(-1, 1)
        if records is not None and self.surfaces:
            keys = np.column_stack([keys, records])
        if self._keys is None or self._keys.shape != keys.shape:
            self._keys = np.full(keys.shape, np.nan)
            self._lam = np.empty((keys.shape[0], SPEEDS.size))
            self._mu = np.empty((keys.shape[0], SPEEDS.size))
        for i in np.flatnonzero(np.any(keys != self._keys, axis=1)):
            record = keys[i, 1:] if keys.shape[1] > 1 else None
            self._lam[i], self._mu[i] = self.tables(keys[i, 0], record)
            self._keys[i] = keys[i]
        x = np.clip(v, SPEEDS[0], SPEEDS[-1]) / _STEP
        j = np.minimum(x.astype(np.int64), SPEEDS.size - 2)
        frac = x - j
        rows = np.arange(v.size)
        lam = self._lam[rows, j] * (1.0 - frac) + self._lam[rows, j + 1] * frac
        mu = self._mu[rows, j] * (1.0 - frac) + self._mu[rows, j + 1] * frac
        return lam, mu
