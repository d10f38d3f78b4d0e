"""Road-surface models: static curves with named presets of their coefficients.

A :class:`SurfaceFrictionModel` is a :class:`StaticFrictionModel` whose parameter vector
(at most ``N_SURFACE`` numbers) the compiled core reads per car, so that a road can
change the surface along its length (``surface=[(distance_m, preset), ...]`` in the env
config). A preset names the coefficients of one surface; the other parameters (such as
Burckhardt's speed decay ``c4``) keep the model's values.

>>> model = make_friction_model("burckhardt", surface="snow")
>>> model.surface, model.params.c1
('snow', 0.1946)
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import asdict, fields
from types import MappingProxyType
from typing import ClassVar

import numpy as np

from .base import N_SURFACE, SURFACE_KERNELS, StaticFrictionModel


class SurfaceFrictionModel(StaticFrictionModel):
    """A static curve with named road-surface presets (``presets``: name -> coefficient
    overrides; ``default_surface``: the one the parameter defaults equal).

    ``Model(surface="snow", **params)``: the preset's coefficients, then ``params`` on top
    (any coefficient may be overridden by keyword). The core reads the parameter vector
    of these models per car, which only its built-in surface kernels do: a subclass must
    have a ``kernel_id`` in ``base.SURFACE_KERNELS`` (subclass ``Burckhardt`` or
    ``MagicFormula`` to change their presets; a new curve is a
    :class:`StaticFrictionModel`).
    """

    presets: ClassVar[Mapping[str, Mapping[str, float]]] = MappingProxyType({})
    default_surface: ClassVar[str] = ""

    def __init_subclass__(cls, **kwargs) -> None:
        super().__init_subclass__(**kwargs)
        if cls.kernel_id not in SURFACE_KERNELS:
            raise TypeError(
                f"{cls.__name__} must have a kernel_id in SURFACE_KERNELS (a built-in "
                f"surface kernel), got {cls.kernel_id}"
            )

    def __init__(self, surface: str | None = None, **params) -> None:
        if surface is not None:
            params = {**self.preset(surface), **params}
        super().__init__(**params)
        if self._p.size > N_SURFACE:
            raise TypeError(
                f"{type(self).__name__} has {self._p.size} parameters; a surface model may "
                f"have at most {N_SURFACE}"
            )

    @classmethod
    def surfaces(cls) -> tuple[str, ...]:
        """The names of the presets, in their table's order."""
        return tuple(cls.presets)

    @classmethod
    def preset(cls, surface: str) -> dict[str, float]:
        """The coefficients of preset ``surface``; a ``ValueError`` lists the valid names."""
        if not isinstance(surface, str) or surface not in cls.presets:
            raise ValueError(
                f"unknown surface {surface!r} for friction model {cls.name!r}; valid "
                f"surfaces: {list(cls.presets)}"
            )
        return dict(cls.presets[surface])

    @property
    def surface(self) -> str | None:
        """The preset whose coefficients the parameters hold, or None (overridden)."""
        values = asdict(self.params)
        for name, coefficients in self.presets.items():
            if all(values[k] == v for k, v in coefficients.items()):
                return name
        return None

    def with_surface(self, surface: str) -> SurfaceFrictionModel:
        """This model with the coefficients of preset ``surface`` (the others kept)."""
        return type(self)(**{**asdict(self.params), **self.preset(surface)})

    def with_record(self, record) -> SurfaceFrictionModel:
        """This model with the parameters of a per-car record of the core (the first
        entries of :meth:`surface_vector`'s layout; ``Simulator.surface_params[i]``)."""
        names = [f.name for f in fields(self.params_type)]
        return type(self)(**{k: float(x) for k, x in zip(names, record, strict=False)})

    def surface_vector(self, surface: str | None = None) -> np.ndarray:
        """The per-car parameter record of the core (``N_SURFACE`` numbers, zero-padded):
        this model's parameters, or those of :meth:`with_surface` ``(surface)``."""
        p = (self if surface is None else self.with_surface(surface))._p
        out = np.zeros(N_SURFACE)
        out[: p.size] = p
        return out


def check_presets(cls: type[SurfaceFrictionModel]) -> type[SurfaceFrictionModel]:
    """Class decorator: every preset names fields of ``cls.params_type``, and the
    defaults of the parameters equal ``cls.default_surface``."""
    names = {f.name: f.default for f in fields(cls.params_type)}
    for surface, coefficients in cls.presets.items():
        unknown = set(coefficients) - set(names)
        if unknown:
            raise TypeError(f"preset {surface!r} of {cls.__name__} has unknown fields {unknown}")
    default = cls.presets[cls.default_surface]
    if any(names[k] != v for k, v in default.items()):
        raise TypeError(f"{cls.__name__}'s defaults differ from preset {cls.default_surface!r}")
    return cls
