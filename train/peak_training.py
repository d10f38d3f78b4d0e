"""Training the learned peak estimator (``python -m train peak-estimator``): the network of
:class:`envs.peak_estimator.LearnedPeakEstimator`, from the recursive fit's features to
the true friction potential ``(lambda*, mu_max)`` (docs/model.md section 11).

**Data** (:func:`collect`). Batches of ``cars`` stops on the native vector env with
``peak_estimator="rls"``, one road setting per batch in turn (:func:`training_roads`),
``v0 ~ U(10, 45)`` m/s, wheel-speed noise 0 or 3 % (``omega_noise=0.03`` with
``observer={"tau_mu": 0.05}``) and one controller per batch, drawn with the shares
``CONTROLLER_SHARES``: ``peak_estimate_tracking`` (on the rls fit's outputs, the
controller that uses the estimate) 40 %, ``slip_tracking`` at a target
``U(0.05, 0.35)``, ``peak_seeking`` and ``peak_tracking_oracle`` 20 % each. Every ``every``-th
period from the brake onset (the periods at which the kernel renews its outputs, the
first included) and while the true speed exceeds 3 m/s, each car gives one sample: its
features (``BrakingBatch.peak_features``) and its truth (``BrakingBatch.friction_potential``).

**Network** (:func:`fit_network`). ``F -> 64 -> 64 -> 2`` with ``tanh`` hidden layers on
the standardised features ``(x - x_mean)/x_scale`` (``x_scale``: the standard deviation,
floored at 1e-3): a bounded correction ``y`` of the fit's outputs (:func:`forward`)::

    lambda_hat = clip(lambda_rls + LAMBDA_GAIN*tanh(y0), slip_min, top)
    mu_hat     = mu_rls*(1 + MU_GAIN*tanh(y1))
    top        = min(lock_slip, max(s_max + reach, lambda_rls))

The output layer starts at zero (the fit itself), and Adam (decoupled weight decay
``weight_decay``, a cosine learning-rate schedule) trains it on::

    loss = mean((lambda_hat - lambda*)^2) + mean(((mu_hat - mu_max)/(mu_max + 0.05))^2)

over the training stops; the validation stops (a share ``val_share`` of the stops, split
by stop) choose the best of the checkpoints taken every ``eval_every`` steps.

The weights file (:func:`save_weights`, float64) holds the network's keys
(``LearnedPeakEstimator.NET_KEYS``), the gains ``lambda_gain`` and ``mu_gain`` and the
fit's settings as ``fit_<name>``.
``seed`` fixes the data and the training (torch on one thread).
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np

from envs import __version__
from envs.peak_estimator import FIT_DEFAULTS, GRID_SIZE, LearnedPeakEstimator, RLSPeakEstimator
from envs.peak_kernel import feature_width
from envs.road import RandomSurface

ENV_ID = "QuarterCarBraking-v0"
CONTROLLER_NAMES = ("peak_estimate_tracking", "slip_tracking", "peak_seeking",
                    "peak_tracking_oracle")
CONTROLLER_SHARES = (0.4, 0.2, 0.2, 0.2)  # the probability of each, per batch
TARGET_SLIPS = (0.05, 0.35)  # [-] slip_tracking's target, uniform per batch
NOISES = (0.0, 0.03)  # omega_noise of a batch, each with probability 1/2
NOISY_OBSERVER = {"tau_mu": 0.05}  # [s] the observer's mu_hat filter under noise
V0 = (10.0, 45.0)  # [m/s]
MIN_SPEED = 3.0  # [m/s] samples only above this true speed (the fit's speed floor)
SEED_MODELS = ("lugre_pseudo_static", "parameter_based", "lugre_dynamic")
SEED_THETA = (1.0, 4.0)
HELD_OUT_PRESETS = ("dry_cobblestone", "snow")  # and every magic_formula preset
MU_FLOOR = 0.05  # the floor of the relative mu_max error in the loss
HIDDEN = 64
LAMBDA_GAIN = 0.05  # [-] the largest correction of the fit's lambda*
MU_GAIN = 0.2  # [-] the largest relative correction of the fit's mu_max


def training_roads(held_out: bool = False) -> list[tuple[str, dict]]:
    """The road settings a model is trained on, ``(friction_model, env kwargs)``: the two
    surface models on random surfaces and the seed models on ``theta ~ U(1, 4)``;
    ``held_out``: Burckhardt's random surfaces without ``HELD_OUT_PRESETS`` and no Magic
    Formula."""
    from envs.friction.burckhardt import BURCKHARDT_PRESETS

    if held_out:
        kept = tuple(p for p in BURCKHARDT_PRESETS if p not in HELD_OUT_PRESETS)
        surfaces = [("burckhardt", {"surface": RandomSurface(presets=kept), "theta": 1.0})]
    else:
        surfaces = [("burckhardt", {"surface": "random", "theta": 1.0}),
                    ("magic_formula", {"surface": "random", "theta": 1.0})]
    return surfaces + [(m, {"theta": SEED_THETA}) for m in SEED_MODELS]


def held_out_roads() -> list[tuple[str, dict]]:
    """What the held-out model never saw: Burckhardt's ``HELD_OUT_PRESETS`` and the Magic
    Formula's presets, each drawn per stop."""
    return [("burckhardt", {"surface": HELD_OUT_PRESETS, "theta": 1.0}),
            ("magic_formula", {"surface": ("dry", "wet", "snow", "ice"), "theta": 1.0})]


