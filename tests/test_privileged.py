"""A privileged critic for residual agents (agents/residual.py, agents/asymmetric.py): the
critic's inputs are the true best slip of every car (against an argmax of its true
steady friction at its exact speed, on a grid ten times finer than the oracle's), the
actor never depends on them and the critic does, the interface's save and reload, and
the YAML key's errors."""

import numpy as np
import pytest
from stable_baselines3 import PPO

from agents.asymmetric import AsymmetricActorCriticPolicy
from agents.interfaces import interface_from_dict
from agents.residual import INPUTS, PRIVILEGED_INPUTS, ResidualInterface
from envs.friction import SurfaceFrictionModel
from train.train import make_env, rate_interface, train, training_groups

P_MAX, DT, LOCK = 8000.0, 0.005, 0.5


def _wrapped(n_envs: int = 16):
    groups = training_groups(("lugre_dynamic", "burckhardt"), {})
    interface = ResidualInterface(0.0, P_MAX, DT, LOCK, None, 1, gain=4.0, privileged=True)
    return interface.wrap(make_env(groups, n_envs, 0))


def _best_slip(sim, j: int, s_max: float) -> float:
    """The argmax of car ``j``'s true steady friction over [0.02, s_max], 20001 slips."""
    model = sim.model
    if isinstance(model, SurfaceFrictionModel):
        model = model.with_record(sim.surface_params[j])
    slips = np.linspace(0.02, s_max, 20001)
    return float(slips[np.argmax(model.mu_steady(slips, float(sim.v[j]), float(sim.theta[j])))])


def test_the_critics_inputs_are_each_cars_true_best_slip_and_its_gap_to_the_target():
    env = _wrapped()
    seeker = env.residual.seeker
    n_seen = 5 + len(INPUTS)
    assert env.observation_space.shape == (n_seen + len(PRIVILEGED_INPUTS),)
    seen = env.reset()
    rng = np.random.default_rng(0)
    spread = []
    for k in range(400):
        if k % 50 == 0:
            cars = [(g._batch.sim, j) for g in env.venv.groups for j in range(g.num_envs)]
            best = np.array([_best_slip(sim, j, seeker.s_max) for sim, j in cars])
            np.testing.assert_allclose(seen[:, n_seen], (best - 0.2) / 0.1, atol=2e-3)
            np.testing.assert_allclose(seen[:, n_seen + 1], (best - seeker.target) / 0.1,
                                       atol=2e-3)
            spread.append(np.ptp(best))
        seen, _, _, _ = env.step(rng.uniform(-1, 1, (env.num_envs, 1)).astype(np.float32))
    assert min(spread) > 0.1  # the roads' best slips differ: the inputs carry news


def test_the_actor_never_depends_on_the_privileged_inputs_and_the_critic_does():
    env = _wrapped(8)
    model = PPO(AsymmetricActorCriticPolicy, env, n_steps=16, batch_size=64, n_epochs=2,
                policy_kwargs={"net_arch": [16, 16], "privileged": len(PRIVILEGED_INPUTS)},
                seed=0, device="cpu")
    model.learn(256)  # the masked weights are trained too; the mask still holds
    obs = env.reset()
    other = obs.copy()
    other[:, -len(PRIVILEGED_INPUTS):] = np.random.default_rng(1).uniform(-5, 5, (8, 2))
    policy = model.policy
    with np.errstate(all="raise"):
        a0, a1 = (policy.predict(x, deterministic=True)[0] for x in (obs, other))
    np.testing.assert_array_equal(a0, a1)
    v0, v1 = (policy.predict_values(policy.obs_to_tensor(x)[0]).detach().numpy()
              for x in (obs, other))
    assert np.abs(v0 - v1).max() > 1e-4


def test_interface_round_trip_and_older_dicts_have_no_privileged_critic():
    interface = ResidualInterface(0.0, P_MAX, DT, LOCK, None, 3, gain=4.0, privileged=True)
    assert interface_from_dict(interface.to_dict()) == interface
    saved = interface.to_dict()
    saved.pop("privileged_critic")
    assert interface_from_dict(saved).privileged is False


@pytest.mark.parametrize("value", ["yes", 1, None])
def test_a_bad_privileged_critic_is_refused_naming_it(value):
    with pytest.raises(ValueError, match=r"privileged_critic must be true or false, got"):
        ResidualInterface(0.0, P_MAX, DT, LOCK, gain=4.0, privileged=value)


def test_the_yaml_key_needs_residual_actions_and_ppo(tmp_path):
    groups = [{"friction_model": "parameter_based"}]
    with pytest.raises(ValueError, match="privileged_critic needs residual_rate or "
                       "residual_gain"):
        rate_interface({"max_pressure_step": 0.05, "privileged_critic": True}, groups, 2, 0)
    config = tmp_path / "sac.yml"
    config.write_text("QuarterCarBraking-v0:\n  residual_gain: 4.0\n"
                      "  privileged_critic: true\n")
    with pytest.raises(ValueError, match="privileged_critic needs --algo ppo with policy "
                       "MlpPolicy"):
        train("sac", seed=0, timesteps=100, out=tmp_path / "run", config=config,
              models=("parameter_based",))
    assert not (tmp_path / "run").exists()


def test_the_inputs_are_read_through_wrappers_and_from_single_envs():
    """Under SB3's ``VecMonitor`` and from a ``DummyVecEnv`` of single envs (the training
    benchmark's), every car's inputs are its own best slip."""
    import gymnasium as gym
    from stable_baselines3.common.vec_env import DummyVecEnv, VecMonitor

    import envs

    configs = [{"friction_model": "burckhardt", "surface": "snow", "v0": 30.0},
               {"friction_model": "lugre_dynamic", "theta": 4.0, "v0": 20.0}]
    venv = VecMonitor(DummyVecEnv([lambda c=c: gym.make(envs.ENV_ID, **c) for c in configs]))
    interface = ResidualInterface(0.0, P_MAX, DT, LOCK, None, 1, gain=4.0, privileged=True)
    env = interface.wrap(venv)
    seen = env.reset()
    seeker = env.residual.seeker
    sims = [e.unwrapped.simulator for e in venv.venv.envs]
    best = np.array([_best_slip(sim, 0, seeker.s_max) for sim in sims])
    np.testing.assert_allclose(seen[:, 5 + len(INPUTS)], (best - 0.2) / 0.1, atol=2e-3)
    assert best[1] - best[0] > 0.2  # snow's peak against dynamic LuGre's lock limit
