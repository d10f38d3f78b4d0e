"""rl-baselines3-zoo support: the callback that ``train/hyperparams/zoo/*.yml`` names.

Zoo builds the rate interface from the YAML's ``vec_env_wrapper`` entry, a
:class:`~agents.pressure_rate.PressureRateVecEnv` around its ``DummyVecEnv``.
:class:`SaveRateInterface` (the YAML's ``callback``) stores that interface on the model as
``rate_interface``, as ``python -m train train`` does, so that every model zoo saves (final,
best, checkpoints) is a policy of the plain env through
:func:`agents.pretrained.as_env_policy` and ``python -m train evaluate --policy``.
"""

from __future__ import annotations

from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.vec_env import VecEnvWrapper

from .pressure_rate import PressureRateVecEnv, RateInterface


def find_rate_env(venv) -> PressureRateVecEnv | None:
    """The :class:`PressureRateVecEnv` in ``venv``'s chain of wrappers, or None."""
    while venv is not None:
        if isinstance(venv, PressureRateVecEnv):
            return venv
        venv = venv.venv if isinstance(venv, VecEnvWrapper) else None
    return None


class SaveRateInterface(BaseCallback):
    """At the start of training, set ``model.rate_interface`` to the interface of the
    training env's :class:`PressureRateVecEnv` (None when it takes pressure actions)."""

    def _on_training_start(self) -> None:
        env = find_rate_env(self.training_env)
        interface = None if env is None else RateInterface(
            env.max_step, env.obs_scale, env.frames.history
        )
        self.model.rate_interface = None if interface is None else interface.to_dict()

    def _on_step(self) -> bool:
        return True
