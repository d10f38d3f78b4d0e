"""Peak estimators (config key ``peak_estimator``): the road's friction potential, the
peak slip ``lambda*`` and the peak friction ``mu_max`` (docs/model.md section 11),
estimated online per car from what the observation holds (``slip_hat``, ``mu_hat``,
``v_hat``; the truth under ``observation="truth"``). With one, the observation gains the
slots ``PEAK_NAMES``: ``lambda_star_hat``, ``mu_max_hat`` and ``lambda_star_std``.

* ``"rls"`` (:class:`RLSPeakEstimator`): the recursive least-squares fit of
  :mod:`envs.peak_kernel`, a grid of Burckhardt curves averaged by their posterior.
* ``"learned"`` (:class:`LearnedPeakEstimator`): the same fit, corrected by a small
  network trained on randomised roads (``python -m train peak-estimator``; the weights
  ship in ``envs/peak_weights/``).
* a registered name or an instance of a subclass of :class:`PeakEstimator`
  (:func:`register_peak_estimator`; the plug-in example is in docs/design.md).

An estimator keeps a state of ``state_width`` floats per car: :meth:`PeakEstimator.reset`
clears a car's at the start of its stop and :meth:`PeakEstimator.update` runs one control
period of every car in one compiled call, after the period's physics.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from . import peak_kernel as pk
from .peak_kernel import N_PEAK, PEAK_NAMES

PEAK_LOW = np.zeros(N_PEAK, dtype=np.float32)  # the slots' bounds in the observation
PEAK_HIGH = np.array([1.0, 3.0, 1.0], dtype=np.float32)
WEIGHTS_DIR = Path(__file__).resolve().parent / "peak_weights"

# The fit's defaults (envs.peak_kernel.FIT_FIELDS): 12 values of c2 from 3 to 300 (peak
# slips from about 0.01 to 0.6), outputs renewed every 4 periods; memory, noise_floor,
# reach and change_threshold chosen by peak_estimate_tracking's distance on 30 stops that
# neither suite has (benchmarks/peak_tuning.py, docs/estimation.md).
FIT_DEFAULTS = {
    "memory": 0.5,  # [s] time constant of the forgetting
    "slip_floor": 0.005,  # [-] samples below this slip carry no shape
    "speed_floor": 3.0,  # [m/s] below this speed the slip is noise: the estimate holds
    "lock_slip": 0.5,  # [-] the bound of lambda* (the config's lock_slip)
    "slip_min": 0.02,  # [-] the smallest lambda* reported
    "ridge": 1e-6,  # Tikhonov term of each grid point's 3 x 3 solve
    "prior_c2": 25.0,  # centre of the log-normal prior over c2 (dry asphalt's 24)
    "prior_width": 1.0,  # its width in ln(c2)
    "noise_floor": 0.002,  # [-] the smallest residual standard deviation assumed
    "min_samples": 10.0,  # samples before the first fit (the prior until then)
    "prior_lambda": 0.15,  # [-] lambda* reported before the first fit
    "prior_std": 0.1,  # [-] its standard deviation
    "speed_scale": 40.0,  # [m/s] the learned correction's speed scale
    "time_scale": 3.0,  # [s] the learned correction's time since the onset, capped
    "output_every": 4.0,  # periods between renewals of the outputs
    "reach": 0.1,  # [-] lambda* at most this far beyond the largest slip met
    "speed_ref": 20.0,  # [m/s] the speed term's reference: u = (v - speed_ref)/speed_ref
    "change_threshold": 0.15,  # [-] a road change: prediction error over this share of mu
    "change_time": 0.025,  # [s] the prediction error's low-pass time constant
    "onset_skip": 0.05,  # [s] the brake onset's transient, left out
}
MAY_BE_ZERO = ("ridge", "slip_floor", "speed_floor", "reach", "onset_skip")
GRID_SIZE = 12
C2_RANGE = (3.0, 300.0)


class PeakEstimator:
    """Base of the peak estimators: the fit's settings and state. Subclasses set ``name``
    and implement :meth:`update` (one compiled call for the cars ``[lo, hi)``)."""

    name = "base"

    def __init__(self, **settings) -> None:
        unknown = sorted(set(settings) - set(FIT_DEFAULTS))
        if unknown:
            raise ValueError(f"{type(self).__name__}: unknown setting(s) {unknown}; valid: "
                             f"{sorted(FIT_DEFAULTS)}")
        values = {**FIT_DEFAULTS, **settings}
        for key, value in values.items():
            if not isinstance(value, (int, float)) or not np.isfinite(value) or value < 0 or (
                    value == 0 and key not in MAY_BE_ZERO):
                allowed = ">= 0" if key in MAY_BE_ZERO else "> 0"
                raise ValueError(f"{type(self).__name__}: setting {key!r} must be a finite "
                                 f"number {allowed}, got {value!r}")
        self.settings = values
        grid = np.exp(np.linspace(np.log(C2_RANGE[0]), np.log(C2_RANGE[1]), GRID_SIZE))
        self.fit = pk.fit_vector(values, grid)

    def __repr__(self) -> str:
        changed = {k: v for k, v in self.settings.items() if FIT_DEFAULTS[k] != v}
        return f"{type(self).__name__}({', '.join(f'{k}={v!r}' for k, v in changed.items())})"

    def __eq__(self, other) -> bool:
        return type(self) is type(other) and self.settings == other.settings

    def __hash__(self) -> int:
        return hash((type(self), tuple(sorted(self.settings.items()))))

    def for_lock_slip(self, lock_slip: float) -> PeakEstimator:
        """This estimator with ``lambda*`` bounded by the config's ``lock_slip``."""
        if lock_slip == self.settings["lock_slip"]:
            return self
        return type(self)(**{**self.settings, "lock_slip": float(lock_slip)})

    @property
    def state_width(self) -> int:
        """Floats of a car's state."""
        return pk.state_width(GRID_SIZE)

    def reset(self, state: np.ndarray, out: np.ndarray, i: int, mu: float) -> None:
        """Begin car ``i``'s stop: clear its state and set its outputs ``out[i]`` to the
        prior (``mu``: its friction now)."""
        pk.fit_reset(state, i)
        out[i] = (self.settings["prior_lambda"], max(mu, 0.0), self.settings["prior_std"])

    @property
    def grid(self) -> np.ndarray:
        """The fit's values of ``c2`` (``GRID_SIZE``, log-spaced over ``C2_RANGE``)."""
        return self.fit[pk.F_GRID : pk.F_GRID + GRID_SIZE].copy()

    def coefficients(self, state: np.ndarray, i: int) -> tuple[float, float, float]:
        """``(c1, c2, c3)`` of car ``i``'s best grid point: the curve
        ``c1*(1 - exp(-c2*s)) - c3*s`` the fit holds now."""
        return pk.best_fit(state, self.fit, i)[:3]

    def update(self, state, slip, mu, v, lag_gain, dt, out, lo, hi) -> None:
        """One control period of cars ``[lo, hi)`` (samples ``slip``, ``mu`` at speed
        ``v`` [m/s], slip lags ``lag_gain``, period ``dt`` [s]): their outputs into
        ``out``."""
        raise NotImplementedError


