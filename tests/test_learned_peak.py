"""The learned peak estimator (``peak_estimator="learned"``): the shipped network against
the true friction potential on stops it was not trained on (beside the rls fit on the
same stops), the compiled network against a numpy forward pass, its weights file's
errors, the same bits per car in a single and a vector env, and a short training run."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import envs  # noqa: F401  (registers the env)
from agents.controllers import make_controller
from envs.peak_estimator import FIT_DEFAULTS, WEIGHTS_DIR, LearnedPeakEstimator
from train.peak_training import forward, train_peak_estimator

ENV_ID = "QuarterCarBraking-v0"
SHIPPED = ("learned.npz", "learned_held_out.npz")
# Seeds far from the training's (python -m train peak-estimator --seed 0 draws its env
# seeds from default_rng(0); these stops are drawn from seeds of their own).
SEED = 2_000_003
# lambda* RMSE bounds after 0.5 s of the stop, on the 8 stops of
# test_learned_beats_its_bound (measured with the shipped learned.npz: 0.062 on
# Burckhardt's random surfaces, rls 0.048; 0.023 on lugre_pseudo_static, rls 0.040; the
# rls fit's figures are printed beside them). The fit's outputs are among the network's
# features, so a change of envs.peak_kernel's fit moves these figures: retrain, then
# measure again.
LAMBDA_RMSE_BOUND = {"burckhardt": 0.08, "lugre_pseudo_static": 0.04}


def run_stops(estimator, model, n=8, steps=400, **kwargs):
    """``(lambda_star_hat, lambda_star, mu_max_hat, mu_max)`` of ``n`` stops of ``model``
    under slip tracking at 0.15 on the vector env, every period after 0.5 s above 3 m/s."""
    env = gym.make_vec(ENV_ID, num_envs=n, vectorization_mode="vector_entry_point",
                       friction_model=model, v0=(20.0, 30.0), peak_estimator=estimator,
                       **kwargs)
    controller = make_controller("slip_tracking", env, target_slip=0.15)
    obs, _ = env.reset(seed=SEED)
    alive = np.ones(n, dtype=bool)
    rows = []
    for t in range(1, steps + 1):
        actions, _ = controller.predict(obs)
        obs, _, terminated, truncated, info = env.step(actions)
        alive &= info["v"] > 3.0
        if t * 0.005 > 0.5:
            rows.append(np.column_stack([info[k][alive] for k in (
                "lambda_star_hat", "lambda_star", "mu_max_hat", "mu_max")]))
        alive &= ~(terminated | truncated)
    env.close()
    return np.concatenate(rows).T


@pytest.mark.parametrize("model, kwargs", [
    ("burckhardt", {"surface": "random", "theta": 1.0}),
    ("lugre_pseudo_static", {"theta": (1.0, 4.0)}),
])
def test_learned_beats_its_bound_and_is_scored_beside_rls(model, kwargs):
    lam_hat, lam, mu_hat, mu = run_stops("learned", model, **kwargs)
    rls_hat, lam_rls, rls_mu_hat, _ = run_stops("rls", model, **kwargs)
    np.testing.assert_array_equal(lam, lam_rls)  # the same stops: the controller is blind
    # the same fit under both, so the learned outputs are within the correction's bounds
    gains = LearnedPeakEstimator().gains
    assert np.all(np.abs(lam_hat - rls_hat) <= gains["lambda_gain"] + 1e-12)
    assert np.all(np.abs(mu_hat / rls_mu_hat - 1.0) <= gains["mu_gain"] + 1e-12)
    learned = np.sqrt(np.mean((lam_hat - lam) ** 2))
    rls = np.sqrt(np.mean((rls_hat - lam) ** 2))
    print(f"{model}: lambda* RMSE learned {learned:.4f}, rls {rls:.4f}; mu_max rel. RMSE "
          f"learned {np.sqrt(np.mean(((mu_hat - mu) / mu) ** 2)):.4f}")
    assert learned < LAMBDA_RMSE_BOUND[model]


def test_compiled_network_is_the_numpy_forward_pass():
    env = gym.make_vec(ENV_ID, num_envs=4, vectorization_mode="vector_entry_point",
                       friction_model="burckhardt", surface="random", theta=1.0,
                       peak_estimator="learned", omega_noise=0.03, observer={"tau_mu": 0.05})
    env.reset(seed=5)
    batch = env.unwrapped._batch
    estimator = batch.peak
    net = dict(zip(LearnedPeakEstimator.NET_KEYS, estimator.net[:-1], strict=True))
    checked = 0
    for t in range(1, 200):
        env.step(np.full((4, 1), -0.6))
        if (t - 1) % 4 == 0 and t > 20:  # a renewal period, after the fit's first samples
            want = forward({**net, **estimator.gains}, batch.peak_features(),
                           estimator.settings)
            np.testing.assert_allclose(batch.peak_values[:, :2], want, rtol=1e-12, atol=1e-12)
            checked += 1
    assert checked > 10


@pytest.mark.parametrize("name", SHIPPED)
def test_shipped_weights_load(name):
    estimator = LearnedPeakEstimator(WEIGHTS_DIR / name)
    assert estimator.net[0].shape == (20,)
    assert estimator.net[2].shape == (64, 20) and estimator.net[6].shape == (2, 64)
    assert all(a.dtype == np.float64 for a in estimator.net)


def _write(path, **arrays):
    with open(path, "wb") as f:
        np.savez(f, **arrays)
    return path


def _net(width=20):
    rng = np.random.default_rng(0)
    return {"x_mean": np.zeros(width), "x_scale": np.ones(width),
            "w1": rng.normal(size=(8, width)), "b1": np.zeros(8),
            "w2": rng.normal(size=(8, 8)), "b2": np.zeros(8),
            "w3": rng.normal(size=(2, 8)), "b3": np.zeros(2), "lambda_gain": 0.1,
            "mu_gain": 0.2}


def test_weights_file_errors_are_one_line(tmp_path):
    cases = [
        (tmp_path / "absent.npz", "no weights file"),
        (_write(tmp_path / "keys.npz", **{k: v for k, v in _net().items() if k != "w3"}),
         "lacks.*w3"),
        (_write(tmp_path / "shape.npz", **_net(19)), "not a network from 20 features"),
        (_write(tmp_path / "gains.npz", **{k: v for k, v in _net().items() if k != "mu_gain"}),
         "lacks.*mu_gain"),
        (_write(tmp_path / "mu_gain.npz", **{**_net(), "mu_gain": 1.5}),
         "mu_gain 1.5.*0 <= mu_gain < 1"),
    ]
    for path, message in cases:
        with pytest.raises(ValueError, match=message) as err:
            LearnedPeakEstimator(path)
        assert "\n" not in str(err.value)
    LearnedPeakEstimator(_write(tmp_path / "good.npz", **_net()))  # the right shapes load


def test_learned_gives_the_same_bits_in_a_single_and_a_vector_env():
    kwargs = {"friction_model": "magic_formula", "surface": "random", "theta": 1.0,
              "v0": (20.0, 30.0), "omega_noise": 0.03, "observer": {"tau_mu": 0.05},
              "peak_estimator": "learned"}
    n, seed, steps = 3, 21, 80
    vec = gym.make_vec(ENV_ID, num_envs=n, vectorization_mode="vector_entry_point", **kwargs)
    vec.reset(seed=seed)
    actions = np.full((n, 1), -0.7)
    trace = [vec.step(actions)[0].copy() for _ in range(steps)]
    vec.close()
    assert trace[-1].shape == (n, 8)
    for i in range(n):
        env = gym.make(ENV_ID, **kwargs)
        env.reset(seed=seed + i)
        for t in range(steps):
            obs, *_ = env.step(actions[i])
            assert np.array_equal(obs, trace[t][i]), (i, t)
        env.close()


def test_a_short_training_run_writes_a_loadable_reproducible_file(tmp_path):
    paths = []
    for run in ("a", "b"):
        paths.append(train_peak_estimator(tmp_path / run, stops=3, seed=3, steps=20, cars=3,
                                          progress=lambda line: None))
        assert (tmp_path / run / "data.npz").is_file()
        assert (tmp_path / run / "metrics.json").is_file()
    with np.load(paths[0]) as a, np.load(paths[1]) as b:
        assert sorted(a.files) == sorted(b.files)
        assert all(np.array_equal(a[k], b[k]) for k in a.files)
        assert float(a["fit_memory"]) == FIT_DEFAULTS["memory"]  # RLSPeakEstimator's
    estimator = LearnedPeakEstimator(paths[0])
    env = gym.make(ENV_ID, friction_model="burckhardt", surface="random", theta=1.0,
                   peak_estimator=estimator)
    env.reset(seed=0)
    for _ in range(20):
        obs, *_ = env.step(np.array([-0.6]))
    assert obs.shape == (8,) and np.all(np.isfinite(obs))
