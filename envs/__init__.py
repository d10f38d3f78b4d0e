"""Quarter-car ABS braking: plant, friction models, the compiled simulation core and the
Gymnasium environments. Importing the package registers ``QuarterCarBraking-v0``."""

__version__ = "0.8.0"  # the project's version (pyproject.toml reads it)

from gymnasium.envs.registration import register, registry

from .config import MAX_EPISODE_TIME, default_config
from .params import VehicleParams

ENV_ID = "QuarterCarBraking-v0"
MAX_EPISODE_STEPS = int(round(MAX_EPISODE_TIME / default_config()["control_dt"]))

if ENV_ID not in registry:  # importing twice (or reloading) must not warn
    register(
        id=ENV_ID,
        entry_point="envs.braking_env:QuarterCarBrakingEnv",
        vector_entry_point="envs.vector_env:QuarterCarBrakingVectorEnv",
        max_episode_steps=MAX_EPISODE_STEPS,
    )

__all__ = ["ENV_ID", "MAX_EPISODE_STEPS", "VehicleParams", "__version__", "default_config"]
