"""Evaluate ABS policies on a scenario suite: stopping distance against the ABS ideal (the
best stop with the slip held at most ``lock_slip``; the unconstrained, possibly locked,
ideal beside it), lock-up, and the observer's accuracy inside the closed loop.

    python -m train evaluate --policy slip_tracking rule_based --suite standard --out DIR
        [--overwrite] [--no-plots] [--videos] [--action-mode valve] [--seed 0]

``--policy`` takes controller names (``agents.CONTROLLERS``) or paths of saved SB3 models
(``.zip``); ``--action-mode`` runs the suite in another of the env's action modes
(``valve`` on the hydraulic modulator), except for learned policies whose interface
fixes their mode (valve policies run on the valves). Writes ``DIR/results.csv`` (one row
per episode, appended as episodes finish), ``DIR/summary.csv`` and ``DIR/summary.md``
(per policy and friction model), one trace figure per scenario (``DIR/traces/<scenario>.png``, every
policy overlaid) and ``DIR/distance_ratio.png``; on a suite with noise-free stops on one
surface preset (such as ``surfaces``) also the observer's ``mu_hat`` error per policy and
surface (:func:`observer_by_surface`: ``DIR/observer.csv`` and a table in
``summary.md``); with ``--videos`` a real-time video of every episode beside the traces
(``DIR/traces/<scenario>/<policy>.mp4``, a ``/`` in the policy's name made ``_``: the
env's ``rgb_array`` frames at about ``VIDEO_FPS`` a second, :class:`EpisodeVideo`).
Prints the tables of ``summary.md`` (stdout). A non-empty ``DIR`` is refused unless
``--overwrite``, which first removes these files and ``traces/`` (other files stay), so
that no figure or table of an earlier evaluation stays beside the new ones. Its phases
(compiling the friction models' kernels, the episodes, the figures) announce themselves
on stderr, the episodes and the figures with progress bars (:mod:`train.progress`).
"""

from __future__ import annotations

import csv
import dataclasses
import json
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np

import envs
from agents.controllers import CONTROLLERS, make_controller
from agents.pretrained import as_env_policy, load_pretrained, load_sb3_model, pretrained_names
from envs.actions import MODE_NEEDS
from envs.batch import PEAK_INFO_KEYS
from envs.render import Mp4Writer, frame_skip

from . import check_torch_threads, progress
from .cli import prepare_out
from .scenarios import Scenario, get_suite, ideal_distance, locked_ideal_distance

RESULT_COLUMNS = (
    "scenario", "policy", "friction_model", "theta", "surface", "actuator", "action_mode",
    "v0", "omega_noise", "seed",
    "stopping_distance_m", "stopping_time_s", "ideal_distance_m", "locked_ideal_distance_m",
    "distance_ratio", "locked_fraction", "peak_slip", "mu_hat_rmse", "mu_hat_max_err",
    "v_hat_rmse", "v_hat_max_err", "pressure_activity", "terminated",
)
PRETRAINED_PREFIX = "pretrained:"
VIDEO_FPS = 20  # [frames/s] of --videos, about: every 10th step's frame at control_dt 5 ms
ENCODING = 2  # videos at most that ffmpeg may still be completing while episodes run


def load_policy(spec: str, env):
    """A controller by name, a shipped policy (``pretrained:<name>``), or an SB3 model
    from a ``.zip`` path (PPO, SAC, TD3, RecurrentPPO: :func:`agents.pretrained.load_sb3_model`,
    whose ``ValueError`` says what a file that is none of them is)."""
    if spec in CONTROLLERS:
        return make_controller(spec, env)
    if spec.startswith(PRETRAINED_PREFIX):
        return load_pretrained(spec[len(PRETRAINED_PREFIX):])
    path = Path(spec)
    if not path.exists():
        raise ValueError(
            f"policy {spec!r} is neither a controller ({sorted(CONTROLLERS)}), nor "
            f"'{PRETRAINED_PREFIX}<name>' ({pretrained_names()}), nor a file"
        )
    return as_env_policy(load_sb3_model(path))


