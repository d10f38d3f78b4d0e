"""Rendering: the frame's content, one frame for a car whichever front-end runs it,
real-time videos (envs.render.Mp4Writer, ``evaluate --videos``), and the recorders of
Gymnasium and SB3 (these need moviepy, which is not among the dependencies: skipped
without it)."""

from __future__ import annotations

import warnings
from collections.abc import Sequence

import gymnasium as gym
import imageio_ffmpeg
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from agents import make_controller, make_sb3_vec_env
from envs import ENV_ID
from envs.render import (
    _BLUE,
    _ORANGE,
    _PLOTS,
    _RED,
    FRAME_SIZE,
    HUMAN_FPS,
    Mp4Writer,
    surface,
    to_yuv420,
)
from train.evaluate import VIDEO_FPS, evaluate, run_episode
from train.scenarios import Scenario

SHORT = dict(theta=1.0, v0=6.0)  # a stop of about a second
FULL, HALF = np.array([1.0], np.float32), np.array([-0.5], np.float32)


def _env(**kwargs):
    return gym.make(ENV_ID, render_mode="rgb_array", **kwargs)


def _colour_count(frame, colour, box=None):
    x0, y0, x1, y1 = box or (0, 0, FRAME_SIZE[0], FRAME_SIZE[1])
    return int(np.all(frame[y0:y1, x0:x1] == colour, axis=-1).sum())


def test_frame_shows_the_lock_the_chart_and_the_road():
    env = _env(theta=4.0, v0=20.0)
    env.reset(seed=0)
    rolling = env.render()
    assert rolling.shape == (480, 640, 3) and rolling.dtype == np.uint8
    for _ in range(250):  # full pressure on ice: locked within a few steps, 1.25 s
        *_, info = env.step(FULL)
    locked = env.render()
    assert info["locked"]
    tyre = (40, 60, 220, 240)
    assert _colour_count(rolling, _RED, tyre) == 0 < _colour_count(locked, _RED, tyre)
    badge = (548, 6, 632, 28)
    assert _colour_count(locked, _RED, badge) > 1000 > _colour_count(rolling, _RED, badge)
    top, bottom, _ = _PLOTS["slip"]
    chart = (56, top, 625, bottom + 1)
    assert _colour_count(locked, _BLUE, chart) > 2 * 500  # a second of slip: 568 columns
    assert _colour_count(rolling, _BLUE, chart) < 10  # one sample: no curve yet
    top, bottom, _ = _PLOTS["mu"]
    assert _colour_count(locked, _ORANGE, (56, top, 625, bottom + 1)) > 500
    assert np.array_equal(locked[240, 100], surface(4.0)[1])  # the road's colour: icy
    assert surface(1.0)[0] == "dry" and surface(2.5)[0] == "wet" and surface(1.7)[0] == "theta 1.7"


def test_frames_are_new_arrays_and_reproducible():
    a, b = _env(**SHORT), _env(**SHORT)
    frames = []
    for env in (a, b):
        env.reset(seed=3)
        for _ in range(30):
            env.step(HALF)
        frames.append(env.render())
    assert np.array_equal(*frames)
    frames[0][:] = 0
    assert not np.array_equal(frames[0], a.render())


