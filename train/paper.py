"""Reproduce the seed paper's observer simulations (docs/model.md section 5; seed Figs 2-10).

    python -m train paper --out DIR [--overwrite] [--quick] [--seed 0] [--models m1 m2 ...]

Scenarios
    Each friction model (``lugre_dynamic``, ``lugre_pseudo_static``, ``parameter_based``, the
    seed's; ``--models`` takes any registered ones) on roads theta = 1, 2, 4, noise-free,
    plus one run with 3 % wheel-speed noise (the first model, ``lugre_dynamic``, theta =
    1). Every run starts from the paper's deliberate mismatch: plant free rolling at v =
    40 m/s (omega = v/r = 123.8 rad/s, z = 0), observer at omega_hat = omega + 31 rad/s
    (154.8) and v_hat = 50 m/s. ``--quick`` runs only the first model at theta = 1,
    noise-free and noisy, for 1 s (used by the tests).

Friction models
    As the seed prints them: ``lugre_dynamic`` with the seed's constant bristle damping
    ``sigma1`` (``vd = math.inf``, :data:`SEED_FORMS`), not the package's default
    ``sigma1*exp(-(vr/vd)^2)`` with ``vd = 0.25 m/s`` (docs/model.md 10). The two differ only
    where the wheel slides with ``z`` away from its steady state; on these constant
    roads the table moves by at most 4e-5 in ``mu_err_rms`` and 6e-5 in ``mu_err_max``.

Brake pressure (the paper does not give its signals)
    Ramp-and-hold: ``Pb(t) = P_hold * min(t / 0.5 s, 1)``, evaluated at the start of each
    5 ms control period, with ``P_hold = VehicleParams().lock_pressure(0.9 * mu_peak)``,
    ``mu_peak`` the model's steady-state peak at 20 m/s on the run's theta: the brake torque
    of 90 % of the mid-speed peak friction. At 40 m/s the wheel settles at a moderate slip;
    as the car slows the peak of the static models moves (docs/model.md 3.2, 3.3), the slip runs
    past the peak and, in most runs, the wheel locks. Each run lasts 5 s (1 s with
    ``--quick``) or until the car reaches the stopping speed (0.5 m/s).

Observer
    ``ObserverParams()`` defaults (alpha = 1, K = 9000 N, delta = 0.001 rad/s, tau_eq = 2 ms).
    The noisy run adds a first-order filter on mu_hat with ``tau_mu = 0.05 s``; its noise is
    zero-mean Gaussian with standard deviation 0.03*|omega|, drawn at every 0.5 ms physics
    sub-step from ``numpy.random.default_rng(seed)``.

Convergence metrics (one table row per scenario)
    The wheel may lock (omega = 0) and, under the parameter-based model, unlock again when
    the locked-wheel friction torque overtakes the brake as the car slows. While it is
    locked the friction is not observable from the wheel speed (the brake torque balances
    whatever the road gives); the observer then holds its last estimate. So the metrics
    only use instants where the wheel turns (omega > 0) above the stopping speed:

    * ``ey_settle_s``: time [s] after which ``|e_y| < 0.01 rad/s`` at every later control
      instant (5 ms resolution) where the wheel turns. In the noisy run ``e_y`` never gets
      that small (it is noise-sized); the criterion there is that the 5-sample running
      median of ``|e_y|`` stays below 3 noise standard deviations, ``3*0.03*|omega|``.
    * ``mu_err_rms`` and ``mu_err_max``: RMS and max of ``mu_hat - mu`` from
      ``0.05 s + 6*tau_mu`` on (0.05 s noise-free; 0.35 s noisy, as the mu_hat filter must
      first forget the reaching phase, where mu_hat starts near -K/Fn), wheel turning.
    * ``ev_rate_fit_1_s``: minus the slope [1/s] of a least-squares line through
      ``log|v - v_hat|`` against time over the same instants, up to the first lock (after
      it, v_hat has dead-reckoned on the held estimate), next to the theory
      ``sigma_v*g = 0.04905 1/s`` (the invariant zero of (A, D, C));
      ``ev_rate_full_run_1_s`` is the same fit over the whole run, reaching phase and locks
      included. ``t_lock_s`` is the first lock, ``locked_s`` the total locked time.

Output in DIR
    ``<scenario>.png`` (omega, v, e_y, e_v, Pb, mu against time), ``mu_<model>.png`` (mu and
    mu_hat for theta 1, 2, 4 stacked, like seed Figs 5, 7, 9), ``traces/<scenario>.npz``
    (every signal at the control rate), ``convergence.csv``, ``convergence.md`` and
    ``run.json`` (arguments, seed, package version). Each scenario's files are written as
    soon as it finishes, so an interrupted run keeps what it completed. A non-empty DIR
    is refused unless ``--overwrite``, which first removes these files (the figures
    those its ``run.json`` names) and ``traces/``; other files stay.
"""

