"""The worked example of a user friction model: Burckhardt's tyre curve, written with
nothing but the public interface (:class:`StaticFrictionModel`), a parameter dataclass
and a numba-compilable ``curve``. Copy this file to plug in your own model.

The same curve is also a built-in, ``"burckhardt"`` (:mod:`envs.friction.burckhardt`),
inlined in the core's vectorised path and with named road-surface presets; this example
runs through the general path for user models (a compiled function pointer and a
finite-difference Jacobian).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from .base import FrictionParams, StaticFrictionModel


@dataclass(frozen=True)
class BurckhardtExampleParams(FrictionParams):
    """Dry-asphalt coefficients of Burckhardt (1993)."""

    c1: float = 1.2801  # [-] peak-level coefficient
    c2: float = 23.99  # [-] initial-slope shape
    c3: float = 0.52  # [-] sliding decrease
    c4: float = 0.02  # [s/m] speed decay

    def _check(self) -> None:
        for name in ("c1", "c2"):
            self._require(name, getattr(self, name) > 0, "> 0")
        for name in ("c3", "c4"):
            self._require(name, getattr(self, name) >= 0, ">= 0")


class BurckhardtExample(StaticFrictionModel):
    """``mu = (c1*(1 - exp(-c2*s)) - c3*s) * exp(-c4*v) / theta``, as a user model."""

    name = "burckhardt_example"
    params_type = BurckhardtExampleParams

    @staticmethod
    def curve(slip, v, theta, p):
        return (p[0] * (1.0 - math.exp(-p[1] * slip)) - p[2] * slip) * math.exp(-p[3] * v) / theta
