"""Frames of braking episodes and their videos.

A frame (``FRAME_SIZE``, RGB, uint8) shows one car: the wheel (its tyre red, and a LOCKED
badge, while the wheel is locked) on the road (coloured by surface, with marks that pass
as the car advances), the time, speed, distance and road (its name and theta), bars of
slip against the lock threshold, of mu against mu_hat and of the pressure, and a strip
chart of the last second of slip, mu and mu_hat.

Drawn straight into a numpy array, without a display: what never changes within a config
(panels, axes, labels, the lock threshold, the tyre in its two colours) is drawn once
with Pillow (matplotlib's image library) into two backgrounds, and so are the glyphs of
the numbers and the spokes at 72 angles; a frame is a copy of a background with the
state on top, rectangles and those blocks as array slices, the strip chart's curves by a
compiled (numba) kernel. The same frame can be drawn as I420 planes, what a video
encoder takes, sparing it the conversion from RGB.

Exports: ``FRAME_SIZE``; :class:`Renderer` (the histories of ``n`` cars, their frames, a
grid of them, a window for ``render_mode="human"``), used by the single env, the native
vector env and the SB3 adapter alike; :class:`CarFrames` (a vector env's frames, drawn
when indexed); :func:`render_metadata` (``render_fps`` from the config); :func:`tile`
(frames in a grid); :func:`surface` (a road's name and colour); :func:`to_yuv420`;
:class:`Mp4Writer` (H.264 mp4 through imageio-ffmpeg's bundled ffmpeg) and
:func:`frame_skip` (which frames make a real-time video at a given rate).
"""

from __future__ import annotations

import functools
import importlib.util
import math
import queue as _queue
import subprocess
import tempfile
import threading
import time
from collections.abc import Sequence
from pathlib import Path

import numba as nb
import numpy as np

from .control_period import (
    I_DISTANCE,
    I_LOCKED,
    I_MU,
    I_MU_HAT,
    I_OMEGA,
    I_PRESSURE,
    I_SLIP,
    I_THETA,
    I_TIME,
    I_V,
)

FRAME_SIZE = (640, 480)  # [px] width, height of a frame
HISTORY_S = 1.0  # [s] time span of the strip chart
SPOKE_SLOWDOWN = 8.0  # the spokes turn at 1/8 of the wheel's rate (see Renderer)
MU_RANGE = 1.25  # top of the mu and mu_hat bars and chart
PX_PER_M = 12.0  # [px] road marks' travel per metre
HUMAN_FPS = 50  # window updates per second of episode time in render_mode="human"
SURFACES = ((1.0, "dry", (120, 120, 120)), (2.5, "wet", (70, 105, 160)),
            (4.0, "icy", (165, 210, 230)))  # theta, name, road colour (envs.road)

_TRACE_ROWS = np.array([I_SLIP, I_MU, I_MU_HAT])
_WHITE, _BLACK, _GREY, _LIGHT = (255, 255, 255), (20, 20, 20), (110, 110, 110), (225, 225, 225)
_BLUE, _ORANGE, _RED = (31, 119, 180), (255, 127, 14), (214, 39, 40)
_TRACE_COLOURS = (_BLUE, _BLACK, _ORANGE)  # slip, mu, mu_hat

# Layout [px]: boxes are (left, top, right, bottom).
_WHEEL_BOX, _READ_BOX, _CHART_BOX = (8, 34, 252, 292), (260, 34, 632, 292), (8, 300, 632, 472)
_WHEEL_C, _TYRE_R, _RIM_R, _HUB_R = (130, 150), 84, 56, 10
_ROAD = (_WHEEL_BOX[0] + 2, _WHEEL_C[1] + _TYRE_R, _WHEEL_BOX[2] - 2, _WHEEL_C[1] + _TYRE_R + 12)
_BAR_X = (400, 620)  # the bars' left and right ends
_BAR_ROWS = {"slip": 70, "mu": 130, "mu_hat": 170, "pressure": 240}  # the bars' tops
_BAR_H = 18
_PLOT_X = (56, 624)  # strip chart: the plots' x range
_PLOTS = {"slip": (322, 386, 1.0), "mu": (394, 456, MU_RANGE)}  # top, bottom, y max
_TRACE_PLOTS = np.array([_PLOTS[k] for k in ("slip", "mu", "mu")], float).T[:, :, None]


def surface(theta: float) -> tuple[str, tuple[int, int, int]]:
    """The road's name and colour: ``dry``, ``wet`` or ``icy`` at theta 1, 2.5 or 4 (within
    0.05), else ``theta <value>`` and the colour of the nearest of them."""
    t, name, colour = min(SURFACES, key=lambda s: abs(theta - s[0]))
    return (name if abs(theta - t) <= 0.05 else f"theta {theta:.3g}"), colour