from __future__ import annotations

import csv
import importlib.metadata
import json
import math
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure
from tqdm import tqdm

from envs.friction import FRICTION_MODELS, SEED_MODELS, FrictionModel, make_friction_model
from envs.params import VehicleParams
from envs.simulator import Simulator
from observer.params import ObserverParams

from .cli import prepare_out

MODELS = SEED_MODELS  # the default; any registered model may be given
# Parameters that make a model the seed's where the package's default departs from it.
SEED_FORMS = {"lugre_dynamic": {"vd": math.inf}}
THETAS = (1.0, 2.0, 4.0)
V0 = 40.0  # [m/s] initial speed, free rolling
OMEGA_HAT0_OFFSET = 31.0  # [rad/s] observer omega mismatch (paper: 124 vs 155)
V_HAT0_OFFSET = 10.0  # [m/s] observer speed mismatch (paper: 40 vs 50)
RAMP_TIME = 0.5  # [s] pressure ramp duration
HOLD_FRACTION = 0.9  # hold torque as a fraction of the peak friction torque at V_PEAK
V_PEAK = 20.0  # [m/s] speed at which the hold level's peak friction is taken
DURATION = 5.0  # [s] full run length (or until the stop)
QUICK_DURATION = 1.0  # [s] run length with --quick
NOISE = 0.03  # wheel-speed noise, fraction of |omega|
TAU_MU_NOISY = 0.05  # [s] mu_hat filter of the noisy run
EY_TOL = 0.01  # [rad/s] e_y settling threshold (noise-free)
NOISE_BAND = 3.0  # noisy run: e_y settles inside NOISE_BAND noise standard deviations
MEDIAN_SAMPLES = 5  # noisy run: running-median length [control periods]
SETTLE_START = 0.05  # [s] start of the settled window, after the reaching phase (~30 ms)
FILTER_SETTLE = 6.0  # the window starts FILTER_SETTLE mu_hat filter time constants later

CONVERGENCE_COLUMNS = (
    "scenario",
    "model",
    "theta",
    "noise",
    "tau_mu_s",
    "hold_psi",
    "t_end_s",
    "t_lock_s",
    "locked_s",
    "ey_settle_s",
    "ey_criterion",
    "window_start_s",
    "mu_err_rms",
    "mu_err_max",
    "ev_rate_fit_1_s",
    "ev_rate_theory_1_s",
    "ev_rate_full_run_1_s",
)
SIGNALS = (
    "t",
    "v",
    "omega",
    "omega_hat",
    "v_hat",
    "omega_measured",
    "e_y",
    "mu",
    "mu_hat",
    "nu",
    "nu_eq",
    "pressure",
    "slip",
    "z",
    "distance",
)


@dataclass(frozen=True)
class PaperScenario:
    """One of the seed paper's braking runs: friction model, road ``theta``, noise
    fraction, mu_hat filter ``tau_mu`` [s] and length ``duration`` [s]."""

    model: str
    theta: float
    noise: float = 0.0
    tau_mu: float = 0.0
    duration: float = DURATION

    @property
    def name(self) -> str:
        """File stem, e.g. ``lugre_dynamic_theta1`` or ``lugre_dynamic_theta1_noise3pct``."""
        stem = f"{self.model}_theta{self.theta:g}"
        return stem if self.noise == 0 else f"{stem}_noise{100 * self.noise:g}pct"


def scenarios(quick: bool = False, models=MODELS) -> list[PaperScenario]:
    """The paper's runs (nine noise-free, one noisy, for the seed's three ``models``), or
    the reduced ``--quick`` set; the noisy run and the quick set use the first model.
    ``models``: registered friction model names (a ``ValueError`` lists them)."""
    models = tuple(models)
    unknown = [m for m in models if m not in FRICTION_MODELS]
    if unknown or not models:
        raise ValueError(
            f"unknown friction model(s) {unknown or list(models)}; valid: {sorted(FRICTION_MODELS)}"
        )
    noisy = {"noise": NOISE, "tau_mu": TAU_MU_NOISY}
    if quick:
        return [
            PaperScenario(models[0], 1.0, duration=QUICK_DURATION),
            PaperScenario(models[0], 1.0, duration=QUICK_DURATION, **noisy),
        ]
    runs = [PaperScenario(m, th) for m in models for th in THETAS]
    return runs + [PaperScenario(models[0], 1.0, **noisy)]