def policy_label(spec: str) -> str:
    """The name a policy has in the result tables: the controller's name, ``shipped_<name>``
    for a shipped policy, the file's stem for a saved model."""
    if spec in CONTROLLERS:
        return spec
    if spec.startswith(PRETRAINED_PREFIX):
        return "shipped_" + spec[len(PRETRAINED_PREFIX):]
    return Path(spec).stem


def unique_labels(specs: list[str]) -> list[str]:
    """:func:`policy_label` of each spec; saved models whose stems clash (``best_model``
    of two runs) are told apart by their folders, ``run/best/best_model``."""
    stems = [policy_label(s) for s in specs]
    return [Path(spec).with_suffix("").as_posix().strip("/")
            if stems.count(stem) > 1 and Path(spec).suffix else stem
            for spec, stem in zip(specs, stems, strict=True)]


def run_episode(policy_spec: str, scenario: Scenario, seed: int,
                label: str | None = None, policy=None,
                video: Path | None = None,
                encoding: list | None = None,
                env_kwargs: dict | None = None) -> tuple[dict, dict]:
    """One episode; returns its metrics row (policy named ``label``, by default
    :func:`policy_label`) and its traces (arrays per signal). ``policy``: an already
    loaded learned policy of ``policy_spec`` (reset here), instead of loading it again;
    controllers are always made for the episode's env. ``video``: an mp4 path to write
    the episode to, in real time (:class:`EpisodeVideo`); complete on return, unless
    ``encoding`` (a list) is given: the video's writer is then appended to it, finished
    but perhaps still encoding, for the caller to close. The episode is truncated after
    ``scenario.max_time`` seconds. A learned policy whose interface fixes the env's
    action mode (``action_mode``: valve policies) runs the scenario in that mode
    (:func:`in_action_mode`); the row's ``action_mode`` says which ran. ``env_kwargs``:
    config keys set on top of the scenario's (``{"peak_estimator": "rls"}``); a learned
    policy's env has the keys its observation needs (its ``env_kwargs``) on top."""
    if policy_spec not in CONTROLLERS:
        policy = load_policy(policy_spec, None) if policy is None else policy
        own = getattr(policy, "action_mode", None)
        if own is not None and own != scenario.action_mode:
            scenario = in_action_mode([scenario], own)[0]
        env_kwargs = {**(env_kwargs or {}), **getattr(policy, "env_kwargs", {})}
    periods = round(scenario.max_time / envs.default_config()["control_dt"])
    env = gym.make(envs.ENV_ID, max_episode_steps=periods,
                   render_mode="rgb_array" if video else None,
                   **{**scenario.config(), **(env_kwargs or {})})
    if policy_spec in CONTROLLERS:
        policy = make_controller(policy_spec, env)
    if hasattr(policy, "reset"):
        policy.reset()
    obs, info = env.reset(seed=seed)
    keys = ("time", "v", "omega", "slip", "mu", "mu_hat", "v_hat", "pressure", "theta")
    if "lambda_star_hat" in info:  # a peak estimator's outputs and the truth
        keys += PEAK_INFO_KEYS
    trace = {k: [info[k]] for k in keys}
    records = env.unwrapped.simulator.surface_params if "lambda_star_hat" in info else None
    if records is not None:  # each period's road record, for the estimation table
        trace["surface"] = [records[0].copy()]
    terminated = truncated = False
    frames = EpisodeVideo(env, video, wait=encoding is None) if video else None
    state, start = None, np.ones(1, dtype=bool)  # a recurrent policy's memory, carried
    while not (terminated or truncated):
        action, state = policy.predict(obs, state=state, episode_start=start,
                                       deterministic=True)
        start = np.zeros(1, dtype=bool)
        obs, _, terminated, truncated, info = env.step(action)
        for k in keys:
            trace[k].append(info[k])
        if records is not None:
            trace["surface"].append(records[0].copy())
        if frames:
            frames.step(terminated or truncated)
    if frames and encoding is not None:
        encoding.append(frames.writer)
    trace = {k: np.asarray(v) for k, v in trace.items()}
    cfg = env.unwrapped.config
    ideal = ideal_distance(scenario, cfg["v_stop"], cfg["lock_slip"])
    steps = trace["time"][1:]
    mu_err = trace["mu_hat"][1:] - trace["mu"][1:]
    v_err = trace["v_hat"][1:] - trace["v"][1:]
    duration = max(float(steps[-1]), cfg["control_dt"])
    row = {
        "scenario": scenario.name,
        "policy": label or policy_label(policy_spec),
        "friction_model": scenario.friction_model,
        "theta": scenario.theta_label,
        "surface": scenario.surface_label,
        "actuator": scenario.actuator,
        "action_mode": scenario.action_mode,
        "v0": scenario.v0,
        "omega_noise": scenario.omega_noise,
        "seed": seed,
        "stopping_distance_m": info["distance"],
        "stopping_time_s": info["time"],
        "ideal_distance_m": ideal,
        "locked_ideal_distance_m": locked_ideal_distance(scenario, cfg["v_stop"]),
        "distance_ratio": info["distance"] / ideal,
        "locked_fraction": float(np.mean(trace["slip"][1:] > cfg["lock_slip"])),
        "peak_slip": float(np.max(trace["slip"])),
        "mu_hat_rmse": float(np.sqrt(np.mean(mu_err**2))),
        "mu_hat_max_err": float(np.max(np.abs(mu_err))),
        "v_hat_rmse": float(np.sqrt(np.mean(v_err**2))),
        "v_hat_max_err": float(np.max(np.abs(v_err))),
        "pressure_activity": float(np.sum(np.abs(np.diff(trace["pressure"])))
                                   / cfg["p_max"] / duration),
        "terminated": bool(terminated),
    }
    return row, trace