def _font(size: int, mono: bool = False, bold: bool = False):
    import matplotlib
    from PIL import ImageFont

    name = "DejaVuSans" + ("Mono" if mono else "") + ("-Bold" if bold else "") + ".ttf"
    return ImageFont.truetype(str(Path(matplotlib.get_data_path(), "fonts", "ttf", name)), size)


class _Glyphs:
    """A monospaced font's printable ASCII glyphs, rendered once by Pillow into cells of
    one width (its widest glyph's), pre-blended on white per colour: a string on white
    is its cells side by side."""

    def __init__(self, font) -> None:
        from PIL import Image, ImageDraw

        ascent, descent = font.getmetrics()
        chars = [chr(code) for code in range(32, 127)]
        self.width = max(int(math.ceil(font.getbbox(c)[2])) for c in chars)
        self.height = ascent + descent
        pad = (self.width - font.getlength("0")) / 2
        self._alpha = {}
        for c in chars:
            im = Image.new("L", (self.width, self.height))
            ImageDraw.Draw(im).text((pad, 0), c, fill=255, font=font)
            self._alpha[c] = np.asarray(im, dtype=np.float32)[:, :, None] / 255.0
        self._cells: dict[tuple, dict[str, np.ndarray]] = {}
        self._patches: dict[tuple, np.ndarray] = {}

    def patch(self, text: str, colour: tuple, yuv: bool = False) -> np.ndarray:
        """``text`` in ``colour`` on white, uint8 (height, width * len(text), 3), or its
        luma plane (``yuv``; for grey text, whose chroma is white's)."""
        patch = self._patches.get((text, colour, yuv))
        if patch is None:
            cells = self._cells.get((colour, yuv))
            if cells is None:
                white, c = np.float32(255.0), np.asarray(colour, np.float32)
                cells = {k: np.rint(white + (c - white) * a).astype(np.uint8)
                         for k, a in self._alpha.items()}
                if yuv:
                    cells = {k: to_yuv420(cell, chroma=False)[0] for k, cell in cells.items()}
                self._cells[colour, yuv] = cells
            patch = np.concatenate([cells.get(ch, cells["?"]) for ch in text], axis=1)
            if len(self._patches) >= 4096:  # numbers change from frame to frame
                self._patches.clear()
            self._patches[text, colour, yuv] = patch
        return patch


_BT601 = np.array([[65.481, 128.553, 24.966], [-37.797, -74.203, 112.0],
                   [112.0, -93.786, -18.214]], np.float32).T / 255.0
_YUV_OFFSET = np.array([16.0, 128.0, 128.0], np.float32)