def seed_model(model: str) -> FrictionModel:
    """The friction model ``model`` in the seed's form (:data:`SEED_FORMS`)."""
    return make_friction_model(model, **SEED_FORMS.get(model, {}))


def hold_pressure(model: str, theta: float, vehicle: VehicleParams) -> float:
    """Hold level [psi]: the brake torque of HOLD_FRACTION times the model's steady-state
    peak friction at V_PEAK on road ``theta``."""
    _, mu_peak = seed_model(model).peak(V_PEAK, theta)
    return vehicle.lock_pressure(HOLD_FRACTION * mu_peak)


def pressure_at(t: float, hold: float) -> float:
    """Ramp-and-hold pressure [psi] at time ``t`` [s]: linear to ``hold`` over RAMP_TIME."""
    return hold * min(t / RAMP_TIME, 1.0)


def _sample(sim: Simulator) -> list[float]:
    """The current state of car 0, in SIGNALS order (``t`` is ``sim.time``)."""
    return [float(getattr(sim, "time" if name == "t" else name)[0]) for name in SIGNALS]


def simulate(sc: PaperScenario, seed: int = 0) -> dict[str, np.ndarray]:
    """Run ``sc`` from the paper's initial mismatch; returns each signal of SIGNALS as an
    array over the control instants, t = 0 included (SI units, pressure in psi)."""
    vehicle = VehicleParams()
    sim = Simulator(
        seed_model(sc.model),
        vehicle=vehicle,
        observer=ObserverParams(tau_mu=sc.tau_mu),
        omega_noise=sc.noise,
        rng=np.random.default_rng(seed),
    )
    sim.reset(
        v0=V0, theta=sc.theta, v_hat0_offset=V_HAT0_OFFSET, omega_hat0_offset=OMEGA_HAT0_OFFSET
    )
    hold = hold_pressure(sc.model, sc.theta, vehicle)
    rows = [_sample(sim)]
    for k in range(round(sc.duration / sim.control_dt)):
        sim.step(pressure_at(k * sim.control_dt, hold))
        rows.append(_sample(sim))
        if sim.stopped[0]:
            break
    data = np.array(rows)
    trace = {name: data[:, i] for i, name in enumerate(SIGNALS)}
    trace["e_v"] = trace["v"] - trace["v_hat"]
    trace["hold"] = np.array(hold)
    trace["v_stop"] = np.array(sim.v_stop)
    return trace


# -- metrics -------------------------------------------------------------------------------
def lock_time(tr: dict) -> float:
    """First time [s] the wheel is locked (omega <= 0); NaN if it never locks."""
    locked = np.nonzero(tr["omega"] <= 0.0)[0]
    return float(tr["t"][locked[0]]) if locked.size else float("nan")


def turning(tr: dict) -> np.ndarray:
    """Mask of the instants where the wheel turns (omega > 0) above the stopping speed."""
    return (tr["omega"] > 0.0) & (tr["v"] > tr["v_stop"])


def before_lock(tr: dict) -> np.ndarray:
    """Mask of the instants before the wheel first locks (all of them if it never does)."""
    t_lock = lock_time(tr)
    return tr["t"] < t_lock if np.isfinite(t_lock) else np.ones(tr["t"].size, bool)


def locked_intervals(tr: dict) -> list[tuple[float, float]]:
    """``(start, end)`` [s] of each run of locked samples (omega <= 0)."""
    locked = np.concatenate([[False], tr["omega"] <= 0.0, [False]])
    edges = np.nonzero(np.diff(locked.astype(int)))[0]
    t = tr["t"]
    return [(float(t[a]), float(t[b - 1])) for a, b in zip(edges[::2], edges[1::2], strict=True)]


def settle_time(t: np.ndarray, inside: np.ndarray) -> float:
    """First time [s] after which ``inside`` holds at every later instant; NaN if never."""
    outside = np.nonzero(~inside)[0]
    if outside.size == 0:
        return float(t[0])
    return float(t[outside[-1] + 1]) if outside[-1] + 1 < t.size else float("nan")