class EpisodeVideo:
    """The mp4 at ``path`` of the episode that ``env`` (``render_mode="rgb_array"``) has
    just reset; call :meth:`step` after each step. It holds the frame of every ``k``-th
    step from the reset on (``k`` by :func:`envs.render.frame_skip` for ``VIDEO_FPS``),
    at ``render_fps / k`` frames per second, the last of them replaced by the episode's
    last state: the video lasts as long as the episode, to a frame. Frames go to ffmpeg
    in I420 (``render_yuv420``), sparing it the conversion from RGB. At the episode's end
    the writer is closed (``wait``) or only finished, ffmpeg completing the file in the
    background while the next episode runs (:meth:`envs.render.Mp4Writer.finish`)."""

    def __init__(self, env, path: Path, wait: bool = True) -> None:
        self.env = env.unwrapped
        self.wait = wait
        fps = env.metadata["render_fps"]
        self.every = frame_skip(fps, VIDEO_FPS)
        self.writer = Mp4Writer(path, fps / self.every, yuv=True)
        self.steps = 0
        self.pending = self.env.render_yuv420()

    def step(self, done: bool) -> None:
        self.steps += 1
        if self.steps % self.every == 0:
            self.writer.write(self.pending)
            self.pending = self.env.render_yuv420()
        elif done:
            self.pending = self.env.render_yuv420()
        if done:
            self.writer.write(self.pending)
            self.writer.close() if self.wait else self.writer.finish()


