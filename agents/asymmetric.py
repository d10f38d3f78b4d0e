"""An SB3 actor-critic whose critic sees inputs that its actor does not (an asymmetric
actor-critic): the last ``privileged`` entries of the observation reach the value network
only. The actor's features are the flattened observation with those entries set to 0, so
its action, and the trained policy, never depend on them; the critic's are the whole
observation. Used for residual agents trained with ``privileged_critic``
(:mod:`agents.residual`, whose ``PRIVILEGED_INPUTS`` come last).
"""

from __future__ import annotations

import torch as th
from stable_baselines3.common.policies import ActorCriticPolicy
from stable_baselines3.common.torch_layers import FlattenExtractor


class MaskedFlatten(FlattenExtractor):
    """The flattened observation with its last ``privileged`` entries set to 0."""

    def __init__(self, observation_space, privileged: int) -> None:
        super().__init__(observation_space)
        if not 0 < privileged < self.features_dim:
            raise ValueError(f"privileged must be in [1, {self.features_dim - 1}], "
                             f"got {privileged!r}")
        mask = th.ones(self.features_dim)
        mask[-privileged:] = 0.0
        self.register_buffer("mask", mask)

    def forward(self, observations: th.Tensor) -> th.Tensor:
        return super().forward(observations) * self.mask


class AsymmetricActorCriticPolicy(ActorCriticPolicy):
    """SB3's ``MlpPolicy`` (separate feature extractors for the actor and the critic)
    whose actor sees the observation less its last ``privileged`` entries (module doc)."""

    def __init__(self, observation_space, action_space, lr_schedule, privileged: int = 1,
                 **kwargs) -> None:
        self.privileged = int(privileged)
        super().__init__(observation_space, action_space, lr_schedule,
                         **{**kwargs, "share_features_extractor": False})
        # the mask has no parameters: the optimizer built above is unchanged
        self.pi_features_extractor = MaskedFlatten(observation_space, self.privileged)
        self.features_extractor = self.pi_features_extractor

    def _get_constructor_parameters(self) -> dict:
        return {**super()._get_constructor_parameters(), "privileged": self.privileged}