def running_median(x: np.ndarray, n: int) -> np.ndarray:
    """Trailing median over ``n`` samples (fewer at the start)."""
    return np.array([np.median(x[max(0, i - n + 1) : i + 1]) for i in range(x.size)])


def ey_settle(tr: dict, noise: float) -> tuple[float, str]:
    """Settling time [s] of the output error while the wheel turns, and its criterion."""
    keep = turning(tr)
    t, e = tr["t"][keep], np.abs(tr["e_y"][keep])
    if noise == 0:
        return settle_time(t, e < EY_TOL), f"|e_y| < {EY_TOL:g} rad/s"
    band = NOISE_BAND * noise * np.abs(tr["omega"][keep])
    crit = f"median{MEDIAN_SAMPLES} |e_y| < {NOISE_BAND:g}*{noise:g}*|omega|"
    return settle_time(t, running_median(e, MEDIAN_SAMPLES) < band), crit


def settled(tr: dict, tau_mu: float) -> tuple[np.ndarray, float]:
    """Mask of the settled instants while the wheel turns, and the window's start [s]
    (SETTLE_START + FILTER_SETTLE*tau_mu)."""
    start = SETTLE_START + FILTER_SETTLE * tau_mu
    return turning(tr) & (tr["t"] >= start), start


def decay_rate(t: np.ndarray, e: np.ndarray) -> float:
    """Minus the least-squares slope [1/s] of ``log|e|`` against ``t``; NaN if < 2 points."""
    ok = np.abs(e) > 0
    if np.count_nonzero(ok) < 2:
        return float("nan")
    return float(-np.polyfit(t[ok], np.log(np.abs(e[ok])), 1)[0])


def convergence_row(sc: PaperScenario, tr: dict) -> dict:
    """The scenario's row of the convergence table (CONVERGENCE_COLUMNS)."""
    window, start = settled(tr, sc.tau_mu)
    err = (tr["mu_hat"] - tr["mu"])[window]
    fit = window & before_lock(tr)
    t_settle, criterion = ey_settle(tr, sc.noise)
    return {
        "scenario": sc.name,
        "model": sc.model,
        "theta": sc.theta,
        "noise": sc.noise,
        "tau_mu_s": sc.tau_mu,
        "hold_psi": float(tr["hold"]),
        "t_end_s": float(tr["t"][-1]),
        "t_lock_s": lock_time(tr),
        "locked_s": sum(b - a for a, b in locked_intervals(tr)),
        "ey_settle_s": t_settle,
        "ey_criterion": criterion,
        "window_start_s": start,
        "mu_err_rms": float(np.sqrt(np.mean(err**2))) if err.size else float("nan"),
        "mu_err_max": float(np.max(np.abs(err))) if err.size else float("nan"),
        "ev_rate_fit_1_s": decay_rate(tr["t"][fit], tr["e_v"][fit]),
        "ev_rate_theory_1_s": theory_rate(),
        "ev_rate_full_run_1_s": decay_rate(tr["t"], tr["e_v"]),
    }


# -- figures -------------------------------------------------------------------------------
def _shade_lock(ax, tr: dict, label: bool = False) -> None:
    """Grey bands over the locked-wheel intervals (mu not observable there)."""
    for i, (t0, t1) in enumerate(locked_intervals(tr)):
        name = "wheel locked" if label and i == 0 else None
        ax.axvspan(t0, t1, color="0.85", zorder=0, label=name)


def _title(sc: PaperScenario) -> str:
    noise = f", {100 * sc.noise:g} % noise, tau_mu = {sc.tau_mu:g} s" if sc.noise else ""
    return f"{sc.model}, theta = {sc.theta:g}{noise}"


def theory_rate() -> float:
    """Theoretical decay rate of the speed error, ``sigma_v*g`` [1/s] (docs/model.md 4)."""
    vehicle = VehicleParams()
    return vehicle.sigma_v * vehicle.g


def _plot_states(axes, tr: dict, noise: float) -> None:
    """Plant (dotted) and estimated (solid) omega [rad/s] and v [m/s]."""
    t = tr["t"]
    if noise:
        axes[0].plot(t, tr["omega_measured"], color="0.6", lw=0.6, label="measured omega")
    for ax, (plant, est, ylabel) in zip(
        axes,
        [("omega", "omega_hat", "wheel speed [rad/s]"), ("v", "v_hat", "vehicle speed [m/s]")],
        strict=True,
    ):
        ax.plot(t, tr[plant], ":", color="k", lw=2, label=f"plant {plant}")
        ax.plot(t, tr[est], "-", color="C0", label=f"estimate {est}")
        ax.set_ylabel(ylabel)


