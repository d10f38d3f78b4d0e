"""Tyre/road friction models (MODEL.md section 3), braking-positive."""

from .base import FrictionModel, FrictionParams, StaticFrictionModel
from .burckhardt import Burckhardt, BurckhardtParams
from .lugre import LuGreDynamic, LuGreDynamicParams, LuGrePseudoStatic, LuGrePseudoStaticParams
from .parameter_based import ParameterBased, ParameterBasedParams
from .registry import (
    BUILTIN_MODELS,
    FRICTION_MODELS,
    make_friction_model,
    register_friction_model,
    resolve_friction_model,
)

__all__ = [
    "BUILTIN_MODELS",
    "FRICTION_MODELS",
    "Burckhardt",
    "BurckhardtParams",
    "FrictionModel",
    "FrictionParams",
    "LuGreDynamic",
    "LuGreDynamicParams",
    "LuGrePseudoStatic",
    "LuGrePseudoStaticParams",
    "ParameterBased",
    "ParameterBasedParams",
    "StaticFrictionModel",
    "make_friction_model",
    "register_friction_model",
    "resolve_friction_model",
]