class RLSPeakEstimator(PeakEstimator):
    """The recursive least-squares fit of :mod:`envs.peak_kernel` (``"rls"``)."""

    name = "rls"

    def update(self, state, slip, mu, v, lag_gain, dt, out, lo, hi) -> None:
        pk.rls_update(state, self.fit, slip, mu, v, lag_gain, dt, out, lo, hi)


class LearnedPeakEstimator(PeakEstimator):
    """The fit of :class:`RLSPeakEstimator`, corrected by a network (``"learned"``):
    ``weights``, an ``.npz`` with ``x_mean, x_scale, w1, b1, w2, b2, w3, b3`` and the
    correction's bounds ``lambda_gain`` [-] and ``mu_gain`` [-] (default the shipped
    ``envs/peak_weights/learned.npz``)::

        lambda_star_hat = clip(lambda_rls + lambda_gain*tanh(y0), slip_min, top)
        mu_max_hat      = mu_rls*(1 + mu_gain*tanh(y1))

    ``y`` the network's outputs, ``top`` the fit's reach-capped bound
    (:func:`envs.peak_kernel.learned_update`)."""

    name = "learned"
    WEIGHTS = WEIGHTS_DIR / "learned.npz"
    NET_KEYS = ("x_mean", "x_scale", "w1", "b1", "w2", "b2", "w3", "b3")
    GAIN_KEYS = ("lambda_gain", "mu_gain")

    def __init__(self, weights=None, **settings) -> None:
        path = Path(weights) if weights is not None else self.WEIGHTS
        if not path.is_file():
            raise ValueError(f"LearnedPeakEstimator: no weights file at {str(path)!r} "
                             f"(train one with python -m train peak-estimator)")
        with np.load(path) as data:
            missing = [k for k in self.NET_KEYS + self.GAIN_KEYS if k not in data]
            if missing:
                raise ValueError(f"LearnedPeakEstimator: {str(path)!r} lacks {missing}")
            net = {k: np.ascontiguousarray(data[k], dtype=np.float64) for k in self.NET_KEYS}
            gains = np.array([float(data[k]) for k in self.GAIN_KEYS])
            stored = {k: float(data[f"fit_{k}"]) for k in FIT_DEFAULTS if f"fit_{k}" in data}
        super().__init__(**{**stored, **settings})
        width = pk.feature_width(GRID_SIZE)
        if net["x_mean"].shape != (width,) or net["w1"].shape[1] != width or (
                net["w3"].shape[0] != 2):
            raise ValueError(f"LearnedPeakEstimator: {str(path)!r} is not a network from "
                             f"{width} features to 2 outputs")
        if not (np.all(np.isfinite(gains)) and gains[0] >= 0 and 0 <= gains[1] < 1):
            raise ValueError(f"LearnedPeakEstimator: {str(path)!r} has lambda_gain "
                             f"{float(gains[0])!r}, mu_gain {float(gains[1])!r}; allowed: "
                             f"lambda_gain >= 0, 0 <= mu_gain < 1")
        self.path = path
        self.gains = dict(zip(self.GAIN_KEYS, gains.tolist(), strict=True))
        self.net = tuple(net[k] for k in self.NET_KEYS) + (gains,)

    def __eq__(self, other) -> bool:
        return super().__eq__(other) and self.path == other.path

    def __hash__(self) -> int:
        return hash((super().__hash__(), str(self.path)))

    def for_lock_slip(self, lock_slip: float) -> PeakEstimator:
        if lock_slip == self.settings["lock_slip"]:
            return self
        return type(self)(self.path, **{**self.settings, "lock_slip": float(lock_slip)})

    def update(self, state, slip, mu, v, lag_gain, dt, out, lo, hi) -> None:
        pk.learned_update(state, self.fit, slip, mu, v, lag_gain, dt, self.net, out, lo, hi)