def _plot_output_error(ax, tr: dict, noise: float) -> None:
    """|e_y| [rad/s] on a log scale with the settling threshold of :func:`ey_settle`."""
    t = tr["t"]
    ax.semilogy(t, np.maximum(np.abs(tr["e_y"]), 1e-9), color="C3", lw=0.8, label="|e_y|")
    if noise:
        band = NOISE_BAND * noise * np.abs(tr["omega"])
        ax.semilogy(t, band, "--", color="C2", label=f"{NOISE_BAND:g} noise std")
    else:
        ax.axhline(EY_TOL, ls="--", color="C2", label=f"{EY_TOL:g} rad/s")
    ax.set_ylabel("|e_y| = |omega_meas - omega_hat| [rad/s]")


def _plot_speed_error(ax, tr: dict, tau_mu: float) -> None:
    """e_v = v - v_hat [m/s] with the theoretical exp(-sigma_v*g*t) decay from the start of
    the settled window."""
    t = tr["t"]
    ax.plot(t, tr["e_v"], color="C3", label="e_v = v - v_hat")
    window = settled(tr, tau_mu)[0]
    if np.any(window):
        i = int(np.argmax(window))
        theory = tr["e_v"][i] * np.exp(-theory_rate() * (t - t[i]))
        ax.plot(t, theory, "--", color="k", lw=1, label="exp(-sigma_v g t) decay")
    ax.set_ylabel("speed error e_v [m/s]")


def _plot_friction(ax, tr: dict) -> None:
    """Plant mu (dotted) and estimate mu_hat (solid) [-]."""
    ax.plot(tr["t"], tr["mu"], ":", color="k", lw=2, label="plant mu")
    ax.plot(tr["t"], tr["mu_hat"], "-", color="C0", lw=1, label="estimate mu_hat")
    ax.set_ylim(-0.1, 1.3 * max(np.max(tr["mu"]), 0.1))


def plot_scenario(sc: PaperScenario, tr: dict, path: Path) -> None:
    """Six panels like seed Figs 2-4, 6, 8, 10: omega, v, |e_y|, e_v, Pb and mu against t;
    the locked-wheel interval shaded."""
    fig = Figure(figsize=(11, 10), layout="constrained")
    axes = fig.subplots(3, 2, sharex=True).ravel()
    _plot_states(axes[:2], tr, sc.noise)
    _plot_output_error(axes[2], tr, sc.noise)
    _plot_speed_error(axes[3], tr, sc.tau_mu)
    axes[4].plot(tr["t"], tr["pressure"], color="C1", label="Pb applied")
    axes[4].set_ylabel("brake pressure Pb [psi]")
    _plot_friction(axes[5], tr)
    axes[5].set_ylabel("friction coefficient [-]")
    for i, ax in enumerate(axes):
        _shade_lock(ax, tr, label=i == 0)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8, loc="best")
    for ax in axes[4:]:
        ax.set_xlabel("time [s]")
    fig.suptitle(_title(sc))
    fig.savefig(path, dpi=110)


def plot_mu_stack(model: str, runs: list[tuple[PaperScenario, dict]], path: Path) -> None:
    """mu and mu_hat against time for each theta, stacked (seed Figs 5, 7, 9)."""
    fig = Figure(figsize=(9, 2.6 * len(runs) + 0.6), layout="constrained")
    axes = np.atleast_1d(fig.subplots(len(runs), 1, sharex=True))
    for i, (ax, (sc, tr)) in enumerate(zip(axes, runs, strict=True)):
        _plot_friction(ax, tr)
        _shade_lock(ax, tr, label=i == 0)
        ax.set_ylabel(f"mu [-], theta = {sc.theta:g}")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8, loc="lower right")
    axes[-1].set_xlabel("time [s]")
    fig.suptitle(f"{model}: plant mu against estimate mu_hat")
    fig.savefig(path, dpi=110)


# -- table ---------------------------------------------------------------------------------
def _fmt(value) -> str:
    """A markdown cell: floats to 4 significant digits, NaN as a dash, pipes escaped."""
    if isinstance(value, float):
        return "-" if not np.isfinite(value) else f"{value:.4g}"
    return str(value).replace("|", "\\|")


