"""Tyre/road friction models (docs/model.md sections 3 and 9), braking-positive.

The worked example of a user model, :mod:`envs.friction.example_user_model`, is not
exported: import it from its module.
"""

from .base import FrictionModel, FrictionParams, StaticFrictionModel
from .burckhardt import BURCKHARDT_PRESETS, Burckhardt, BurckhardtParams
from .lugre import LuGreDynamic, LuGreDynamicParams, LuGrePseudoStatic, LuGrePseudoStaticParams
from .magic_formula import MAGIC_FORMULA_PRESETS, MagicFormula, MagicFormulaParams
from .parameter_based import ParameterBased, ParameterBasedParams
from .presets import SurfaceFrictionModel
from .registry import (
    FRICTION_MODELS,
    SEED_MODELS,
    SURFACE_MODELS,
    make_friction_model,
    register_friction_model,
    resolve_friction_model,
    surfaces,
)

__all__ = [
    "BURCKHARDT_PRESETS",
    "FRICTION_MODELS",
    "MAGIC_FORMULA_PRESETS",
    "SEED_MODELS",
    "SURFACE_MODELS",
    "Burckhardt",
    "BurckhardtParams",
    "FrictionModel",
    "FrictionParams",
    "LuGreDynamic",
    "LuGreDynamicParams",
    "LuGrePseudoStatic",
    "LuGrePseudoStaticParams",
    "MagicFormula",
    "MagicFormulaParams",
    "ParameterBased",
    "ParameterBasedParams",
    "StaticFrictionModel",
    "SurfaceFrictionModel",
    "make_friction_model",
    "register_friction_model",
    "resolve_friction_model",
    "surfaces",
]
