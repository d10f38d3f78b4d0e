"""Cost of an ``rgb_array`` frame, against CartPole-v1's (Gymnasium's pygame renderer), and
the length of a recorded stop's video against the stop.

    python benchmarks/bench_render.py [--seconds 4] [--rounds 8] [--frame PATH]

Both envs step between frames (a frame after every step, as ``RecordVideo`` takes them)
and only ``render()`` is timed, in interleaved rounds (the shared box's speed drifts over
seconds, which would otherwise show up in the ratio). Target: our frame at most 3 x
CartPole's.

Then one stop (``rule_based`` ABS, dry road turning icy after 30 m, from 25 m/s) is
written to mp4 twice: every step's RGB frame at ``render_fps`` (what ``RecordVideo``
writes; :class:`envs.render.Mp4Writer`), and what ``python -m train evaluate --videos``
writes (:class:`train.evaluate.EpisodeVideo`: every 10th step's frame, in I420, at
20 fps); prints each video's frames and length (read back from the file by ffmpeg)
against the stop's duration, its size, and the CPU time ffmpeg spent per frame.

``--frame PATH`` also saves the frame at 2.5 s of that stop as a PNG (the README's
``docs/figures/render_frame.png``).
"""

from __future__ import annotations

import argparse
import os
import resource
import tempfile
import time
from pathlib import Path

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")  # CartPole's pygame, headless
os.environ.setdefault("SDL_AUDIODRIVER", "dummy")
os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")

import gymnasium as gym  # noqa: E402
import imageio_ffmpeg  # noqa: E402

import envs  # noqa: E402
from agents import make_controller  # noqa: E402
from envs.render import Mp4Writer  # noqa: E402
from train.evaluate import EpisodeVideo  # noqa: E402

STOP = dict(theta=((0.0, 1.0), (30.0, 4.0)), v0=25.0, friction_model="lugre_pseudo_static")
FRAME_AT = 2.5  # [s] into the stop: on ice, the ABS cycling


def frame_timer(env, act):
    """A timer of ``env.render()``: each call steps ``env`` with ``act(obs)`` and renders
    after every step for about ``seconds``; returns ``(frames, seconds spent rendering)``."""
    state = {"obs": env.reset(seed=0)[0]}

    def timed(seconds: float) -> tuple[int, float]:
        n, spent, t_end = 0, 0.0, time.perf_counter() + seconds
        while time.perf_counter() < t_end:
            obs, _, te, tr, _ = env.step(act(state["obs"]))
            state["obs"] = env.reset()[0] if te or tr else obs
            t0 = time.perf_counter()
            env.render()
            spent += time.perf_counter() - t0
            n += 1
        return n, spent

    return timed


def _ffmpeg_cpu() -> float:
    """CPU seconds of the finished child processes (the ffmpegs)."""
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def record_stop(folder: Path, frame_png: str | None) -> None:
    env = gym.make(envs.ENV_ID, render_mode="rgb_array", **STOP)
    policy = make_controller("rule_based", env)
    fps = env.metadata["render_fps"]
    obs, info = env.reset(seed=0)
    every_step = Mp4Writer(folder / "every_step.mp4", fps)
    every_step.write(env.render())
    evaluation = EpisodeVideo(env, folder / "evaluation.mp4")
    step, done, cpu = 0, False, _ffmpeg_cpu()
    while not done:
        obs, _, te, tr, info = env.step(policy.predict(obs)[0])
        step, done = step + 1, te or tr
        every_step.write(env.render())
        evaluation.step(done)
        if frame_png and step == round(FRAME_AT * fps):
            from PIL import Image

            Image.fromarray(env.render()).save(frame_png)
            print(f"saved {frame_png} (t = {info['time']:.2f} s)")
    cpu_done = _ffmpeg_cpu()  # the evaluation video's ffmpeg has finished
    every_step.close()
    cpu = {"evaluation": cpu_done - cpu, "every_step": _ffmpeg_cpu() - cpu_done}
    duration = step * env.unwrapped.config["control_dt"]
    print(f"stop: {step} steps of {1e3 / fps:g} ms = {duration:.3f} s "
          f"(v below v_stop at {info['time']:.3f} s)")
    for name, writer in (("every_step", every_step), ("evaluation", evaluation.writer)):
        n, secs = imageio_ffmpeg.count_frames_and_secs(str(writer.path))
        print(f"  {name + '.mp4':16s} {n:5d} frames at {writer.fps:g} fps = {secs:.3f} s "
              f"of video ({secs - duration:+.3f} s), {writer.path.stat().st_size / 1024:.0f} "
              f"KiB; ffmpeg {1e3 * cpu[name] / n:.2f} ms CPU/frame")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=4.0, help="per contender")
    parser.add_argument("--rounds", type=int, default=8)
    parser.add_argument("--frame", metavar="PATH", help="save a frame of the stop (PNG)")
    args = parser.parse_args()
    cartpole = gym.make("CartPole-v1", render_mode="rgb_array")
    ours = gym.make(envs.ENV_ID, render_mode="rgb_array", **STOP)
    controller = make_controller("rule_based", ours)
    contenders = {
        "CartPole-v1": frame_timer(cartpole, lambda obs: int(obs[2] > 0)),
        "QuarterCarBraking-v0": frame_timer(ours, lambda obs: controller.predict(obs)[0]),
    }
    for timed in contenders.values():
        timed(0.2)  # warm-up: compilation, fonts, backgrounds
    frames = dict.fromkeys(contenders, 0)
    spent = dict.fromkeys(contenders, 0.0)
    for _ in range(args.rounds):
        for name, timed in contenders.items():
            n, t = timed(args.seconds / args.rounds)
            frames[name] += n
            spent[name] += t
    cost = {name: spent[name] / frames[name] for name in contenders}
    for name, c in cost.items():
        print(f"{name:22s} {1e3 * c:7.3f} ms/frame  ({frames[name]} frames)")
    ratio = cost["QuarterCarBraking-v0"] / cost["CartPole-v1"]
    print(f"frame cost ours / CartPole: {ratio:5.2f}  (target <= 3)")
    with tempfile.TemporaryDirectory() as tmp:
        record_stop(Path(tmp), args.frame)


if __name__ == "__main__":
    main()