PEAK_ESTIMATORS: dict[str, type[PeakEstimator]] = {
    "rls": RLSPeakEstimator,
    "learned": LearnedPeakEstimator,
}


def register_peak_estimator(cls: type[PeakEstimator]) -> type[PeakEstimator]:
    """Class decorator: make a :class:`PeakEstimator` subclass available by its ``name``."""
    if not (isinstance(cls, type) and issubclass(cls, PeakEstimator)):
        raise TypeError(f"register_peak_estimator needs a PeakEstimator subclass, got {cls!r}")
    PEAK_ESTIMATORS[cls.name] = cls
    return cls


def resolve_peak_estimator(value, lock_slip: float) -> PeakEstimator | None:
    """The config's ``peak_estimator``: None, a registered name or an instance; a
    ``ValueError`` names the value and what is allowed."""
    if value is None:
        return None
    if isinstance(value, PeakEstimator):
        return value.for_lock_slip(lock_slip)
    if isinstance(value, str) and value in PEAK_ESTIMATORS:
        return PEAK_ESTIMATORS[value]().for_lock_slip(lock_slip)
    raise ValueError(f"config key 'peak_estimator' must be None, one of "
                     f"{sorted(PEAK_ESTIMATORS)} or a PeakEstimator instance, got {value!r}")


__all__ = ["PEAK_ESTIMATORS", "PEAK_HIGH", "PEAK_LOW", "PEAK_NAMES", "LearnedPeakEstimator",
           "PeakEstimator", "RLSPeakEstimator", "register_peak_estimator",
           "resolve_peak_estimator"]
