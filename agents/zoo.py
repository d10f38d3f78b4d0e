"""rl-baselines3-zoo support: the VecEnv wrapper and the callback that
``train/hyperparams/zoo/*.yml`` name.

Zoo builds the rate interface from the YAML's ``vec_env_wrapper`` entry,
:func:`rate_vec_env` around its ``DummyVecEnv``. :class:`SaveAgentInterface` (the YAML's
``callback``) stores that interface on the model as ``agent_interface``, as ``python -m
train train`` does, so that every model zoo saves (final, best, checkpoints) is a policy of
the plain env through :func:`agents.pretrained.as_env_policy` and ``python -m train
evaluate --policy``.
"""

from __future__ import annotations

from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.vec_env import VecEnvWrapper

from .adapters import RateAdapter
from .inputs import Inputs
from .interface_vec_env import InterfaceVecEnv
from .interfaces import AgentInterface


def rate_vec_env(venv, max_step: float, history: int = 1) -> InterfaceVecEnv:
    """``venv`` taking rate actions of ``max_step`` (:class:`agents.adapters.RateAdapter`),
    its observations seen with their ``history``, unscaled."""
    return InterfaceVecEnv(venv, AgentInterface(Inputs(None, history), RateAdapter(max_step)))


def find_interface_env(venv) -> InterfaceVecEnv | None:
    """The :class:`InterfaceVecEnv` in ``venv``'s chain of wrappers, or None."""
    while venv is not None:
        if isinstance(venv, InterfaceVecEnv):
            return venv
        venv = venv.venv if isinstance(venv, VecEnvWrapper) else None
    return None


class SaveAgentInterface(BaseCallback):
    """At the start of training, set ``model.agent_interface`` to the record of the
    training env's interface (None when the model acts on the env directly)."""

    def _on_training_start(self) -> None:
        env = find_interface_env(self.training_env)
        self.model.agent_interface = None if env is None else env.interface.to_dict()

    def _on_step(self) -> bool:
        return True
