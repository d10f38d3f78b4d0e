"""Controllers and learned policies for the braking environments."""

from .sb3_vec_env import BrakingVecEnv, make_sb3_vec_env

__all__ = ["BrakingVecEnv", "make_sb3_vec_env"]
