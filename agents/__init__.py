"""Controllers and learned policies for the braking environments."""

from .controllers import CONTROLLERS, make_controller
from .pretrained import load_pretrained, pretrained_names
from .sb3_vec_env import BrakingVecEnv, make_sb3_vec_env

__all__ = [
    "CONTROLLERS", "BrakingVecEnv", "load_pretrained", "make_controller", "make_sb3_vec_env",
    "pretrained_names",
]