def _csv_cell(value):
    """A CSV cell: floats to 7 significant digits (NaN stays ``nan``)."""
    return f"{value:.7g}" if isinstance(value, float) else value


def convergence_markdown(rows: list[dict]) -> str:
    """The convergence table in markdown (one row per scenario)."""
    head = [c for c in CONVERGENCE_COLUMNS if c != "scenario"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    lines += ["| " + " | ".join(_fmt(r[c]) for c in head) + " |" for r in rows]
    return "\n".join(lines) + "\n"


def write_convergence(rows: list[dict], out: Path) -> None:
    """(Re)write ``convergence.csv`` and ``convergence.md`` with the rows so far."""
    with open(out / "convergence.csv", "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=CONVERGENCE_COLUMNS)
        writer.writeheader()
        writer.writerows({k: _csv_cell(v) for k, v in row.items()} for row in rows)
    notes = (
        "\n`ey_settle_s`: e_y stays inside `ey_criterion` from then on while the wheel turns. "
        "`mu_err_*`: from `window_start_s` on, wheel turning (omega > 0), car above the "
        "stopping speed. `ev_rate_fit_1_s`: the same instants up to the first lock "
        "(`t_lock_s`); `ev_rate_full_run_1_s`: fit over the whole run. `locked_s`: total "
        "time with the wheel locked (friction not observable).\n"
    )
    (out / "convergence.md").write_text(convergence_markdown(rows) + notes)


def save_trace(sc: PaperScenario, tr: dict, out: Path) -> None:
    """``traces/<scenario>.npz``: every signal plus the scenario's settings."""
    (out / "traces").mkdir(exist_ok=True)
    meta = {k: np.array(v) for k, v in asdict(sc).items()}
    np.savez_compressed(out / "traces" / f"{sc.name}.npz", **tr, **meta)


def write_run_info(out: Path, quick: bool, seed: int, runs: list[PaperScenario],
                   models=MODELS) -> None:
    """``run.json``: what reproduces the run (arguments, scenarios, seed, version)."""
    command = f"python -m train paper --out {out} --seed {seed}" + (" --quick" if quick else "")
    if tuple(models) != MODELS:
        command += " --models " + " ".join(models)
    info = {
        "command": command,
        "args": {"out": str(out), "quick": quick, "seed": seed, "models": list(models)},
        "package_version": importlib.metadata.version("abs-smo-gym"),
        "scenarios": [asdict(sc) | {"name": sc.name} for sc in runs],
        # the seed's forms; an infinite value is written as the string "inf"
        "friction_parameters": {
            m: {k: v if math.isfinite(v) else str(v) for k, v in p.items()}
            for m, p in SEED_FORMS.items()
        },
    }
    (out / "run.json").write_text(json.dumps(info, indent=2))


def reproduce(out: Path, quick: bool = False, seed: int = 0, models=MODELS,
              overwrite: bool = False) -> list[dict]:
    """Run every scenario (``quick``: one model, theta = 1, 1 s; ``seed``: the noisy
    run's generator; ``models``: registered friction model names, :func:`scenarios`),
    writing its figure, trace and table row into ``out`` as it finishes; print the
    convergence table and return its rows. A non-empty ``out`` is refused unless
    ``overwrite``, which first removes an earlier run's files there
    (:func:`train.cli.prepare_out`)."""
    out = prepare_out(out, "paper", overwrite=overwrite)
    runs = scenarios(quick, models)
    out.mkdir(parents=True, exist_ok=True)
    write_run_info(out, quick, seed, runs, models)
    rows: list[dict] = []
    done: dict[str, list] = {}
    t0 = time.perf_counter()
    for sc in tqdm(runs, desc="scenarios", unit="run"):
        tr = simulate(sc, seed=seed)
        save_trace(sc, tr, out)
        plot_scenario(sc, tr, out / f"{sc.name}.png")
        rows.append(convergence_row(sc, tr))
        write_convergence(rows, out)
        if sc.noise == 0:
            done.setdefault(sc.model, []).append((sc, tr))
            plot_mu_stack(sc.model, done[sc.model], out / f"mu_{sc.model}.png")
    print(convergence_markdown(rows))
    print(f"{len(runs)} scenarios in {time.perf_counter() - t0:.1f} s; files in {out}")
    return rows