def summarize(rows: list[dict]) -> list[dict]:
    """Per policy and friction model (and per policy over all): mean and worst distance
    ratio, mean stopping distance, locked fraction, mu_hat and v_hat RMSE."""
    groups: dict[tuple[str, str], list[dict]] = {}
    for r in rows:
        groups.setdefault((r["policy"], r["friction_model"]), []).append(r)
        groups.setdefault((r["policy"], "all"), []).append(r)
    out = []
    for (policy, model), rs in groups.items():
        ratio = np.array([r["distance_ratio"] for r in rs])
        out.append({
            "policy": policy, "friction_model": model, "episodes": len(rs),
            "mean_distance_m": float(np.mean([r["stopping_distance_m"] for r in rs])),
            "mean_ratio": float(ratio.mean()), "worst_ratio": float(ratio.max()),
            "locked_fraction": float(np.mean([r["locked_fraction"] for r in rs])),
            "mu_hat_rmse": float(np.mean([r["mu_hat_rmse"] for r in rs])),
            "v_hat_rmse": float(np.mean([r["v_hat_rmse"] for r in rs])),
        })
    out.sort(key=lambda s: (s["friction_model"] == "all", s["friction_model"], s["policy"]))
    return out


def summary_markdown(summary: list[dict]) -> str:
    head = ("policy", "friction_model", "episodes", "mean_distance_m", "mean_ratio",
            "worst_ratio", "locked_fraction", "mu_hat_rmse", "v_hat_rmse")
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for s in summary:
        cells = [f"{s[k]:.4g}" if isinstance(s[k], float) else str(s[k]) for k in head]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def side_by_side(summary: list[dict]) -> str:
    """Markdown table: one row per friction model, one column per policy, cells
    ``mean / worst`` stopping-distance ratio."""
    policies = sorted({s["policy"] for s in summary})
    models = sorted({s["friction_model"] for s in summary} - {"all"}) + ["all"]
    cell = {(s["policy"], s["friction_model"]): f"{s['mean_ratio']:.3f} / {s['worst_ratio']:.3f}"
            for s in summary}
    lines = ["| friction_model | " + " | ".join(policies) + " |",
             "|" + "---|" * (1 + len(policies))]
    for m in models:
        lines.append(f"| {m} | " + " | ".join(cell.get((p, m), "-") for p in policies) + " |")
    return "\n".join(lines)


def single_surface(scenario: Scenario) -> bool:
    """Whether ``scenario`` is a noise-free stop on one surface preset with the ideal
    actuator and a constant theta: the stops of :func:`observer_by_surface`."""
    return (isinstance(scenario.surface, str) and scenario.omega_noise == 0.0
            and scenario.actuator == "ideal" and not isinstance(scenario.theta, tuple))


def observer_by_surface(rows: list[dict], scenarios: list[Scenario]) -> list[dict]:
    """The observer's accuracy in closed loop per policy and surface (friction model and
    preset) over the :func:`single_surface` stops: ``mu_hat_rmse``, the mean over those
    stops (every speed) of each stop's RMS of ``mu_hat - mu``, and ``mu_hat_max_err``,
    the largest ``|mu_hat - mu|`` of any of them. Empty when the suite has no such
    stop."""
    chosen = {s.name: s for s in scenarios if single_surface(s)}
    groups: dict[tuple[str, str, str], list[dict]] = {}
    for r in rows:
        if r["scenario"] in chosen:
            s = chosen[r["scenario"]]
            groups.setdefault((r["policy"], s.friction_model, s.surface), []).append(r)
    return [{"policy": policy, "friction_model": model, "surface": surface,
             "episodes": len(rs),
             "mu_hat_rmse": float(np.mean([r["mu_hat_rmse"] for r in rs])),
             "mu_hat_max_err": float(max(r["mu_hat_max_err"] for r in rs))}
            for (policy, model, surface), rs in groups.items()]


def observer_table(observer: list[dict]) -> str:
    """Markdown table of :func:`observer_by_surface`: one row per surface (in the suite's
    order), one column per policy, cells ``rmse / max`` of ``mu_hat - mu``."""
    policies = sorted({o["policy"] for o in observer})
    roads = list(dict.fromkeys((o["friction_model"], o["surface"]) for o in observer))
    cell = {(o["policy"], o["friction_model"], o["surface"]):
            f"{o['mu_hat_rmse']:.4f} / {o['mu_hat_max_err']:.4f}" for o in observer}
    lines = ["| friction_model | surface | " + " | ".join(policies) + " |",
             "|" + "---|" * (2 + len(policies))]
    for model, surface in roads:
        lines.append(f"| {model} | {surface} | "
                     + " | ".join(cell.get((p, model, surface), "-") for p in policies) + " |")
    return "\n".join(lines)


