"""Road surfaces: a fixed theta, a range sampled at each reset, or a profile over distance;
and, for the surface models, a preset, a profile of presets over distance, or a random
surface drawn at each reset (:class:`RandomSurface`).

``theta`` is the road parameter of the friction models (1 dry, 2.5 wet, 4 icy); a surface
preset names the coefficients of a surface model's curve (``"snow"``).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numba as nb
import numpy as np


@dataclass(frozen=True)
class RoadProfile:
    """Piecewise-constant theta over the distance travelled since the brake onset.

    ``pieces = ((0.0, 1.0), (30.0, 4.0))``: dry for the first 30 m, icy after. The first
    piece starts at 0 m; starts increase strictly; every theta is finite and > 0.
    """

    pieces: tuple[tuple[float, float], ...]

    def __post_init__(self) -> None:
        pieces = tuple((float(d), float(t)) for d, t in self.pieces)
        object.__setattr__(self, "pieces", pieces)
        if not pieces:
            raise ValueError("theta profile must have at least one (distance_m, theta) piece")
        starts = [d for d, _ in pieces]
        if starts[0] != 0.0:
            raise ValueError(f"theta profile must start at distance 0 m, got {starts[0]!r}")
        if any(b <= a for a, b in zip(starts, starts[1:], strict=False)):
            raise ValueError(f"theta profile distances must increase strictly, got {starts}")
        for d, t in pieces:
            if not (math.isfinite(d) and math.isfinite(t)) or t <= 0:
                raise ValueError(f"theta profile piece ({d!r}, {t!r}): theta must be finite > 0")

    @property
    def starts(self) -> np.ndarray:
        return np.array([d for d, _ in self.pieces])

    @property
    def thetas(self) -> np.ndarray:
        return np.array([t for _, t in self.pieces])

    def theta_at(self, distance: float) -> float:
        """theta of the piece that contains ``distance`` [m]."""
        i = int(np.searchsorted(self.starts, distance, side="right")) - 1
        return self.pieces[max(i, 0)][1]


@dataclass(frozen=True)
class SurfaceProfile:
    """Piecewise-constant surface preset over the distance travelled since the brake
    onset, like :class:`RoadProfile` for theta.

    ``pieces = ((0.0, "dry_asphalt"), (30.0, "snow"))``: dry asphalt for the first 30 m,
    snow after. The first piece starts at 0 m; starts increase strictly; every name is a
    string (checked against the friction model's presets by the env config).
    """

    pieces: tuple[tuple[float, str], ...]

    def __post_init__(self) -> None:
        pieces = tuple((float(d), name) for d, name in self.pieces)
        object.__setattr__(self, "pieces", pieces)
        if not pieces:
            raise ValueError("surface profile must have at least one (distance_m, preset) piece")
        starts = [d for d, _ in pieces]
        if starts[0] != 0.0:
            raise ValueError(f"surface profile must start at distance 0 m, got {starts[0]!r}")
        if any(b <= a for a, b in zip(starts, starts[1:], strict=False)):
            raise ValueError(f"surface profile distances must increase strictly, got {starts}")
        for d, name in pieces:
            if not math.isfinite(d) or not isinstance(name, str):
                raise ValueError(
                    f"surface profile piece ({d!r}, {name!r}): the distance must be finite "
                    f"and the preset a name"
                )

    @property
    def starts(self) -> np.ndarray:
        return np.array([d for d, _ in self.pieces])

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(name for _, name in self.pieces)


@dataclass(frozen=True)
class RandomSurface:
    """A surface model's coefficients drawn at each episode's reset (``surface="random"``
    is ``RandomSurface()``), from the car's own generator.

    One draw: two presets ``a`` and ``b`` of ``presets`` (default: all of the model's),
    each uniformly and independently, and ``w ~ U(0, 1)``; then each coefficient the
    presets name (Burckhardt's ``c1, c2, c3``; the Magic Formula's ``B, C, D, E``)::

        x = a_x**(1 - w) * b_x**w * exp(N(0, spread))      (a_x > 0 and b_x > 0)
        x = ((1 - w)*a_x + w*b_x) * exp(N(0, spread))     (otherwise: ice's c3 = 0)

    one normal draw per coefficient, in the order of the model's parameters; the other
    parameters (Burckhardt's ``c4``) keep the model's values. A draw that the model's
    parameter validation refuses (a Magic Formula ``E`` above 1) is drawn again, whole.
    ``spread = 0`` gives the geometric interpolation alone; with one preset and
    ``spread = 0``, that preset.
    """

    presets: tuple[str, ...] | None = None  # preset names (checked by the env config)
    spread: float = 0.1  # [-] standard deviation of each coefficient's log jitter

    MAX_TRIES = 1000  # draws before a refused distribution is an error

    def __post_init__(self) -> None:
        presets = self.presets
        if presets is not None:
            if isinstance(presets, str) or not isinstance(presets, (tuple, list)) or (
                    not presets or not all(isinstance(p, str) for p in presets)):
                raise ValueError(f"RandomSurface: presets must be None or a non-empty "
                                 f"sequence of preset names, got {presets!r}")
            object.__setattr__(self, "presets", tuple(presets))
        spread = self.spread
        if isinstance(spread, bool) or not isinstance(spread, (int, float)) or not (
                math.isfinite(spread) and spread >= 0):
            raise ValueError(f"RandomSurface: spread must be a finite number >= 0, "
                             f"got {spread!r}")
        object.__setattr__(self, "spread", float(spread))

    def names(self, model) -> tuple[str, ...]:
        """The presets drawn from for ``model`` (a surface friction model)."""
        return self.presets if self.presets is not None else tuple(model.surfaces())

    def draw(self, model, rng: np.random.Generator) -> np.ndarray:
        """One record of ``model``'s coefficients (the layout of its ``surface_vector``,
        ``Simulator.surface_params[i]``) drawn from ``rng`` (class doc)."""
        names = self.names(model)
        fields = [f.name for f in dataclasses.fields(model.params_type)]
        record0 = model.surface_vector()
        for _ in range(self.MAX_TRIES):
            a = model.preset(names[int(rng.integers(len(names)))])
            b = model.preset(names[int(rng.integers(len(names)))])
            w = float(rng.uniform())
            keys = [k for k in fields if k in a]
            jitter = np.exp(rng.normal(0.0, self.spread, size=len(keys)))
            record = record0.copy()
            for key, scale in zip(keys, jitter, strict=True):
                xa, xb = a[key], b[key]
                if xa > 0 and xb > 0:
                    x = xa * (xb / xa) ** w  # a^(1-w) * b^w, exactly a where b = a
                else:
                    x = (1.0 - w) * xa + w * xb
                record[fields.index(key)] = x * scale
            try:
                model.with_record(record)
            except ValueError:
                continue
            return record
        raise ValueError(f"{self!r}: no draw of {self.MAX_TRIES} passed {model.name!r}'s "
                         f"parameter checks")


def parse_theta(value, key: str = "theta"):
    """A float, a ``(low, high)`` range (tuple of 2 numbers), or a :class:`RoadProfile`
    (also from a sequence of ``(distance_m, theta)`` pairs). Raises naming ``key``."""
    if isinstance(value, RoadProfile):
        return value
    if isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, bool):
        v = float(value)
        if not math.isfinite(v) or v <= 0:
            raise ValueError(f"{key} must be > 0 (1 dry, 2.5 wet, 4 icy), got {value!r}")
        return v
    if isinstance(value, (tuple, list)) and len(value) > 0:
        if all(isinstance(p, (tuple, list)) and len(p) == 2 for p in value):
            try:
                return RoadProfile(tuple(tuple(p) for p in value))
            except (TypeError, ValueError) as err:
                raise ValueError(f"{key}: {err}") from None
        if len(value) == 2 and all(isinstance(x, (int, float)) for x in value):
            low, high = float(value[0]), float(value[1])
            if not (math.isfinite(low) and math.isfinite(high)) or not 0 < low <= high:
                raise ValueError(f"{key} range must satisfy 0 < low <= high, got {value!r}")
            return (low, high)
    raise ValueError(
        f"{key} must be a number > 0, a (low, high) range or a sequence of "
        f"(distance_m, theta) pieces, got {value!r}"
    )


def piece_table(starts: list[np.ndarray]) -> np.ndarray:
    """The pieces' starts [m] of several profiles as one array ``(profiles, pieces)``, the
    shorter ones padded with ``inf`` (a piece that never starts), for :func:`pieces_now`."""
    table = np.full((len(starts), max(len(s) for s in starts)), np.inf)
    for j, row in enumerate(starts):
        table[j, : len(row)] = row
    return table


@nb.njit(cache=True, _nrt=False, fastmath=False, error_model="python")
def pieces_now(distance, rows, starts, values, out):
    """``out[rows[j]] = values[j, k]`` for every ``j``, where piece ``k`` is the last of
    profile ``j`` that has started at the car's ``distance[rows[j]]`` [m] (``starts[j, 0]``
    is 0): the piece in force, car by car, in one compiled call. ``values``: ``(profiles,
    pieces, width)``, ``out``: ``(cars, width)``."""
    for j in range(rows.size):
        i = rows[j]
        k = 0
        while k + 1 < starts.shape[1] and starts[j, k + 1] <= distance[i]:
            k += 1
        for w in range(values.shape[2]):
            out[i, w] = values[j, k, w]