def test_yuv_frames_are_the_rgb_frames_converted():
    env = _env(theta=((0.0, 1.0), (5.0, 2.5)), v0=15.0)
    env.reset(seed=0)
    for k in range(120):
        env.step(FULL if k % 30 < 15 else HALF)
    rgb, yuv = env.render(), env.unwrapped.render_yuv420()
    assert yuv.shape == (640 * 480 * 3 // 2,) and yuv.dtype == np.uint8
    diff = np.abs(np.concatenate([p.ravel() for p in to_yuv420(rgb)]).astype(int) - yuv)
    assert diff[:640 * 480].max() <= 1  # luma: the same to rounding
    assert (diff > 2).mean() < 0.005  # chroma: lines set, not averaged, at 2 x 2 blocks


def test_render_fps_is_the_control_rate_and_checkers_pass():
    env = _env()
    assert env.metadata["render_fps"] == 200 == 1 / env.unwrapped.config["control_dt"]
    assert _env(control_dt=0.01).metadata["render_fps"] == 100
    env = gym.make(ENV_ID, render_mode="rgb_array").unwrapped
    check_env(env)  # render check included
    assert f"``HUMAN_FPS`` = {HUMAN_FPS} times" in type(env).__doc__


def test_human_mode_without_a_display_warns_and_renders_frames():
    import matplotlib

    matplotlib.use("Agg")  # no display
    with pytest.warns(UserWarning, match="(?i)render_mode='human' needs a display.*'agg'"):
        env = gym.make(ENV_ID, render_mode="human", **SHORT)
    assert env.unwrapped.render_mode == "rgb_array"
    env.reset(seed=0)
    frame = env.render()
    assert frame.shape == (480, 640, 3) and frame.dtype == np.uint8


def test_human_mode_shows_the_same_frame_in_a_window(monkeypatch):
    import matplotlib

    matplotlib.use("Agg")  # headless: the window's figure is drawn off screen,
    monkeypatch.setattr("envs.braking_env.display_backend", lambda: "tkagg")  # as if shown
    env = gym.make(ENV_ID, render_mode="human", **SHORT)
    env.reset(seed=0)
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", "FigureCanvasAgg is non-interactive")
        for _ in range(8):
            env.step(HALF)
        assert env.render() is None
        window = env.unwrapped._renderer.window
        twin = _env(**SHORT)
        twin.reset(seed=0)
        for _ in range(8):
            twin.step(HALF)
        assert np.array_equal(window.get_array(), twin.render())
    env.close()
    assert env.unwrapped._renderer.window is None


def test_vector_env_and_sb3_adapter_draw_the_single_envs_frames():
    """Car i of the native vector env (NEXT_STEP autoreset) and of the SB3 adapter
    (SAME_STEP) draws what a single env seeded S + i draws, through autoresets."""
    n, seed = 3, 5
    config = dict(theta=1.0, v0=(2.0, 3.5))  # stops of 60 to 130 steps
    venv = gym.make_vec(ENV_ID, num_envs=n, render_mode="rgb_array", **config)
    venv.reset(seed=seed)
    assert venv.metadata["render_fps"] == 200
    sb3 = make_sb3_vec_env(n, seed=seed, render_mode="rgb_array", render_cars=n, **config)
    sb3.reset()
    next_step, same_step = [_env(**config) for _ in range(n)], [_env(**config) for _ in range(n)]
    for i in range(n):
        next_step[i].reset(seed=seed + i)
        same_step[i].reset(seed=seed + i)
    ended, resets = [False] * n, 0
    for _ in range(300):
        venv.step(np.tile(HALF, (n, 1)))
        sb3.step(np.tile(HALF, (n, 1)))
        for i in range(n):
            if ended[i]:  # NEXT_STEP: this step only resets the car
                next_step[i].reset()
                ended[i] = False
            else:
                *_, te, tr, _ = next_step[i].step(HALF)
                ended[i] = te or tr
            *_, te, tr, _ = same_step[i].step(HALF)
            if te or tr:
                same_step[i].reset()
                resets += 1
    assert resets >= 2 * n
    frames = venv.render()
    assert isinstance(frames, Sequence) and len(frames) == n
    grid = sb3.render()
    assert grid.shape == (960, 1280, 3) and len(sb3.get_images()) == n
    for i in range(n):
        assert np.array_equal(frames[i], next_step[i].render())
        r, c = divmod(i, 2)
        assert np.array_equal(grid[480 * r:480 * (r + 1), 640 * c:640 * (c + 1)],
                              same_step[i].render())
    assert np.array_equal(frames[-1], frames[n - 1]) and len(frames[1:]) == n - 1
    venv.step(np.tile(HALF, (n, 1)))
    with pytest.raises(RuntimeError, match="earlier step"):
        frames[0]
    with pytest.raises(ValueError, match="render_mode"):
        gym.make_vec(ENV_ID, num_envs=2, render_mode="human")


def _video(path):
    frames, secs = imageio_ffmpeg.count_frames_and_secs(str(path))
    reader = imageio_ffmpeg.read_frames(str(path))
    meta = next(reader)
    first = next(reader)
    reader.close()
    return frames, secs, meta, np.frombuffer(first, np.uint8).reshape(480, 640, 3)


def test_a_video_of_every_step_lasts_as_long_as_the_stop(tmp_path):
    env = _env(**SHORT)
    env.reset(seed=0)
    fps = env.metadata["render_fps"]
    path = tmp_path / "stop.mp4"
    with Mp4Writer(path, fps) as writer:
        writer.write(env.render())
        done, steps = False, 0
        while not done:
            *_, te, tr, info = env.step(HALF)
            done, steps = te or tr, steps + 1
            writer.write(env.render())
    frames, secs, meta, first = _video(path)
    assert frames == steps + 1 == writer.frames
    assert meta["fps"] == fps and meta["size"] == FRAME_SIZE and meta["codec"] == "h264"
    assert abs(secs - steps / fps) <= 1.0 / fps + 1e-6  # the stop's length, to a frame
    assert abs(info["time"] - steps / fps) < 1.0 / fps
    env.reset(seed=0)
    assert np.abs(first.astype(int) - env.render()).mean() < 3  # lossy, but the frame


def test_an_encoder_failure_is_raised_by_close(tmp_path):
    writer = Mp4Writer(tmp_path / "odd.mp4", 25)
    for _ in range(5):
        writer.write(np.zeros((11, 11, 3), np.uint8))  # odd sides: no yuv420p
    with pytest.raises(RuntimeError, match="ffmpeg could not write .*odd.mp4"):
        writer.close()


def test_finish_returns_at_once_and_close_completes_the_file(tmp_path):
    path = tmp_path / "finished.mp4"
    writer = Mp4Writer(path, 20)
    frame = np.zeros((480, 640, 3), np.uint8)
    for _ in range(30):
        writer.write(frame)
    writer.finish()
    with pytest.raises(RuntimeError, match="finished; no frame may follow"):
        writer.write(frame)
    writer.close()
    assert _video(path)[0] == 30


def test_evaluate_videos_last_as_long_as_the_episodes(tmp_path):
    scenario = Scenario("short", "parameter_based", 1.0, 12.0)
    path = tmp_path / "short" / "slip_tracking.mp4"
    row, trace = run_episode("slip_tracking", scenario, 0, video=path)
    frames, secs, meta, _ = _video(path)
    steps = len(trace["time"]) - 1
    assert meta["fps"] == VIDEO_FPS == 20 and frames == steps // 10 + 1
    assert 0 < secs - steps * 0.005 <= 1 / 20 + 1e-6  # the episode's length, to a frame


def test_evaluate_completes_every_video_it_left_encoding(tmp_path):
    """``evaluate`` leaves each video's ffmpeg to finish while the next episode runs; on
    return every file is complete: the episode's length to a frame."""
    rows = evaluate(["slip_tracking", "full_pressure"], "quick", tmp_path, plots=False,
                    videos=True)
    for row in rows:
        frames, secs, _, _ = _video(tmp_path / "traces" / row["scenario"]
                                    / f"{row['policy']}.mp4")
        assert 0 < secs - row["stopping_time_s"] <= 1 / VIDEO_FPS + 1e-6
        assert frames == int(round(secs * VIDEO_FPS))


# The recorders of Gymnasium and SB3 import moviepy, which no release lets install beside
# the pillow that the project's stack has (tests skipped without it).


def test_gymnasium_record_video_writes_a_real_time_stop(tmp_path):
    pytest.importorskip("moviepy")
    from gymnasium.wrappers import RecordVideo

    env = RecordVideo(_env(**SHORT), str(tmp_path), episode_trigger=lambda k: True)
    env.reset(seed=0)
    controller = make_controller("slip_tracking", env)
    obs, done, steps = env.reset(seed=0)[0], False, 0
    while not done:
        obs, _, te, tr, _ = env.step(controller.predict(obs)[0])
        done, steps = te or tr, steps + 1
    env.close()
    frames, secs, meta, _ = _video(tmp_path / "rl-video-episode-1.mp4")
    assert meta["fps"] == 200 and frames in (steps, steps + 1)  # moviepy may drop the last
    assert abs(secs - steps / 200) <= 1 / 200 + 1e-6  # the stop's length, to a frame


def test_vector_recorders_write_car_0(tmp_path):
    pytest.importorskip("moviepy")
    from gymnasium.wrappers.vector import RecordVideo
    from stable_baselines3.common.vec_env import VecVideoRecorder

    venv = RecordVideo(gym.make_vec(ENV_ID, num_envs=4, render_mode="rgb_array", **SHORT),
                       str(tmp_path / "native"), record_first_only=True,
                       step_trigger=lambda k: k == 0, video_length=40)
    venv.reset(seed=0)
    for _ in range(45):
        venv.step(np.tile(HALF, (4, 1)))
    venv.close()
    sb3 = VecVideoRecorder(make_sb3_vec_env(4, seed=0, render_mode="rgb_array", **SHORT),
                           str(tmp_path / "sb3"), lambda k: k == 0, video_length=40)
    sb3.reset()
    for _ in range(45):
        sb3.step(np.tile(HALF, (4, 1)))
    sb3.close()
    for folder in ("native", "sb3"):
        (path,) = (tmp_path / folder).glob("*.mp4")
        frames, secs, meta, _ = _video(path)
        assert meta["fps"] == 200 and meta["size"] == FRAME_SIZE and frames >= 40
