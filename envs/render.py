"""Frames of a braking episode: the wheel, the car's progress, slip, mu against mu_hat
and the pressure, drawn with matplotlib's Agg canvas (works headless)."""

from __future__ import annotations

import math

import numpy as np

FRAME_SIZE = (640, 480)  # [px] width, height of an rgb_array frame


class EpisodeRenderer:
    """Keeps the history of one car's episode and draws it into an RGB array."""

    def __init__(self, lock_slip: float, p_max: float) -> None:
        import matplotlib

        matplotlib.use("Agg", force=False)
        from matplotlib.figure import Figure

        self.lock_slip = lock_slip
        self.p_max = p_max
        self.history: dict[str, list[float]] = {}
        self.wheel_angle = 0.0
        w, h = FRAME_SIZE
        self.figure = Figure(figsize=(w / 100, h / 100), dpi=100)
        self.window = None

    def reset(self) -> None:
        self.history = {k: [] for k in ("time", "slip", "mu", "mu_hat", "pressure")}
        self.wheel_angle = 0.0

    def record(self, info: dict, dt: float) -> None:
        """Append the state of ``info`` (an env info dict); advance the wheel's angle."""
        for key in self.history:
            self.history[key].append(info[key])
        self.wheel_angle -= info["omega"] * dt
        self.last = info

    def frame(self) -> np.ndarray:
        """The current frame, uint8 array of shape (480, 640, 3)."""
        from matplotlib.backends.backend_agg import FigureCanvasAgg

        fig = self.figure
        fig.clear()
        info = self.last
        grid = fig.add_gridspec(3, 2, width_ratios=(1.0, 1.6), hspace=0.6, wspace=0.3)
        ax = fig.add_subplot(grid[0:2, 0])
        self._draw_wheel(ax, info)
        ax = fig.add_subplot(grid[2, 0])
        ax.barh([0], [info["pressure"] / self.p_max], color="tab:red")
        ax.set_xlim(0, 1)
        ax.set_yticks([])
        ax.set_title(f"pressure {info['pressure']:.0f} psi", fontsize=9)
        t = self.history["time"]
        ax = fig.add_subplot(grid[0, 1])
        ax.plot(t, self.history["slip"], color="tab:blue")
        ax.axhline(self.lock_slip, color="k", ls=":", lw=1)
        ax.set_ylim(-0.05, 1.05)
        ax.set_title(f"slip {info['slip']:.3f}", fontsize=9)
        ax = fig.add_subplot(grid[1, 1])
        ax.plot(t, self.history["mu"], label="mu", color="k")
        ax.plot(t, self.history["mu_hat"], label="mu_hat", color="tab:orange", ls="--")
        ax.legend(fontsize=7, loc="lower right")
        ax.set_title(f"mu {info['mu']:.3f}  mu_hat {info['mu_hat']:.3f}", fontsize=9)
        ax = fig.add_subplot(grid[2, 1])
        ax.plot(t, self.history["pressure"], color="tab:red")
        ax.set_ylim(0, self.p_max)
        ax.set_xlabel("time [s]", fontsize=8)
        for a in fig.axes:
            a.tick_params(labelsize=7)
        canvas = FigureCanvasAgg(fig)
        canvas.draw()
        return np.asarray(canvas.buffer_rgba())[:, :, :3].copy()

    def _draw_wheel(self, ax, info: dict) -> None:
        from matplotlib.patches import Circle

        ax.set_aspect("equal")
        ax.set_xlim(-1.4, 1.4)
        ax.set_ylim(-1.5, 1.3)
        ax.axis("off")
        locked = info["locked"]
        ax.add_patch(Circle((0, 0), 1.0, fill=False, lw=3, color="tab:red" if locked else "k"))
        for k in range(3):
            a = self.wheel_angle + k * 2 * math.pi / 3
            ax.plot([0, math.cos(a)], [0, math.sin(a)], color="0.4", lw=2)
        ax.plot([-1.4, 1.4], [-1.0, -1.0], color="0.3", lw=2)
        ax.text(0, -1.35, f"v {info['v']:.1f} m/s   {info['distance']:.1f} m   "
                f"theta {info['theta']:.2g}", ha="center", fontsize=8)
        ax.set_title("LOCKED" if locked else f"t = {info['time']:.2f} s", fontsize=9,
                     color="tab:red" if locked else "k")

    def show(self) -> None:
        """Draw the frame in a pyplot window (``render_mode="human"``)."""
        import matplotlib.pyplot as plt

        image = self.frame()
        if self.window is None:
            plt.ion()
            _, ax = plt.subplots()
            ax.axis("off")
            self.window = ax.imshow(image)
        else:
            self.window.set_data(image)
        plt.pause(0.001)

    def close(self) -> None:
        if self.window is not None:
            import matplotlib.pyplot as plt

            plt.close(self.window.figure)
            self.window = None
