"""Friction models by name: ``make_friction_model("lugre_pseudo_static", theta=...)``."""

from __future__ import annotations

from .base import FrictionModel
from .burckhardt import Burckhardt
from .lugre import LuGreDynamic, LuGrePseudoStatic
from .magic_formula import MagicFormula
from .parameter_based import ParameterBased
from .presets import SurfaceFrictionModel

FRICTION_MODELS: dict[str, type[FrictionModel]] = {
    cls.name: cls
    for cls in (LuGreDynamic, LuGrePseudoStatic, ParameterBased, Burckhardt, MagicFormula)
}
SEED_MODELS = ("lugre_dynamic", "lugre_pseudo_static", "parameter_based")  # the seed's three
SURFACE_MODELS = ("burckhardt", "magic_formula")  # the built-ins with surface presets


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


def _model_class(name: str) -> type[FrictionModel]:
    try:
        return FRICTION_MODELS[name]
    except (KeyError, TypeError):
        raise ValueError(
            f"unknown friction model {name!r}; valid names: {sorted(FRICTION_MODELS)}"
        ) from None


def make_friction_model(name: str, **params) -> FrictionModel:
    """Build the friction model registered as ``name`` with parameter overrides; the
    surface models also take ``surface=`` (a preset name, :func:`surfaces`)."""
    return _model_class(name)(**params)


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


def surfaces(model) -> tuple[str, ...]:
    """The surface presets of ``model`` (a registered name, a model class or instance),
    in their table's order; ``()`` for a model without presets.

    >>> surfaces("magic_formula")
    ('dry', 'wet', 'snow', 'ice')
    """
    cls = _model_class(model) if isinstance(model, str) else model
    if isinstance(cls, FrictionModel):
        cls = type(cls)
    if not (isinstance(cls, type) and issubclass(cls, FrictionModel)):
        raise TypeError(f"surfaces expects a model name, class or instance, got {model!r}")
    return cls.surfaces() if issubclass(cls, SurfaceFrictionModel) else ()
