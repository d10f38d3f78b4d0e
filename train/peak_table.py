"""The estimation table of a peak estimator (config key ``peak_estimator``): how well its
``lambda_star_hat`` and ``mu_max_hat`` follow the road's friction potential (docs/model.md
section 11) in closed loop, under a driving controller.

    from train.peak_table import estimation_table
    estimation_table("rls", "out/estimation")  # writes estimation.md and estimation.csv

Per control period ``k`` of a stop (``t_k`` [s] since the onset, the car's true speed
``v_k`` [m/s] and road), three errors:

* slip error ``e_lambda = lambda_star_hat - lambda*`` [-] (``lambda*`` the env's truth,
  ``info["lambda_star"]``);
* friction shortfall ``f = (mu_max - mu_ss(lambda_star_hat; v, road)) / mu_max`` [-], the
  fraction of the peak lost by braking at the estimated slip (``mu_max`` here is the exact
  constrained peak at ``v_k``, ``FrictionModel.peaks``, so that ``f >= 0``);
* peak error ``e_mu = (mu_max_hat - mu_max) / mu_max`` [-].

Each is scored over the stops of a group (friction model, road, noise level, controller)
at ``TIMES`` after the onset (one sample per stop) and over the rest of the stop (every
period from ``REST_FROM`` on with ``v > REST_SPEED``, pooled): ``rmse = sqrt(mean(e^2))``
and ``worst = max |e|``. On a road that changes during the stop the re-convergence time is
the time from the change (the first period on the new road) until ``|e_lambda| <=
SLIP_TOLERANCE`` and ``f <= SHORTFALL_TOLERANCE`` hold for ``SETTLE`` s
(:func:`reconvergence_time`).
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass, field
from pathlib import Path

import gymnasium as gym
import numpy as np

import envs
from agents.controllers import CONTROLLERS, make_controller
from envs.friction import SEED_MODELS, SURFACE_MODELS, make_friction_model, surfaces
from envs.friction.presets import SurfaceFrictionModel
from envs.peak_estimator import PEAK_ESTIMATORS, resolve_peak_estimator

from . import progress
from .roads import NOISE_OBSERVER, OMEGA_NOISE
from .scenarios import SURFACES_MAX_TIME, Scenario, get_suite

TIMES = (0.1, 0.3, 0.5, 1.0)  # [s] after the onset
REST_FROM = 1.0  # [s] the rest of the stop begins here
REST_SPEED = 3.0  # [m/s] periods at or below this speed are not scored (the fit holds)
WINDOWS = (*(f"{t:g} s" for t in TIMES), "rest")
METRICS = ("slip", "shortfall", "mu_max")
METRIC_TITLES = {
    "slip": "slip error lambda_star_hat - lambda* [-]",
    "shortfall": "friction shortfall (mu_max - mu_ss(lambda_star_hat)) / mu_max [-]",
    "mu_max": "peak error (mu_max_hat - mu_max) / mu_max [-]",
}
SLIP_TOLERANCE = 0.03  # [-] re-converged: |slip error| at most this ...
SHORTFALL_TOLERANCE = 0.01  # [-] ... and the shortfall at most this fraction of mu_max ...
SETTLE = 0.2  # [s] ... for this long
TARGETS = {"slip_rmse": {0.0: 0.03, OMEGA_NOISE: 0.05}, "shortfall_worst": 0.01,
           "mu_max_worst": 0.05}  # from TARGET_FROM on, on the peaked cases
TARGET_FROM = 0.5  # [s]
V0S = (20.0, 35.0)  # [m/s]
NOISES = (0.0, OMEGA_NOISE)
DRIVERS = ("slip_tracking", "peak_seeking", "peak_estimate_tracking")
CHANGE_SUITES = ("surfaces", "standard")
TRACE_KEYS = ("time", "v", "theta", "distance", "lambda_star_hat", "mu_max_hat",
              "lambda_star_std", "lambda_star", "mu_max")


@dataclass(frozen=True)
class Case:
    """One stop's road and start: ``road`` its label in the tables (a preset, ``theta 2.5``
    or a change's name), ``theta`` a number or ``((distance_m, theta), ...)``, ``surface``
    None, a preset or ``((distance_m, preset), ...)``, ``v0`` [m/s], ``omega_noise`` [-]
    (the observer's ``NOISE_OBSERVER`` with noise); ``change``: the road changes."""

    friction_model: str
    road: str
    theta: float | tuple = 1.0
    surface: str | tuple | None = None
    v0: float = 20.0
    omega_noise: float = 0.0
    change: bool = False
    observer: dict = field(default_factory=dict)

    def car(self) -> dict:
        """The car's overrides (``envs.config.CAR_KEYS``) in a vector env."""
        theta = [tuple(p) for p in self.theta] if isinstance(self.theta, tuple) else self.theta
        out = {"theta": theta, "v0": self.v0, "omega_noise": self.omega_noise,
               "observer": dict(self.observer)}
        if self.surface is not None:
            out["surface"] = (self.surface if isinstance(self.surface, str)
                              else [tuple(p) for p in self.surface])
        return out


def case_of_scenario(scenario: Scenario) -> Case:
    """The :class:`Case` of an evaluation scenario (``train.scenarios``)."""
    change = isinstance(scenario.theta, tuple) or isinstance(scenario.surface, tuple)
    if change:
        road = scenario.name.removeprefix(scenario.friction_model + "_")
    elif scenario.surface is not None:
        road = scenario.surface_label
    else:
        road = f"theta {scenario.theta_label}"
    return Case(scenario.friction_model, road, scenario.theta, scenario.surface,
                float(scenario.v0), float(scenario.omega_noise), change,
                dict(scenario.observer))


def _noise_keys(case_noise: float) -> dict:
    """A case's noise level and its observer (``NOISE_OBSERVER`` with noise)."""
    return {"omega_noise": case_noise, "observer": dict(NOISE_OBSERVER) if case_noise else {}}


def steady_cases(quick: bool = False) -> list[Case]:
    """Every seed model at theta 1, 2.5 and 4, every surface preset of the surface models
    at theta 1; from ``V0S``, noise-free and under 3 % noise. ``quick``: parameter-based
    theta 1 and Burckhardt dry asphalt from 20 m/s."""
    roads = [(m, f"theta {t:g}", t, None) for m in SEED_MODELS for t in (1.0, 2.5, 4.0)]
    roads += [(m, p, 1.0, p) for m in SURFACE_MODELS for p in surfaces(m)]
    v0s = V0S
    if quick:
        roads = [("parameter_based", "theta 1", 1.0, None),
                 ("burckhardt", "dry_asphalt", 1.0, "dry_asphalt")]
        v0s = V0S[:1]
    return [Case(m, road, theta, surface, v0, **_noise_keys(noise))
            for m, road, theta, surface in roads for noise in NOISES for v0 in v0s]


def change_cases(quick: bool = False) -> list[Case]:
    """The road changes: the four Burckhardt surface changes of the ``surfaces`` suite and
    the dry-to-icy and icy-to-dry theta profiles of the ``standard`` suite, each from the
    suite's speed, noise-free and under 3 % noise. ``quick``: dry asphalt to snow."""
    chosen = [s for s in get_suite("surfaces") if isinstance(s.surface, tuple)]
    chosen += [s for s in get_suite("standard") if isinstance(s.theta, tuple)]
    if quick:
        chosen = [s for s in chosen if s.name == "burckhardt_dry_asphalt_to_snow"]
    out = []
    for s in chosen:
        base = case_of_scenario(s)
        for noise in NOISES:
            out.append(Case(base.friction_model, base.road, base.theta, base.surface,
                            base.v0, change=True, **_noise_keys(noise)))
    return out


# -- rollouts ---------------------------------------------------------------------

def rollout(friction_model: str, controller: str, cases: list[Case], peak_estimator,
            seed: int = 0, max_time: float = SURFACES_MAX_TIME, bar=None) -> list[dict]:
    """One stop of each case (all of ``friction_model``) under ``controller``, the cars
    batched in one native vector env with ``peak_estimator``; returns one trace per case
    (:data:`TRACE_KEYS` as arrays over its periods, the reset's first; ``surface``: the
    per-period parameter records (periods, N_SURFACE) of a surface model, else None;
    ``shortfall`` and ``mu_peak``: :func:`add_shortfall`). A car is recorded until it
    terminates or reaches ``max_time`` [s]; ``bar``: a tqdm bar updated per finished stop."""
    dt = envs.default_config()["control_dt"]
    venv = gym.make_vec(envs.ENV_ID, num_envs=len(cases), vectorization_mode="vector_entry_point",
                        cars=[c.car() for c in cases], friction_model=friction_model,
                        peak_estimator=peak_estimator,
                        max_episode_steps=round(max_time / dt))
    try:
        policy = make_controller(controller, venv)
        obs, info = venv.reset(seed=seed)
        sim = venv.unwrapped.simulator
        records = isinstance(make_friction_model(friction_model), SurfaceFrictionModel)
        rows = {k: [np.asarray(info[k], dtype=float).copy()] for k in TRACE_KEYS}
        surface = [sim.surface_params.copy()] if records else None
        n = len(cases)
        end = np.full(n, -1)
        while np.any(end < 0):
            action, _ = policy.predict(obs, deterministic=True)
            obs, _, terminated, truncated, info = venv.step(action)
            for k in TRACE_KEYS:
                rows[k].append(np.asarray(info[k], dtype=float).copy())
            if records:
                surface.append(sim.surface_params.copy())
            done = (terminated | truncated) & (end < 0)
            end[done] = len(rows["time"]) - 1
            if bar is not None and done.any():
                bar.update(int(done.sum()))
    finally:
        venv.close()
    lock_slip = venv.unwrapped.config["lock_slip"]
    table = {k: np.stack(v, axis=1) for k, v in rows.items()}
    surf = np.stack(surface, axis=1) if records else None
    traces = []
    for i in range(n):
        trace = {k: table[k][i, : end[i] + 1] for k in TRACE_KEYS}
        trace["surface"] = None if surf is None else surf[i, : end[i] + 1]
        traces.append(add_shortfall(trace, friction_model, lock_slip))
    return traces


def add_shortfall(trace: dict, friction_model, lock_slip: float) -> dict:
    """``trace`` with ``mu_peak`` (the exact constrained peak ``max over 0 < s <=
    lock_slip of mu_ss(s; v, road)`` at each period's speed, ``FrictionModel.peaks``) and
    ``shortfall = mu_peak - mu_ss(lambda_star_hat; v, road)`` [-], >= 0; each period on
    its own road (``theta`` and, for a surface model, the record ``surface``)."""
    model = (make_friction_model(friction_model) if isinstance(friction_model, str)
             else friction_model)
    v, theta = trace["v"], trace["theta"]
    records = trace.get("surface") if isinstance(model, SurfaceFrictionModel) else None
    keys = theta[:, None] if records is None else np.column_stack([theta, records])
    peak = np.empty(v.size)
    at_hat = np.empty(v.size)
    unique, which = np.unique(keys, axis=0, return_inverse=True)
    for j, key in enumerate(unique):
        rows = np.flatnonzero(which.reshape(-1) == j)
        road = model.with_record(key[1:]) if records is not None else model
        peak[rows] = road.peaks(v[rows], float(key[0]), lock_slip)[1]
        at_hat[rows] = road.mu_steady(trace["lambda_star_hat"][rows], v[rows], float(key[0]))
    return {**trace, "mu_peak": peak, "shortfall": peak - at_hat}


# -- metrics ------------------------------------------------------------------------

def errors(trace: dict) -> dict[str, np.ndarray]:
    """The three errors of every period (module doc): ``slip``, ``shortfall`` (a fraction
    of ``mu_max``) and ``mu_max`` (relative)."""
    mu_max = trace["mu_max"]
    return {"slip": trace["lambda_star_hat"] - trace["lambda_star"],
            "shortfall": trace["shortfall"] / mu_max,
            "mu_max": (trace["mu_max_hat"] - mu_max) / mu_max}


def period_at(time: np.ndarray, t: float, dt: float) -> int | None:
    """The index of the period recorded at ``t`` [s] (within ``dt/2``), None when the stop
    ended before."""
    k = int(np.argmin(np.abs(time - t)))
    return k if abs(time[k] - t) <= 0.5 * dt else None


def rest_periods(trace: dict) -> np.ndarray:
    """Bool mask of the rest of the stop: ``t >= REST_FROM`` and ``v > REST_SPEED``."""
    return (trace["time"] >= REST_FROM - 1e-9) & (trace["v"] > REST_SPEED)


def window_samples(traces: list[dict], dt: float) -> dict[tuple[str, str], np.ndarray]:
    """Per ``(window, metric)`` the errors of ``traces``: at each of ``TIMES`` one per
    stop that lasts that long, over ``rest`` every rest period of every stop."""
    out = {(w, m): [] for w in WINDOWS for m in METRICS}
    for trace in traces:
        e = errors(trace)
        for t, w in zip(TIMES, WINDOWS, strict=False):
            k = period_at(trace["time"], t, dt)
            if k is not None:
                for m in METRICS:
                    out[w, m].append(e[m][k : k + 1])
        rest = rest_periods(trace)
        for m in METRICS:
            out["rest", m].append(e[m][rest])
    return {key: np.concatenate(v) if v else np.zeros(0) for key, v in out.items()}


def rmse_worst(values: np.ndarray) -> tuple[float, float]:
    """``(sqrt(mean(e^2)), max |e|)``, NaNs when empty."""
    values = np.asarray(values, dtype=float)
    if values.size == 0:
        return math.nan, math.nan
    return float(np.sqrt(np.mean(values**2))), float(np.max(np.abs(values)))


def change_period(trace: dict) -> int | None:
    """The first period on a new road: where ``theta`` or the surface record first differs
    from the reset's (None: the road did not change before the stop ended)."""
    keys = trace["theta"][:, None]
    if trace.get("surface") is not None:  # zeros on a model without surfaces
        keys = np.column_stack([keys, trace["surface"]])
    moved = np.flatnonzero(np.any(keys != keys[0], axis=1))
    return int(moved[0]) if moved.size else None


def reconvergence_time(trace: dict, start: int) -> float | None:
    """Seconds from period ``start`` (the change) to the first period ``j >= start`` from
    which every period with ``t_j <= t <= t_j + SETTLE`` has ``|e_lambda| <= SLIP_TOLERANCE``
    and ``f <= SHORTFALL_TOLERANCE``, all of them at ``v > REST_SPEED``, the stop lasting
    until ``t_j + SETTLE``; None when there is no such period ("not within")."""
    e = errors(trace)
    time = trace["time"]
    ok = ((np.abs(e["slip"]) <= SLIP_TOLERANCE) & (e["shortfall"] <= SHORTFALL_TOLERANCE)
          & (trace["v"] > REST_SPEED))
    for j in range(start, time.size):
        if time[-1] < time[j] + SETTLE - 1e-9:
            return None  # the stop ends within SETTLE of every later period
        last = int(np.searchsorted(time, time[j] + SETTLE + 1e-9))  # first period past
        if ok[j:last].all():
            return float(time[j] - time[start])
    return None


# -- the table ------------------------------------------------------------------------

def group_rows(stops: list[tuple[Case, str, dict]], dt: float) -> list[dict]:
    """The CSV rows of the steady cases: per (noise, model, road, controller), window and
    metric, the stops, samples, RMSE and worst |error|."""
    groups: dict[tuple, list[dict]] = {}
    for case, controller, trace in stops:
        if not case.change:
            groups.setdefault((case.omega_noise, case.friction_model, case.road, controller),
                              []).append(trace)
    out = []
    for (noise, model, road, controller), traces in groups.items():
        samples = window_samples(traces, dt)
        for (w, m), values in samples.items():
            rmse, worst = rmse_worst(values)
            out.append({"section": "steady", "omega_noise": noise, "friction_model": model,
                        "road": road, "controller": controller, "stops": len(traces),
                        "window": w, "metric": m, "samples": values.size, "rmse": rmse,
                        "worst": worst, "reconvergence_s": ""})
    return out


def peaked(case: Case) -> bool:
    """The cases whose curve has an interior peak: every surface preset but ice,
    pseudo-static LuGre and the parameter-based model."""
    if case.change:
        return False
    if case.surface is not None:
        return case.surface != "ice"
    return case.friction_model in ("lugre_pseudo_static", "parameter_based")


def summary_rows(stops: list[tuple[Case, str, dict]], dt: float) -> list[dict]:
    """Per noise level and controller over the :func:`peaked` stops, pooled: slip RMSE,
    shortfall worst and peak-error worst per window, with the targets from
    ``TARGET_FROM`` (``TARGETS``) and whether they are met."""
    groups: dict[tuple, list[dict]] = {}
    for case, controller, trace in stops:
        if peaked(case):
            groups.setdefault((case.omega_noise, controller), []).append(trace)
    out = []
    for (noise, controller), traces in sorted(groups.items()):
        samples = window_samples(traces, dt)
        for w in WINDOWS:
            scored = w == "rest" or float(w.split()[0]) >= TARGET_FROM
            for m, stat, target in (("slip", "rmse", TARGETS["slip_rmse"].get(noise)),
                                    ("shortfall", "worst", TARGETS["shortfall_worst"]),
                                    ("mu_max", "worst", TARGETS["mu_max_worst"]),
                                    ("slip", "worst", None), ("shortfall", "rmse", None),
                                    ("mu_max", "rmse", None)):
                rmse, worst = rmse_worst(samples[w, m])
                value = rmse if stat == "rmse" else worst
                out.append({"section": "peaked", "omega_noise": noise,
                            "controller": controller, "stops": len(traces), "window": w,
                            "metric": m, "stat": stat, "value": value,
                            "target": target if scored else None,
                            "met": (value <= target) if scored and target is not None
                            else None})
    return out


def change_rows(stops: list[tuple[Case, str, dict]]) -> list[dict]:
    """Per road-change stop: the change's time [s] and the re-convergence time [s] (None:
    not within)."""
    out = []
    for case, controller, trace in stops:
        if case.change:
            k = change_period(trace)
            t = None if k is None else reconvergence_time(trace, k)
            out.append({"omega_noise": case.omega_noise, "friction_model": case.friction_model,
                        "road": case.road, "controller": controller, "v0": case.v0,
                        "change_s": None if k is None else float(trace["time"][k]),
                        "reconvergence_s": t})
    return out


def _cell(rmse: float, worst: float) -> str:
    return "-" if math.isnan(rmse) else f"{rmse:.4f} / {worst:.4f}"


def _noise_label(noise: float) -> str:
    return "noise-free" if noise == 0 else f"{100 * noise:g} % wheel-speed noise"


def markdown(rows: list[dict], summary: list[dict], changes: list[dict], title: str) -> str:
    """The tables: the peaked summary against the targets; the re-convergence times; per
    noise level and metric, rows model/road/controller, columns the windows, cells
    ``rmse / worst``."""
    lines = [f"# {title}", ""]
    cell = {(r["omega_noise"], r["friction_model"], r["road"], r["controller"], r["window"],
             r["metric"]): _cell(r["rmse"], r["worst"]) for r in rows}
    groups = list(dict.fromkeys((r["omega_noise"], r["friction_model"], r["road"],
                                 r["controller"]) for r in rows))
    if summary:
        lines += ["## Peaked cases against the targets", "",
                  "Pooled over every surface preset but ice, pseudo-static LuGre and the "
                  "parameter-based model; targets from "
                  f"{TARGET_FROM:g} s: slip RMSE <= {TARGETS['slip_rmse'][0.0]:g} noise-free, "
                  f"<= {TARGETS['slip_rmse'][OMEGA_NOISE]:g} with noise; worst shortfall <= "
                  f"{100 * TARGETS['shortfall_worst']:g} % of mu_max; worst |mu_max error| <= "
                  f"{100 * TARGETS['mu_max_worst']:g} %. Cells: value (target met: yes/no).",
                  "", "| noise | controller | quantity | " + " | ".join(WINDOWS) + " |",
                  "|" + "---|" * (3 + len(WINDOWS))]
        keyed = {(s["omega_noise"], s["controller"], s["metric"], s["stat"], s["window"]): s
                 for s in summary}
        for noise, controller in dict.fromkeys((s["omega_noise"], s["controller"])
                                               for s in summary):
            for m, stat in (("slip", "rmse"), ("slip", "worst"), ("shortfall", "rmse"),
                            ("shortfall", "worst"), ("mu_max", "rmse"), ("mu_max", "worst")):
                cells = []
                for w in WINDOWS:
                    s = keyed[noise, controller, m, stat, w]
                    text = "-" if math.isnan(s["value"]) else f"{s['value']:.4f}"
                    if s["met"] is not None:
                        text += " (yes)" if s["met"] else " (no)"
                    cells.append(text)
                lines.append(f"| {_noise_label(noise)} | {controller} | {m} {stat} | "
                             + " | ".join(cells) + " |")
        lines.append("")
    if changes:
        lines += ["## Road changes: re-convergence", "",
                  f"Time from the first period on the new road until |slip error| <= "
                  f"{SLIP_TOLERANCE:g} and shortfall <= {100 * SHORTFALL_TOLERANCE:g} % of "
                  f"mu_max hold for {SETTLE:g} s (above {REST_SPEED:g} m/s).", "",
                  "| model | road change | v0 [m/s] | noise | controller | change at [s] | "
                  "re-convergence [s] |", "|---|---|---|---|---|---|---|"]
        for c in changes:
            at = "no change" if c["change_s"] is None else f"{c['change_s']:.3f}"
            rc = "not within" if c["reconvergence_s"] is None else f"{c['reconvergence_s']:.3f}"
            lines.append(f"| {c['friction_model']} | {c['road']} | {c['v0']:g} | "
                         f"{_noise_label(c['omega_noise'])} | {c['controller']} | {at} | "
                         f"{rc} |")
        lines.append("")
    for noise in sorted({g[0] for g in groups}):
        for m in METRICS:
            lines += [f"## {_noise_label(noise)}: {METRIC_TITLES[m]}, RMSE / worst |.|", "",
                      "| model | road | controller | " + " | ".join(WINDOWS) + " |",
                      "|" + "---|" * (3 + len(WINDOWS))]
            for g in groups:
                if g[0] == noise:
                    lines.append(f"| {g[1]} | {g[2]} | {g[3]} | "
                                 + " | ".join(cell[(*g, w, m)] for w in WINDOWS) + " |")
            lines.append("")
    return "\n".join(lines)


CSV_COLUMNS = ("section", "omega_noise", "friction_model", "road", "controller", "stops",
               "window", "metric", "samples", "rmse", "worst", "reconvergence_s")


def write_table(stops: list[tuple[Case, str, dict]], out_dir, title: str) -> str:
    """Score ``stops`` (``(case, controller, trace)``) and write ``estimation.md`` and
    ``estimation.csv`` into ``out_dir``; returns the Markdown."""
    dt = envs.default_config()["control_dt"]
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    rows, summary, changes = group_rows(stops, dt), summary_rows(stops, dt), change_rows(stops)
    text = markdown(rows, summary, changes, title)
    (out_dir / "estimation.md").write_text(text)
    with open(out_dir / "estimation.csv", "w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=CSV_COLUMNS)
        writer.writeheader()
        writer.writerows(rows)
        for s in summary:
            writer.writerow({"section": "peaked", "omega_noise": s["omega_noise"],
                             "friction_model": "peaked", "road": "", "controller":
                             s["controller"], "stops": s["stops"], "window": s["window"],
                             "metric": f"{s['metric']}_{s['stat']}", "samples": "",
                             s["stat"]: s["value"], "reconvergence_s": ""})
        for c in changes:
            writer.writerow({"section": "road_change", "omega_noise": c["omega_noise"],
                             "friction_model": c["friction_model"], "road": c["road"],
                             "controller": c["controller"], "stops": 1, "window": "change",
                             "metric": "reconvergence", "samples": "", "rmse": "", "worst": "",
                             "reconvergence_s": ("not within" if c["reconvergence_s"] is None
                                                 else c["reconvergence_s"])})
    return text


def estimator_available(peak_estimator) -> bool:
    """Whether ``peak_estimator`` can be made (the learned one needs its weights file)."""
    try:
        resolve_peak_estimator(peak_estimator, envs.default_config()["lock_slip"])
    except ValueError:
        return False
    return True


def drivers(controllers=None) -> tuple[str, ...]:
    """The driving controllers: ``controllers``, or those of ``DRIVERS`` that
    ``agents.controllers.CONTROLLERS`` has."""
    return tuple(c for c in (DRIVERS if controllers is None else controllers)
                 if controllers is not None or c in CONTROLLERS)


@progress.timed
def estimation_table(peak_estimator, out_dir, controllers=None, quick: bool = False,
                     seed: int = 0, case_filter=None) -> str | None:
    """Roll out every case (:func:`steady_cases`, :func:`change_cases`) under each driving
    controller (:func:`drivers`) with ``peak_estimator`` (a name of ``PEAK_ESTIMATORS`` or
    an instance) and write the table (:func:`write_table`) into ``out_dir``, again after
    each rollout (the files hold the stops so far). Returns the Markdown, or None (said on
    stderr) when the estimator cannot be made (``"learned"`` without its weights).
    ``case_filter``: a predicate on :class:`Case`; only the cases it keeps run."""
    name = peak_estimator if isinstance(peak_estimator, str) else type(peak_estimator).__name__
    if isinstance(peak_estimator, str) and peak_estimator not in PEAK_ESTIMATORS:
        raise ValueError(f"peak_estimator must be one of {sorted(PEAK_ESTIMATORS)} or a "
                         f"PeakEstimator instance, got {peak_estimator!r}")
    if not estimator_available(peak_estimator):
        progress.say(f"peak estimator {name!r} skipped: it cannot be made (for 'learned': "
                     f"no weights in envs/peak_weights/)")
        return None
    controllers = drivers(controllers)
    unknown = [c for c in controllers if c not in CONTROLLERS]
    if unknown:
        raise ValueError(f"controllers {unknown} are not in agents.controllers.CONTROLLERS "
                         f"({sorted(CONTROLLERS)})")
    cases = steady_cases(quick) + change_cases(quick)
    if case_filter is not None:
        cases = [c for c in cases if case_filter(c)]
        if not cases:
            raise ValueError("case_filter keeps none of the estimation table's cases")
    models = list(dict.fromkeys(c.friction_model for c in cases))
    progress.compile_models(models)
    jobs = [(m, c) for m in models for c in controllers]
    total = len(cases) * len(controllers)
    progress.say(f"estimation table of {name!r}: {len(cases)} stops x {len(controllers)} "
                 f"controllers ({', '.join(controllers)}) = {total} stops in {len(jobs)} "
                 f"rollouts")
    title = f"Estimation table of the peak estimator {name!r}"
    stops: list[tuple[Case, str, dict]] = []
    text = ""
    with progress.bar(total, "estimation", "stop") as bar:
        for model, controller in jobs:
            chosen = [c for c in cases if c.friction_model == model]
            traces = rollout(model, controller, chosen, peak_estimator, seed=seed, bar=bar)
            stops += [(c, controller, t) for c, t in zip(chosen, traces, strict=True)]
            text = write_table(stops, out_dir, title)
    progress.say(f"wrote {Path(out_dir) / 'estimation.md'} and estimation.csv")
    return text


def evaluation_stops(scenarios: list[Scenario], traces: dict[str, dict[str, dict]],
                     lock_slip: float) -> list[tuple[Case, str, dict]]:
    """The stops of an evaluation (``train.evaluate.evaluate``'s traces, by scenario and
    policy) that carry a peak estimator's keys, with their shortfall."""
    out = []
    for scenario in scenarios:
        for policy, trace in traces.get(scenario.name, {}).items():
            if "lambda_star_hat" in trace:
                full = add_shortfall({**trace, "surface": trace.get("surface")},
                                     scenario.friction_model, lock_slip)
                out.append((case_of_scenario(scenario), policy, full))
    return out


__all__ = ["Case", "add_shortfall", "change_cases", "change_period", "errors",
           "estimation_table", "evaluation_stops", "reconvergence_time", "rmse_worst",
           "rollout", "steady_cases", "window_samples", "write_table"]
