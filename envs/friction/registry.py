"""Friction models by name: ``make_friction_model("lugre_pseudo_static", theta=...)``."""

from __future__ import annotations

from .base import FrictionModel
from .lugre import LuGreDynamic, LuGrePseudoStatic
from .parameter_based import ParameterBased

FRICTION_MODELS: dict[str, type[FrictionModel]] = {
    cls.name: cls for cls in (LuGreDynamic, LuGrePseudoStatic, ParameterBased)
}
BUILTIN_MODELS = tuple(FRICTION_MODELS)


def register_friction_model(cls: type[FrictionModel]) -> type[FrictionModel]:
    """Make a :class:`FrictionModel` subclass available by its ``name`` (usable as a
    class decorator). Re-registering the same class is a no-op."""
    if not (isinstance(cls, type) and issubclass(cls, FrictionModel)):
        raise TypeError(f"register_friction_model expects a FrictionModel subclass, got {cls!r}")
    existing = FRICTION_MODELS.get(cls.name)
    if existing is not None and existing is not cls:
        raise ValueError(
            f"friction model name {cls.name!r} is already taken by {existing.__name__}"
        )
    FRICTION_MODELS[cls.name] = cls
    return cls


def make_friction_model(name: str, **params) -> FrictionModel:
    """Build the friction model registered as ``name`` with parameter overrides."""
    try:
        cls = FRICTION_MODELS[name]
    except (KeyError, TypeError):
        raise ValueError(
            f"unknown friction model {name!r}; valid names: {sorted(FRICTION_MODELS)}"
        ) from None
    return cls(**params)


def resolve_friction_model(spec) -> FrictionModel:
    """A :class:`FrictionModel` from a registered name or an instance (returned as is)."""
    if isinstance(spec, FrictionModel):
        return spec
    if isinstance(spec, str):
        return make_friction_model(spec)
    raise TypeError(
        f"friction_model must be a name in {sorted(FRICTION_MODELS)} or a FrictionModel "
        f"instance, got {spec!r}"
    )