def _batch_plans(roads, stops: int, cars: int, rng: np.random.Generator,
                 shares=CONTROLLER_SHARES) -> list[dict]:
    """One plan per batch: its road (in turn), noise, controller (``CONTROLLER_NAMES``
    drawn with ``shares``) and env seed."""
    plans = []
    for b in range(-(-stops // cars)):
        model, kwargs = roads[b % len(roads)]
        noise = float(NOISES[int(rng.integers(len(NOISES)))])
        controller = CONTROLLER_NAMES[int(rng.choice(len(CONTROLLER_NAMES), p=shares))]
        target = float(rng.uniform(*TARGET_SLIPS))
        plans.append({"road": b % len(roads), "model": model, "kwargs": kwargs,
                      "noise": noise, "controller": controller, "target_slip": target,
                      "seed": int(rng.integers(2**31 - 1)),
                      "cars": min(cars, stops - b * cars)})
    return plans


def _run_batch(plan: dict, every: int, estimator="rls") -> dict[str, np.ndarray]:
    """The samples of one batch's stops (module doc), the env's ``peak_estimator`` being
    ``estimator``."""
    import gymnasium as gym

    import envs  # noqa: F401  (registers the env)
    from agents.controllers import make_controller

    n = plan["cars"]
    env = gym.make_vec(
        ENV_ID, num_envs=n, vectorization_mode="vector_entry_point",
        friction_model=plan["model"], v0=V0, peak_estimator=estimator,
        omega_noise=plan["noise"], observer=NOISY_OBSERVER if plan["noise"] > 0 else {},
        **plan["kwargs"])
    params = {"target_slip": plan["target_slip"]} if plan["controller"] == "slip_tracking" \
        else {}
    controller = make_controller(plan["controller"], env, **params)
    batch = env.unwrapped._batch
    dt = batch.config["control_dt"]
    obs, _ = env.reset(seed=plan["seed"])
    alive = np.ones(n, dtype=bool)
    rows: dict[str, list] = {k: [] for k in ("features", "lambda_star", "mu_max", "car",
                                             "time", "v")}
    period = 0
    while alive.any():
        actions, _ = controller.predict(obs)
        obs, _, terminated, truncated, info = env.step(actions)
        period += 1
        alive &= info["v"] > MIN_SPEED
        if (period - 1) % every == 0 and alive.any():
            cars = np.flatnonzero(alive)
            lam, mu = batch.friction_potential()
            rows["features"].append(batch.peak_features()[cars])
            rows["lambda_star"].append(lam[cars])
            rows["mu_max"].append(mu[cars])
            rows["car"].append(cars)
            rows["time"].append(np.full(cars.size, period * dt))
            rows["v"].append(info["v"][cars])
        alive &= ~(terminated | truncated)
    env.close()
    return {k: np.concatenate(v) for k, v in rows.items()}


def collect(roads, stops: int, seed: int, cars: int = 8, every: int = 4,
            progress=print, estimator="rls",
            shares=CONTROLLER_SHARES) -> dict[str, np.ndarray]:
    """The samples of ``stops`` stops on ``roads`` (module doc): ``features[N, F]``,
    ``lambda_star``, ``mu_max`` (the truth), ``stop`` (its index), ``road`` (into
    ``roads``), ``noise``, ``time`` [s] since the onset, ``v`` [m/s]; the env's
    ``peak_estimator`` is ``estimator``, the controllers drawn with ``shares``."""
    for name, value, low in (("stops", stops, 1), ("cars", cars, 1), ("every", every, 1)):
        if isinstance(value, bool) or not isinstance(value, int) or value < low:
            raise ValueError(f"{name} must be an int >= {low}, got {value!r}")
    plans = _batch_plans(roads, stops, cars, np.random.default_rng(seed), shares)
    parts = []
    start = time.perf_counter()
    first_stop = 0
    for b, plan in enumerate(plans):
        part = _run_batch(plan, every, estimator)
        part["stop"] = first_stop + part.pop("car")
        part["road"] = np.full(part["stop"].size, plan["road"])
        part["noise"] = np.full(part["stop"].size, plan["noise"])
        first_stop += plan["cars"]
        parts.append(part)
        samples = sum(p["stop"].size for p in parts)
        progress(f"collect: batch {b + 1}/{len(plans)} ({plan['model']}, noise "
                 f"{plan['noise']:g}, {plan['controller']}): {first_stop} stops, {samples} "
                 f"samples, {time.perf_counter() - start:.0f} s")
    return {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}


def split_stops(stop: np.ndarray, val_share: float, seed: int) -> np.ndarray:
    """A mask of the validation samples: a share ``val_share`` of the stops, drawn with
    ``seed``, every sample of a stop on the same side."""
    ids = np.unique(stop)
    rng = np.random.default_rng(seed)
    n_val = max(1, int(round(val_share * ids.size))) if ids.size > 1 else 0
    val_ids = rng.choice(ids, size=n_val, replace=False)
    return np.isin(stop, val_ids)


def standardisation(features: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(x_mean, x_scale)``: each feature's mean and standard deviation, floored at 1e-3."""
    return features.mean(axis=0), np.maximum(features.std(axis=0), 1e-3)


def forward(net: dict, features: np.ndarray, settings: dict) -> np.ndarray:
    """The learned estimator's ``(lambda_star_hat, mu_max_hat)`` of each row (numpy,
    float64), as :func:`envs.peak_kernel.learned_update` computes them (module doc):
    ``net`` the network's keys and ``lambda_gain``, ``mu_gain``; ``settings`` the fit's
    (``slip_min``, ``lock_slip``, ``reach``)."""
    k = GRID_SIZE
    x = (features - net["x_mean"]) / net["x_scale"]
    h = np.tanh(x @ net["w1"].T + net["b1"])
    h = np.tanh(h @ net["w2"].T + net["b2"])
    y = h @ net["w3"].T + net["b3"]
    lam_rls, mu_rls, slip_max = features[:, k], features[:, k + 1], features[:, k + 7]
    top = np.minimum(settings["lock_slip"], np.maximum(slip_max + settings["reach"], lam_rls))
    lam = np.minimum(np.maximum(lam_rls + net["lambda_gain"] * np.tanh(y[:, 0]),
                                settings["slip_min"]), top)
    return np.column_stack([lam, mu_rls * (1.0 + net["mu_gain"] * np.tanh(y[:, 1]))])


def fit_network(data: dict, train: np.ndarray, val: np.ndarray, seed: int, steps: int = 4000,
                batch_size: int = 1024, lr: float = 3e-3, weight_decay: float = 1e-4,
                eval_every: int = 250,
                progress=print) -> tuple[dict, list[dict]]:
    """The network's weights (float64 arrays by ``NET_KEYS``) trained on the samples
    ``train`` (a mask), the best on ``val`` of the checkpoints, and the history."""
    import torch

    torch.set_num_threads(1)
    torch.manual_seed(seed)
    x_mean, x_scale = standardisation(data["features"][train])
    x = (data["features"] - x_mean) / x_scale
    k = GRID_SIZE
    fit = FIT_DEFAULTS
    lam_rls, mu_rls = data["features"][:, k], data["features"][:, k + 1]
    top = np.minimum(fit["lock_slip"], np.maximum(data["features"][:, k + 7] + fit["reach"],
                                                  lam_rls))
    # per sample: the truth, then what the correction acts on and its bound
    y = np.column_stack([data["lambda_star"], data["mu_max"], lam_rls, mu_rls, top])
    xt = torch.as_tensor(x[train], dtype=torch.float32)
    yt = torch.as_tensor(y[train], dtype=torch.float32)
    xv = torch.as_tensor(x[val], dtype=torch.float32)
    yv = torch.as_tensor(y[val], dtype=torch.float32)
    width = x.shape[1]
    net = torch.nn.Sequential(torch.nn.Linear(width, HIDDEN), torch.nn.Tanh(),
                              torch.nn.Linear(HIDDEN, HIDDEN), torch.nn.Tanh(),
                              torch.nn.Linear(HIDDEN, 2))
    with torch.no_grad():  # the fit itself to begin with
        net[4].weight.zero_()
        net[4].bias.zero_()
    optimiser = torch.optim.AdamW(net.parameters(), lr=lr, weight_decay=weight_decay)
    schedule = torch.optim.lr_scheduler.CosineAnnealingLR(optimiser, T_max=steps)
    generator = torch.Generator().manual_seed(seed)

    def loss_of(out, target):
        lam_hat = torch.minimum(torch.clamp(target[:, 2] + LAMBDA_GAIN * torch.tanh(out[:, 0]),
                                            min=fit["slip_min"]), target[:, 4])
        mu_hat = target[:, 3] * (1.0 + MU_GAIN * torch.tanh(out[:, 1]))
        lam = (lam_hat - target[:, 0]) ** 2
        mu = ((mu_hat - target[:, 1]) / (target[:, 1] + MU_FLOOR)) ** 2
        return lam.mean() + mu.mean(), lam.mean().sqrt(), mu.mean().sqrt()

    def weights():
        layers = (net[0], net[2], net[4])
        out = {"x_mean": x_mean, "x_scale": x_scale, "lambda_gain": LAMBDA_GAIN,
               "mu_gain": MU_GAIN}
        for j, layer in enumerate(layers, start=1):
            out[f"w{j}"] = layer.weight.detach().numpy().astype(np.float64)
            out[f"b{j}"] = layer.bias.detach().numpy().astype(np.float64)
        return out

    history: list[dict] = []
    with torch.no_grad():  # the fit itself, the checkpoint to beat
        best, best_loss = weights(), float(loss_of(net(xv), yv)[0]) if xv.shape[0] else np.inf
    start = time.perf_counter()
    for step in range(1, steps + 1):
        rows = torch.randint(0, xt.shape[0], (min(batch_size, xt.shape[0]),),
                             generator=generator)
        loss, _, _ = loss_of(net(xt[rows]), yt[rows])
        optimiser.zero_grad()
        loss.backward()
        optimiser.step()
        schedule.step()
        if step % eval_every == 0 or step == steps:
            with torch.no_grad():
                _, tl, tm = loss_of(net(xt), yt)
                vl_loss, vl, vm = loss_of(net(xv), yv) if xv.shape[0] else (loss, tl, tm)
            record = {"step": step, "train_lambda_rmse": float(tl),
                      "train_mu_rel_rmse": float(tm), "val_lambda_rmse": float(vl),
                      "val_mu_rel_rmse": float(vm)}
            history.append(record)
            if float(vl_loss) < best_loss:
                best_loss, best = float(vl_loss), weights()
            progress(f"train: step {step}/{steps}: lambda* RMSE {float(tl):.4f} (train) "
                     f"{float(vl):.4f} (val), mu_max rel. RMSE {float(tm):.4f} / "
                     f"{float(vm):.4f}, {time.perf_counter() - start:.0f} s")
    return best, history


def save_weights(path: Path, net: dict, settings: dict | None = None) -> Path:
    """The weights file of :class:`LearnedPeakEstimator` (float64): the network's keys, the
    gains and the fit's ``settings`` (default: ``RLSPeakEstimator().settings``) as
    ``fit_<name>``."""
    settings = RLSPeakEstimator().settings if settings is None else settings
    keys = LearnedPeakEstimator.NET_KEYS + LearnedPeakEstimator.GAIN_KEYS
    arrays = {k: np.asarray(net[k], dtype=np.float64) for k in keys}
    arrays.update({f"fit_{k}": np.float64(v) for k, v in settings.items()})
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("wb") as f:
        np.savez(f, **arrays)
    return path


def errors(data: dict, rows: np.ndarray, net: dict | None) -> dict:
    """RMSE of ``lambda*`` and of ``mu_max``'s relative error ``(mu_hat - mu)/mu`` on the
    samples ``rows`` for the learned network (``net``) and for the fit (``rls``, its
    outputs among the features): over every row, at 0.5 s after the onset (each stop's
    first sample at or after 0.5 s) and over the rest of the stop (after 0.5 s)."""
    k = GRID_SIZE
    lam, mu = data["lambda_star"], data["mu_max"]
    t, stop = data["time"], data["stop"]
    predictions = {"rls": data["features"][:, k:k + 2]}
    if net is not None:
        predictions["learned"] = forward(net, data["features"], FIT_DEFAULTS)
    late = rows & (t >= 0.5)
    first = np.zeros_like(rows)
    ids, at = np.unique(stop[late], return_index=True)
    first[np.flatnonzero(late)[at]] = True
    windows = {"all": rows, "at_0.5s": first, "after_0.5s": rows & (t > 0.5)}
    out = {}
    for name, pred in predictions.items():
        for window, mask in windows.items():
            if not mask.any():
                continue
            out[f"{name}/{window}"] = {
                "lambda_rmse": float(np.sqrt(np.mean((pred[mask, 0] - lam[mask]) ** 2))),
                "mu_rel_rmse": float(np.sqrt(np.mean(
                    ((pred[mask, 1] - mu[mask]) / mu[mask]) ** 2))),
                "samples": int(mask.sum()), "stops": int(np.unique(stop[mask]).size)}
    return out


def error_table(data: dict, rows: np.ndarray, net: dict | None) -> dict:
    """:func:`errors` over ``rows``, and apart for each noise level."""
    table = {"all": errors(data, rows, net)}
    for noise in NOISES:
        table[f"noise_{noise:g}"] = errors(data, rows & (data["noise"] == noise), net)
    return table


def _save_data(path: Path, data: dict) -> None:
    with path.open("wb") as f:
        np.savez(f, **data)


def train_peak_estimator(out, held_out: bool = False, stops: int = 1000, seed: int = 0,
                         steps: int = 4000, cars: int = 8, val_share: float = 0.2,
                         test_stops: int | None = None, progress=print) -> Path:
    """Collect the data (saved first to ``out/data.npz``), train the network, save
    ``out/learned.npz`` (or ``learned_held_out.npz``) and ``out/metrics.json``;
    ``held_out``: the held-out roads' data too (``test_stops``, default ``stops // 4``,
    ``out/held_out_data.npz``), on which the metrics score it. Returns the weights' path."""
    if not 0 <= val_share < 1:
        raise ValueError(f"val_share must be in [0, 1), got {val_share!r}")
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    start = time.perf_counter()
    roads = training_roads(held_out)
    run = {"held_out": held_out, "stops": stops, "seed": seed, "steps": steps, "cars": cars,
           "val_share": val_share, "roads": [[m, repr(kw)] for m, kw in roads],
           "version": __version__}
    (out / "run.json").write_text(json.dumps(run, indent=2) + "\n")
    data = collect(roads, stops, seed, cars=cars, progress=progress)
    _save_data(out / "data.npz", data)
    progress(f"saved {out / 'data.npz'} ({data['stop'].size} samples of {stops} stops)")
    test = None
    if held_out:
        n_test = test_stops if test_stops is not None else max(stops // 4, 1)
        test = collect(held_out_roads(), n_test, seed + 1, cars=cars, progress=progress)
        _save_data(out / "held_out_data.npz", test)
        progress(f"saved {out / 'held_out_data.npz'} ({test['stop'].size} samples)")
    val = split_stops(data["stop"], val_share, seed)
    net, history = fit_network(data, ~val, val, seed, steps=steps, progress=progress)
    path = save_weights(out / ("learned_held_out.npz" if held_out else "learned.npz"), net)
    metrics = {"samples": int(data["stop"].size), "train_samples": int((~val).sum()),
               "val_samples": int(val.sum()), "val_stops": int(np.unique(data["stop"][val]).size),
               "features": feature_width(GRID_SIZE), "history": history,
               "validation": error_table(data, val, net)}
    if test is not None:
        metrics["held_out"] = error_table(test, np.ones(test["stop"].size, dtype=bool), net)
        metrics["held_out_samples"] = int(test["stop"].size)
    metrics["wall_s"] = time.perf_counter() - start
    (out / "metrics.json").write_text(json.dumps(metrics, indent=2) + "\n")
    progress(f"saved {path} and {out / 'metrics.json'} ({metrics['wall_s']:.0f} s)")
    return path