def to_yuv420(rgb: np.ndarray, chroma: bool = True) -> tuple[np.ndarray, ...]:
    """``rgb`` (h, w, 3, uint8) as the Y, U and V planes (uint8) of BT.601 limited-range
    4:2:0 video, chroma averaged over 2 x 2 pixels (what ffmpeg makes of ``rgb24`` for
    ``yuv420p``; even sides needed with ``chroma``), or the Y plane alone."""
    f = rgb.astype(np.float32) @ _BT601 + _YUV_OFFSET
    y = np.rint(f[..., 0]).astype(np.uint8)
    if not chroma:
        return (y,)
    h, w = rgb.shape[:2]
    c = np.rint(f[..., 1:].reshape(h // 2, 2, w // 2, 2, 2).mean(axis=(1, 3))).astype(np.uint8)
    return y, c[..., 0], c[..., 1]


class _RGBCanvas:
    """A frame being drawn: an RGB array (H, W, 3)."""

    yuv = False

    def __init__(self, background: np.ndarray) -> None:
        self.image = background.copy()

    def fill(self, x0: int, y0: int, x1: int, y1: int, colour) -> None:
        self.image[y0:y1, x0:x1] = colour

    def block(self, x: int, y: int, block) -> None:
        """A prepared block (an RGB array) with its top-left corner at ``(x, y)``."""
        self.image[y:y + block.shape[0], x:x + block.shape[1]] = block

    def traces(self, x_first: float, x_step: float, ys: np.ndarray, colours) -> None:
        """The curves of :func:`_traces_rgb`, ``colours[k]`` each."""
        _traces_rgb(self.image, x_first, x_step, ys, np.asarray(colours, np.uint8))


class _YUVCanvas:
    """A frame being drawn as I420 (yuv420p) planes in one flat buffer: Y (H x W), then
    U and V (H/2 x W/2). Blocks are (Y, U, V) triples placed at even coordinates, or a
    lone Y plane (grey on white); colours are converted by :func:`to_yuv420`."""

    yuv = True

    def __init__(self, background: np.ndarray) -> None:
        self.image = background.copy()
        w, h = FRAME_SIZE
        self.y = self.image[:h * w].reshape(h, w)
        self.u = self.image[h * w:h * w * 5 // 4].reshape(h // 2, w // 2)
        self.v = self.image[h * w * 5 // 4:].reshape(h // 2, w // 2)

    def fill(self, x0: int, y0: int, x1: int, y1: int, colour) -> None:
        y, u, v = _yuv(colour)
        self.y[y0:y1, x0:x1] = y
        self.u[y0 // 2:(y1 + 1) // 2, x0 // 2:(x1 + 1) // 2] = u
        self.v[y0 // 2:(y1 + 1) // 2, x0 // 2:(x1 + 1) // 2] = v

    def block(self, x: int, y: int, block) -> None:
        planes = block if isinstance(block, tuple) else (block,)
        for k, plane in enumerate(planes):
            target, sx, sy = ((self.y, x, y) if k == 0 else
                              ((self.u, self.v)[k - 1], x // 2, y // 2))
            target[sy:sy + plane.shape[0], sx:sx + plane.shape[1]] = plane

    def traces(self, x_first: float, x_step: float, ys: np.ndarray, colours) -> None:
        _traces_yuv(self.y, self.u, self.v, x_first, x_step, ys,
                    np.array([_yuv(c) for c in colours], np.uint8))


@functools.cache
def _yuv(colour: tuple) -> tuple[int, int, int]:
    """The Y, U and V of an RGB colour (:func:`to_yuv420`)."""
    f = np.asarray(colour, np.float32) @ _BT601 + _YUV_OFFSET
    return tuple(int(c) for c in np.rint(f))


def _yuv_frame(rgb: np.ndarray) -> np.ndarray:
    """An RGB frame as one flat I420 buffer (:class:`_YUVCanvas`)."""
    return np.concatenate([p.ravel() for p in to_yuv420(rgb)])


@nb.njit(cache=True, nogil=True)
def _runs(ys, k, x_first, x_step, c):
    """The pixel run of curve ``k`` in column ``c`` (rows ``lo`` to ``hi``): from the
    curve's height there to its height in the next column, a pixel longer at both ends
    (about two pixels thick). The curve passes through ``(x_first + j * x_step,
    ys[k, j])``, linearly between."""
    a, b = _height(ys, k, x_first, x_step, c), _height(ys, k, x_first, x_step, c + 1)
    return round(min(a, b)) - 1, round(max(a, b)) + 1


@nb.njit(cache=True, nogil=True, inline="always")
def _height(ys, k, x_first, x_step, x):
    """Curve ``k`` of :func:`_runs` at column ``x``, clamped to its ends."""
    t = min(max((x - x_first) / x_step, 0.0), ys.shape[1] - 1.0)
    j = min(int(t), ys.shape[1] - 2)
    return ys[k, j] + (t - j) * (ys[k, j + 1] - ys[k, j])


@nb.njit(cache=True, nogil=True)
def _traces_rgb(img, x_first, x_step, ys, colours):
    """Curves ``k`` of :func:`_runs` in ``colours[k]`` into the RGB ``img``, column by
    column over the curves' x range; the heights must lie a pixel inside ``img``."""
    c0, c1 = int(math.ceil(x_first)), int(x_first + x_step * (ys.shape[1] - 1))
    for k in range(ys.shape[0]):
        for c in range(c0, c1):
            lo, hi = _runs(ys, k, x_first, x_step, c)
            for r in range(lo, hi + 1):
                for ch in range(3):
                    img[r, c, ch] = colours[k, ch]


@nb.njit(cache=True, nogil=True)
def _traces_yuv(y, u, v, x_first, x_step, ys, colours):
    """:func:`_traces_rgb` into I420 planes, ``colours[k]`` (Y, U, V); a pixel's chroma
    is its 2 x 2 block's."""
    c0, c1 = int(math.ceil(x_first)), int(x_first + x_step * (ys.shape[1] - 1))
    for k in range(ys.shape[0]):
        for c in range(c0, c1):
            lo, hi = _runs(ys, k, x_first, x_step, c)
            for r in range(lo, hi + 1):
                y[r, c] = colours[k, 0]
                u[r // 2, c // 2] = colours[k, 1]
                v[r // 2, c // 2] = colours[k, 2]


_MARK_STEP = 40  # [px] from a road mark to the next


@functools.cache
def _road(colour: tuple, yuv: bool) -> np.ndarray | tuple[np.ndarray, ...]:
    """The road strip in ``colour`` with its marks, a mark step longer than the road (a
    frame shows it from an offset that grows with the distance travelled); RGB or, with
    ``yuv``, its (Y, U, V) planes."""
    left, top, right, bottom = _ROAD
    strip = np.empty((bottom - top, right - left + _MARK_STEP, 3), np.uint8)
    strip[:] = colour
    for x in range(0, strip.shape[1], _MARK_STEP):
        strip[5:7, x:x + 18] = _WHITE
    return to_yuv420(strip) if yuv else strip


_SPOKE_STEP = 2 * math.pi / 5 / 72  # [rad] the spokes' angles: 72 steps of their symmetry


@functools.cache
def _spoke_sprites() -> tuple[list[np.ndarray], np.ndarray]:
    """The wheel inside its rim (five spokes, the hub) at each angle ``k * _SPOKE_STEP``
    (drawn 4 x larger and reduced: smooth edges), and the disk where they are drawn."""
    from PIL import Image, ImageDraw

    h, big = _RIM_R - 4, 4
    size = 2 * h + 1
    c = big * (h + 0.5)
    sprites = []
    for k in range(72):
        im = Image.new("RGB", (size * big, size * big), _WHITE)
        d = ImageDraw.Draw(im)
        for j in range(5):
            a = k * _SPOKE_STEP + j * 2 * math.pi / 5
            d.line((c, c, c + big * _RIM_R * math.cos(a), c - big * _RIM_R * math.sin(a)),
                   fill=_GREY, width=5 * big)
        r = big * _HUB_R
        d.ellipse((c - r, c - r, c + r, c + r), fill=_GREY)
        sprites.append(np.asarray(im.resize((size, size), Image.Resampling.BOX)))
    yy, xx = np.mgrid[-h:h + 1, -h:h + 1]
    return sprites, (xx**2 + yy**2 <= h * h)[:, :, None]


class _Artist:
    """Draws frames under one config: two backgrounds once (wheel rolling, wheel locked),
    the state on a copy of one of them per frame."""

    def __init__(self, lock_slip: float, p_max: float, title: str) -> None:
        self.lock_slip, self.p_max = lock_slip, p_max
        self.mono = _Glyphs(_font(15, mono=True))
        rgb = [self._background(locked, title) for locked in (False, True)]
        sprites, disk = _spoke_sprites()
        h = sprites[0].shape[0] // 2
        (cx, cy), n = _WHEEL_C, 2 * h + 2  # YUV sprites: even sides (one more row, column)
        spokes = [[bg[cy - h:cy - h + n, cx - h:cx - h + n].copy() for _ in sprites] for bg in rgb]
        for bg_spokes in spokes:
            for block, sprite in zip(bg_spokes, sprites, strict=True):
                np.copyto(block[:-1, :-1], sprite, where=disk)
        self.corner = (cx - h, cy - h)  # even: the chroma planes' grid
        # [yuv][locked]: backgrounds and spoke sprites of both kinds of frame
        self.backgrounds = [rgb, [_yuv_frame(bg) for bg in rgb]]
        self.spokes = [[[b[:-1, :-1] for b in bs] for bs in spokes],
                       [[to_yuv420(b) for b in bs] for bs in spokes]]

    def _background(self, locked: bool, title: str) -> np.ndarray:
        from PIL import Image, ImageDraw

        small, font, bold = _font(11), _font(14), _font(15, bold=True)
        bg = Image.new("RGB", FRAME_SIZE, _WHITE)
        d = ImageDraw.Draw(bg)
        for box in (_WHEEL_BOX, _READ_BOX, _CHART_BOX):
            d.rectangle(box, outline=_LIGHT, width=2)
        d.text((10, 8), title, fill=_GREY, font=font)
        if locked:
            d.rectangle((548, 6, 632, 28), fill=_RED)
            d.text((590, 17), "LOCKED", fill=_WHITE, font=bold, anchor="mm")
        (cx, cy), R, big = _WHEEL_C, _TYRE_R, 4  # tyre and rim drawn 4 x larger, reduced
        wheel = Image.new("RGB", (big * (2 * R + 1),) * 2, _WHITE)
        w = ImageDraw.Draw(wheel)
        for r, width, colour in ((R, 16, _RED if locked else _BLACK), (_RIM_R, 4, _GREY)):
            c0, c1 = big * (R - r), big * (R + r + 1)
            w.ellipse((c0, c0, c1, c1), outline=colour, width=big * width)
        bg.paste(wheel.resize((2 * R + 1,) * 2, Image.Resampling.BOX), (cx - R, cy - R))
        colours = {"slip": _BLUE, "mu": _BLACK, "mu_hat": _ORANGE, "pressure": _RED}
        for key, top in _BAR_ROWS.items():
            d.text((272, top), key, fill=colours[key], font=font)
            d.rectangle((_BAR_X[0], top, _BAR_X[1], top + _BAR_H), outline=_GREY)
        d.text((272, 42), "state", fill=_GREY, font=small)
        d.text((272, 102), f"friction (bars to {MU_RANGE:g})", fill=_GREY, font=small)
        d.text((272, 212), f"brake pressure [psi] (bar to p_max = {self.p_max:g})",
               fill=_GREY, font=small)
        x, top = self._bar_x(self.lock_slip, 1.0), _BAR_ROWS["slip"]
        d.line((x, top - 6, x, top + _BAR_H + 6), fill=_RED, width=2)
        d.text((x, top + _BAR_H + 6), f"lock {self.lock_slip:g}", fill=_RED, font=small,
               anchor="ma")
        d.text((16, 304), f"last {HISTORY_S:g} s", fill=_GREY, font=small)
        for k, (name, c) in enumerate(zip(("slip", "mu", "mu_hat"), _TRACE_COLOURS,
                                          strict=True)):
            lx = 300 + 95 * k
            d.line((lx, 311, lx + 22, 311), fill=c, width=2)
            d.text((lx + 27, 304), name, fill=c, font=small)
        x0, x1 = _PLOT_X
        for top, bottom, ymax in _PLOTS.values():
            d.rectangle((x0, top, x1, bottom), outline=_LIGHT)
            for k in range(1, 4):
                x = x0 + (x1 - x0) * k / 4
                d.line((x, top, x, bottom), fill=_LIGHT)
            for y in (0.0, 0.5, 1.0):
                py = float(self._plot_y(y, top, bottom, ymax))
                d.line((x0 - 4, py, x0, py), fill=_GREY)
                d.text((x0 - 8, py), f"{y:g}", fill=_GREY, font=small, anchor="rm")
        top, bottom, ymax = _PLOTS["slip"]
        py = float(self._plot_y(self.lock_slip, top, bottom, ymax))
        for x in range(x0, x1, 10):
            d.line((x, py, x + 5, py), fill=_RED)
        for k, label in ((0, f"-{HISTORY_S:g} s"), (2, f"-{HISTORY_S / 2:g} s"), (4, "now")):
            d.text((x0 + (x1 - x0) * k / 4, 459), label, fill=_GREY, font=small,
                   anchor=("la", "ma", "ra")[k // 2])
        return np.array(bg)

    @staticmethod
    def _bar_x(value: float, vmax: float) -> int:
        return int(round(_BAR_X[0] + (_BAR_X[1] - _BAR_X[0]) * min(max(value / vmax, 0.0), 1.0)))

    @staticmethod
    def _plot_y(value, top: int, bottom: int, ymax: float):
        return bottom - (bottom - top) * np.clip(np.asarray(value) / ymax, 0.0, 1.0)

    def draw(self, s: list, trace: np.ndarray, angle: float, dt: float,
             yuv: bool = False) -> np.ndarray:
        """The frame of state ``s`` (a car's column of ``info_values``), with ``trace``
        (rows slip, mu, mu_hat; one column per ``dt``, the newest last) and the spokes at
        ``angle`` [rad]: RGB (480, 640, 3), or with ``yuv`` a flat I420 buffer."""
        locked = s[I_LOCKED] > 0.5
        canvas = (_YUVCanvas if yuv else _RGBCanvas)(self.backgrounds[yuv][locked])
        self._text(canvas, 250, 8, f"t {s[I_TIME]:6.2f} s")
        name, colour = surface(s[I_THETA])
        left, top, right, _ = _ROAD
        offset, w = int(s[I_DISTANCE] * PX_PER_M) % _MARK_STEP, right - left
        strip = _road(colour, yuv)
        canvas.block(left, top, tuple(p[:, offset // k:(offset + w) // k]
                                      for p, k in zip(strip, (1, 2, 2), strict=True))
                     if yuv else strip[:, offset:offset + w])
        spokes = self.spokes[yuv][locked]
        canvas.block(*self.corner, spokes[int(round(angle / _SPOKE_STEP)) % len(spokes)])
        self._text(canvas, 16, 252, f"v {s[I_V]:5.1f} m/s")
        self._text(canvas, 140, 252, f"x {s[I_DISTANCE]:5.1f} m")
        self._text(canvas, 16, 271, f"road {name}" if name.startswith("theta") else
                   f"road {name} (theta {s[I_THETA]:.3g})")
        bars = (("slip", s[I_SLIP], 1.0, _RED if locked else _BLUE, f"{s[I_SLIP]:6.3f}"),
                ("mu", s[I_MU], MU_RANGE, _BLACK, f"{s[I_MU]:6.3f}"),
                ("mu_hat", s[I_MU_HAT], MU_RANGE, _ORANGE, f"{s[I_MU_HAT]:6.3f}"),
                ("pressure", s[I_PRESSURE], self.p_max, _RED, f"{s[I_PRESSURE]:6.0f}"))
        for key, value, vmax, colour, text in bars:
            top = _BAR_ROWS[key]
            canvas.fill(_BAR_X[0] + 2, top + 2, self._bar_x(value, vmax) - 1, top + _BAR_H - 1,
                        colour)
            self._text(canvas, 338, top + 1, text)
        n = trace.shape[1]
        if n > 1:
            x0, x1 = _PLOT_X
            step = (x1 - x0) * dt / HISTORY_S  # [px] per sample
            top, bottom, ymax = _TRACE_PLOTS
            ys = bottom - (bottom - top) * np.minimum(np.maximum(trace / ymax, 0.0), 1.0)
            canvas.traces(x1 - step * (n - 1), step, ys, _TRACE_COLOURS)
        return canvas.image

    def _text(self, canvas, x: int, y: int, text: str) -> None:
        """Black ``text`` with its top-left corner at ``(x, y)``, on white."""
        canvas.block(x, y, self.mono.patch(text, _BLACK, canvas.yuv))


@functools.lru_cache(maxsize=8)
def _artist(lock_slip: float, p_max: float, title: str) -> _Artist:
    """The artist of a config, kept: an evaluation makes an env per episode."""
    return _Artist(lock_slip, p_max, title)


def tile(frames: list[np.ndarray], cols: int | None = None) -> np.ndarray:
    """Frames of one shape in a grid, row by row (``cols`` per row, by default the
    smallest number that makes the grid about square); unused cells black."""
    n = len(frames)
    if n == 1:
        return frames[0]
    cols = cols or math.ceil(math.sqrt(n))
    rows = math.ceil(n / cols)
    h, w, c = frames[0].shape
    out = np.zeros((rows * h, cols * w, c), dtype=np.uint8)
    for k, f in enumerate(frames):
        r, q = divmod(k, cols)
        out[r * h:(r + 1) * h, q * w:(q + 1) * w] = f
    return out


def render_metadata(metadata: dict, config: dict) -> dict:
    """``metadata`` with ``render_fps = 1/control_dt``: one frame per control period, so
    that a video of every step's frame plays in real time (an int where it is one)."""
    fps = 1.0 / config["control_dt"]
    return {**metadata, "render_fps": round(fps) if abs(fps - round(fps)) < 1e-6 * fps else fps}


class Renderer:
    """The last :data:`HISTORY_S` of ``n`` cars, recorded from ``info_values`` (the
    ``BrakingBatch`` read-out, shape ``(N_INFO, n)``) after every reset and step, and
    their frames.

    The front-ends call :meth:`restart` for the cars whose episode starts, then
    :meth:`record` once per reset or step; :meth:`frame` draws a car. Recording costs a
    few microseconds a step; drawing happens only in :meth:`frame`.

    The spokes turn at ``1/SPOKE_SLOWDOWN`` of the wheel's true rate: a wheel at 40 m/s
    turns about 20 times a second, faster than a video can show (its five spokes would
    seem to stand or turn backwards). They stand still when the wheel locks."""

    def __init__(self, config: dict, n: int = 1) -> None:
        self.n = n
        self.window = None
        self._artist = None
        self._key = None
        self._shown_at = None
        self.reconfigure(config)

    def reconfigure(self, config: dict) -> None:
        """Adopt a config (its lock threshold, p_max, control period and friction model's
        name); restarts every car's history."""
        self.dt = config["control_dt"]
        key = (config["lock_slip"], config["p_max"], config["friction_model"].name)
        if key != self._key:
            self._key, self._artist = key, None  # drawn again at the next frame
        length = max(2, int(round(HISTORY_S / self.dt)) + 1)
        if getattr(self, "_buffer", None) is None or len(self._buffer) != length:
            self._buffer = np.zeros((length, 3, self.n))
        self._start = np.zeros(self.n, dtype=np.int64)  # step of each car's first sample
        self._angle = np.zeros(self.n)
        self._step = 0
        self._last = None
        self.version = getattr(self, "version", 0) + 1

    def restart(self, cars) -> None:
        """Start new histories for ``cars`` (indices) at the next :meth:`record`."""
        self._start[cars] = self._step
        self._angle[cars] = 0.0

    def record(self, info_values: np.ndarray) -> None:
        """Append every car's slip, mu and mu_hat; turn its spokes by ``omega*dt``."""
        self._buffer[self._step % len(self._buffer)] = info_values[_TRACE_ROWS]
        self._angle -= info_values[I_OMEGA] * (self.dt / SPOKE_SLOWDOWN)
        self._step += 1
        self._last = info_values
        self.version += 1

    def frame(self, i: int = 0, yuv: bool = False) -> np.ndarray:
        """Car ``i``'s frame (uint8, shape (480, 640, 3), a new array each call); with
        ``yuv`` the same frame as one flat I420 (yuv420p) buffer: Y (480 x 640), then U
        and V (240 x 320), what an H.264 encoder takes (:class:`Mp4Writer`), without the
        conversion from RGB."""
        if self._last is None:
            raise RuntimeError("render() before reset(): nothing to draw yet")
        if self._artist is None:
            self._artist = _artist(*self._key)
        end = self._step
        length = len(self._buffer)
        index = np.arange(max(int(self._start[i]), end - length), end) % length
        return self._artist.draw(self._last[:, i].tolist(), self._buffer[index, :, i].T,
                                 float(self._angle[i]), self.dt, yuv)

    def grid(self, cars: int) -> np.ndarray:
        """The frames of the first ``cars`` cars, tiled (:func:`tile`)."""
        return tile([self.frame(i) for i in range(min(cars, self.n))])

    def show(self, frame: np.ndarray, every: int) -> None:
        """``frame`` in a matplotlib window (``render_mode="human"``), shown every
        ``every`` control periods: waits until that much time has passed since the last
        frame shown, so that the episode plays in real time at most."""
        import matplotlib.pyplot as plt

        if self.window is None or not plt.fignum_exists(self.window.figure.number):
            plt.ion()
            fig = plt.figure(figsize=(FRAME_SIZE[0] / 100, FRAME_SIZE[1] / 100), dpi=100)
            ax = fig.add_axes((0, 0, 1, 1))
            ax.axis("off")
            self.window = ax.imshow(frame)
        else:
            self.window.set_data(frame)
        wait = every * self.dt
        if self._shown_at is not None:
            wait -= time.perf_counter() - self._shown_at
        plt.pause(max(wait, 0.001))
        self._shown_at = time.perf_counter()

    def close(self) -> None:
        if self.window is not None:
            import matplotlib.pyplot as plt

            plt.close(self.window.figure)
            self.window = None


class CarFrames(Sequence):
    """The frames of a :class:`Renderer`'s cars at one step: a sequence of ``n`` frames,
    each drawn when first indexed. Index it before the env steps again (after that it
    raises ``RuntimeError``: its cars have moved on)."""

    def __init__(self, renderer: Renderer) -> None:
        self._renderer = renderer
        self._version = renderer.version
        self._frames: dict[int, np.ndarray] = {}

    def __len__(self) -> int:
        return self._renderer.n

    def __getitem__(self, i):
        if isinstance(i, slice):
            return [self[k] for k in range(*i.indices(len(self)))]
        i = range(len(self))[i]  # negative indices; IndexError past the end
        if self._renderer.version != self._version:
            raise RuntimeError("these frames are of an earlier step: index render()'s "
                               "result before the env steps or resets again")
        if i not in self._frames:
            self._frames[i] = self._renderer.frame(i)
        return self._frames[i]


def display_backend() -> str | None:
    """The name of matplotlib's backend when it can show a window (``render_mode="human"``),
    else None (no display: matplotlib falls back to a file backend such as Agg)."""
    import matplotlib.pyplot as plt

    backend = plt.get_backend()
    try:
        from matplotlib.backends import BackendFilter, backend_registry

        names = backend_registry.list_builtin(BackendFilter.INTERACTIVE)
    except ImportError:  # matplotlib < 3.9
        from matplotlib.rcsetup import interactive_bk as names
    return backend if backend.lower() in {b.lower() for b in names} else None


def frame_skip(render_fps: float, fps: float) -> int:
    """Every how many frames at ``render_fps`` a video at about ``fps`` keeps (at least
    1); its true rate, ``render_fps / frame_skip``, plays the frames in real time."""
    return max(1, int(round(render_fps / fps)))


def _widen_pipe(pipe) -> None:
    """A frame's room in ``pipe`` (Linux: 1 MiB, the default most a user may set), so
    that writing a frame takes one system call; elsewhere, or if refused, as it is."""
    try:
        import fcntl

        fcntl.fcntl(pipe.fileno(), fcntl.F_SETPIPE_SZ, 1 << 20)
    except (ImportError, AttributeError, OSError):
        pass


class Mp4Writer:
    """An H.264 mp4 (yuv420p, what browsers and players take), written through the ffmpeg
    binary that the ``imageio-ffmpeg`` package ships. Frames: RGB arrays (uint8, all of
    one shape, even sides), or with ``yuv=True`` flat I420 buffers of ``size``
    (``Renderer.frame(i, yuv=True)``, which spare ffmpeg the conversion, most of its
    work). ``fps`` may be fractional.

    :meth:`write` hands the frame to a thread that feeds ffmpeg (one encoding thread, in
    its own process), so that drawing and encoding overlap; up to ``queue`` frames wait
    there before ``write`` blocks. :meth:`finish` ends the stream and returns at once;
    :meth:`close` waits until the file is complete, and raises ``RuntimeError`` with
    ffmpeg's message if ffmpeg failed. Use as a context manager or call :meth:`close`."""

    def __init__(self, path, fps: float, yuv: bool = False, size: tuple = FRAME_SIZE,
                 preset: str = "ultrafast", queue: int = 128) -> None:
        if importlib.util.find_spec("imageio_ffmpeg") is None:
            raise ImportError("Mp4Writer needs imageio-ffmpeg (its ffmpeg binary): "
                              "pip install 'abs-smo-gym[rl]' or pip install imageio-ffmpeg")
        self.path = Path(path)
        self.fps = fps
        self.yuv, self.size = yuv, size
        self.preset = preset
        self.frames = 0
        self._queue = _queue.Queue(maxsize=queue)
        self._thread = None
        self._finished = False
        self._error: BaseException | None = None

    def write(self, frame: np.ndarray) -> None:
        if self._error is not None:
            raise self._error
        if self._finished:
            raise RuntimeError(f"Mp4Writer: {self.path} is finished; no frame may follow")
        frame = np.ascontiguousarray(frame, dtype=np.uint8)
        if self._thread is None:
            size = self.size if self.yuv else frame.shape[1::-1]
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self._thread = threading.Thread(target=self._feed, args=(size,), daemon=True)
            self._thread.start()
        self._queue.put(frame)
        self.frames += 1

    def _feed(self, size) -> None:
        import imageio_ffmpeg

        w, h = size
        cmd = [imageio_ffmpeg.get_ffmpeg_exe(), "-y", "-loglevel", "error", "-f", "rawvideo",
               "-pix_fmt", "yuv420p" if self.yuv else "rgb24", "-s", f"{w}x{h}",
               "-r", repr(float(self.fps)), "-i", "-", "-an", "-c:v", "libx264",
               "-preset", self.preset, "-crf", "23", "-threads", "1", "-pix_fmt", "yuv420p",
               str(self.path)]
        log = tempfile.TemporaryFile()  # not a pipe: ffmpeg never waits for us to read it
        ffmpeg = None
        try:
            ffmpeg = subprocess.Popen(cmd, stdin=subprocess.PIPE, stderr=log)
            _widen_pipe(ffmpeg.stdin)
            while (frame := self._queue.get()) is not None:
                ffmpeg.stdin.write(frame)
        except BaseException as err:  # re-raised by write and close (or ffmpeg's, below)
            self._error = err
            while self._queue.get() is not None:  # unblock write() until close()
                pass
        finally:
            if ffmpeg is not None:
                try:
                    ffmpeg.stdin.close()
                except BrokenPipeError:
                    pass
                if ffmpeg.wait() != 0:
                    log.seek(0)
                    message = log.read().decode(errors="replace").strip()[-500:]
                    self._error = RuntimeError(f"ffmpeg could not write {self.path} "
                                               f"(exit {ffmpeg.returncode}): {message}")
            log.close()

    def finish(self) -> None:
        """End the stream without waiting: ffmpeg completes the file in the background
        (:meth:`close` waits for it and raises its error). No frame may follow."""
        if self._thread is not None and not self._finished:
            self._queue.put(None)
            self._finished = True

    def close(self) -> None:
        self.finish()
        if self._thread is not None:
            self._thread.join()
            self._thread = None
        if self._error is not None:
            raise self._error

    def __enter__(self) -> Mp4Writer:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