def _plot_scenario(path: Path, scenario: Scenario, traces: dict[str, dict]) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(4, 1, figsize=(8, 9), sharex=True)
    r = envs.VehicleParams().r
    for k, (policy, tr) in enumerate(traces.items()):
        c = f"C{k}"
        axes[0].plot(tr["time"], tr["v"], color=c, label=f"{policy}: v")
        axes[0].plot(tr["time"], r * tr["omega"], color=c, ls=":", label=f"{policy}: r*omega")
        axes[1].plot(tr["time"], tr["slip"], color=c, label=policy)
        axes[2].plot(tr["time"], tr["pressure"], color=c, label=policy)
        axes[3].plot(tr["time"], tr["mu"], color=c, label=f"{policy}: mu")
        axes[3].plot(tr["time"], tr["mu_hat"], color=c, ls="--", label=f"{policy}: mu_hat")
    for ax, label in zip(axes, ("speed [m/s]", "slip [-]", "pressure [psi]", "friction [-]"),
                         strict=True):
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=6, ncol=2)
    axes[-1].set_xlabel("time [s]")
    road = f"theta {scenario.theta_label}" + (f", {scenario.surface_label}"
                                               if scenario.surface is not None else "")
    fig.suptitle(f"{scenario.name}: {road}, v0 {scenario.v0:g} m/s")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def _plot_ratios(path: Path, summary: list[dict]) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    models = sorted({s["friction_model"] for s in summary})
    policies = sorted({s["policy"] for s in summary})
    fig, ax = plt.subplots(figsize=(8, 4))
    width = 0.8 / max(len(policies), 1)
    for k, policy in enumerate(policies):
        vals = [next((s["mean_ratio"] for s in summary
                      if s["policy"] == policy and s["friction_model"] == m), np.nan)
                for m in models]
        ax.bar(np.arange(len(models)) + k * width, vals, width, label=policy)
    ax.axhline(1.0, color="k", lw=1)
    ax.set_xticks(np.arange(len(models)) + 0.4 - width / 2, models, fontsize=8)
    ax.set_ylabel("stopping distance / ABS ideal")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def in_action_mode(scenarios: list[Scenario], action_mode: str) -> list[Scenario]:
    """``scenarios`` with the env's ``action_mode`` (``envs.actions.ACTION_MODES``) and
    what that mode needs of them (``envs.actions.MODE_NEEDS``: the valves put every
    scenario on the hydraulic modulator)."""
    needs = {key: value for key, value, _ in MODE_NEEDS.get(action_mode, ())}

    def moved(s: Scenario) -> Scenario:
        return dataclasses.replace(s, action_mode=action_mode, **needs)

    return [moved(s) for s in scenarios]


@progress.timed
def evaluate(policies: list[str], suite: str, out: Path, seed: int = 0,
             plots: bool = True, videos: bool = False,
             action_mode: str = "pressure", torch_threads: int = 1,
             overwrite: bool = False, env_kwargs: dict | None = None) -> list[dict]:
    """Run every policy on every scenario of ``suite`` in ``action_mode``
    (:func:`in_action_mode`); write the files (module doc), the videos too with
    ``videos``. Learned policies run on ``torch_threads`` CPU threads (1: the fastest
    for these small networks, one step at a time; more contend for the cores). A
    non-empty ``out`` is refused unless ``overwrite``, which first removes an earlier
    evaluation's files there (:func:`train.cli.prepare_out`). ``env_kwargs``: config
    keys set on every scenario (:func:`run_episode`)."""
    out = prepare_out(out, "evaluate", overwrite=overwrite)
    check_torch_threads(torch_threads)
    scenarios = in_action_mode(get_suite(suite), action_mode)
    learned = {p: load_policy(p, None) for p in policies if p not in CONTROLLERS}
    if learned:
        import torch

        torch.set_num_threads(torch_threads)
    out.mkdir(parents=True, exist_ok=True)
    (out / "run.json").write_text(json.dumps(
        {"policies": policies, "suite": suite, "seed": seed, "argv": sys.argv,
         "env_kwargs": {k: repr(v) if not isinstance(v, (str, int, float, type(None))) else v
                        for k, v in (env_kwargs or {}).items()}}, indent=2))
    rows: list[dict] = []
    traces: dict[str, dict[str, dict]] = {s.name: {} for s in scenarios}
    with open(out / "results.csv", "w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=RESULT_COLUMNS)
        writer.writeheader()
        labels = dict(zip(policies, unique_labels(policies), strict=True))
        progress.compile_models(dict.fromkeys(s.friction_model for s in scenarios))
        jobs = [(p, k, s) for p in policies for k, s in enumerate(scenarios)]
        encoding: list = []  # the videos whose ffmpeg may still be at work
        progress.say(f"evaluating {len(policies)} polic{'y' if len(policies) == 1 else 'ies'}"
                     f" on the {len(scenarios)} scenarios of the {suite!r} suite: "
                     f"{len(jobs)} episodes" + (", with videos" if videos else ""))
        for policy, k, scenario in progress.bar_over(jobs, f"evaluate {suite}", "episode"):
            video = (out / "traces" / scenario.name / f"{labels[policy].replace('/', '_')}.mp4"
                     if videos else None)
            row, trace = run_episode(policy, scenario, seed + k, labels[policy],
                                     learned.get(policy), video=video, encoding=encoding,
                                     env_kwargs=env_kwargs)
            while len(encoding) > ENCODING:  # bound the ffmpeg processes at work
                encoding.pop(0).close()
            writer.writerow(row)
            fh.flush()
            rows.append(row)
            traces[scenario.name][row["policy"]] = trace
        for video_writer in encoding:
            video_writer.close()
    summary = summarize(rows)
    with open(out / "summary.csv", "w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=list(summary[0]))
        writer.writeheader()
        writer.writerows(summary)
    table = (summary_markdown(summary)
             + "\n\nDistance ratio to the ABS ideal (slip <= lock_slip), mean / worst:"
             + "\n\n" + side_by_side(summary))
    observer = observer_by_surface(rows, scenarios)
    if observer:
        with open(out / "observer.csv", "w", newline="") as fh:
            writer = csv.DictWriter(fh, fieldnames=list(observer[0]))
            writer.writeheader()
            writer.writerows(observer)
        table += ("\n\nObserver in closed loop per surface (noise-free stops on one preset), "
                  "mu_hat - mu, mean RMSE / max |error|:\n\n" + observer_table(observer))
    (out / "summary.md").write_text(table + "\n")
    if (env_kwargs or {}).get("peak_estimator") is not None:
        from .peak_table import evaluation_stops, write_table

        lock_slip = envs.default_config()["lock_slip"]
        write_table(evaluation_stops(scenarios, traces, lock_slip), out,
                    f"Estimation table of {env_kwargs['peak_estimator']!r} on the "
                    f"{suite!r} suite")
        progress.say(f"wrote the estimation table {out / 'estimation.md'}")
    if plots:
        progress.say(f"plotting {len(scenarios) + 1} figures into {out}")
        (out / "traces").mkdir(exist_ok=True)
        with progress.bar(len(scenarios) + 1, "figures", "figure") as bar:
            for scenario in scenarios:
                _plot_scenario(out / "traces" / f"{scenario.name}.png", scenario,
                               traces[scenario.name])
                bar.update()
            _plot_ratios(out / "distance_ratio.png", summary)
            bar.update()
    print(table)
    return rows
