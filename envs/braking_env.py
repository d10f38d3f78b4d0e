"""``QuarterCarBraking-v0``: anti-lock braking of a quarter-car, with the friction and the
vehicle speed estimated by a sliding-mode observer from the wheel speed alone."""

from __future__ import annotations

import gymnasium as gym
import numpy as np

from .actions import action_space, action_value
from .batch import BrakingBatch, EpisodeReadout, observation_space
from .config import default_config, episode_config, resolve_config
from .render import HUMAN_FPS, Renderer, display_backend, frame_skip, render_metadata


class QuarterCarBrakingEnv(EpisodeReadout, gym.Env):
    """Brake a quarter-car to a stop as short as possible without locking the wheel.

    ## Description
    A quarter-vehicle braking plant (wheel and vehicle, docs/model.md section 2) on a road of
    friction parameter ``theta`` (1 dry, 2.5 wet, 4 icy) under a chosen tyre/road model;
    the surface models (``burckhardt``, ``magic_formula``; docs/model.md 9) also take a named
    road ``surface`` (``"snow"``), which may change along the road.
    The agent commands the brake pressure every ``control_dt``; the physics runs in
    ``physics_dt`` sub-steps in a compiled core. As in a real car only the wheel speed is
    measured: the sliding-mode observer of Patel, Edwards and Spurgeon (2007) runs inside
    the core and its estimates ``mu_hat`` and ``v_hat`` are what the agent sees of the
    road and of the vehicle speed.

    ## Action Space
    By ``action_mode`` (:mod:`envs.actions`, where each mode's space and map are defined):

    * ``"pressure"`` (default): ``Box(-1, 1, (1,), float32)``, the commanded pressure
      ``(a + 1)/2 * p_max`` [psi];
    * ``"pressure_rate"``: ``Box(-1, 1, (1,), float32)``, the command
      ``clip(P_applied + max_pressure_step * p_max * u, 0, p_max)``;
    * ``"valve"``: ``Discrete(3)``, an ABS 3/3 valve: 0 dump, 1 hold, 2 build, the
      pressure moving at the modulator's rates (needs ``actuator="hydraulic"``).

    In the Box modes ``step`` takes the one number as an array of shape ``(1,)`` (what
    ``action_space.sample()`` and SB3's ``predict`` give), a 1-element list or tuple, or a
    bare scalar (a Python or NumPy int or float, or a 0-d array). Values outside [-1, 1]
    are clipped. Anything else raises ``ValueError`` naming the action: NaN or infinity,
    other shapes (``(1, 1)``, two numbers), strings (numeric ones included), booleans,
    complex numbers, ``None``. In ``valve`` mode the action is 0, 1 or 2 (an int, a NumPy
    integer, a 0-d or ``(1,)`` array); anything else raises ``ValueError``.

    The command reaches the brake through the modulator (``actuator``,
    :mod:`envs.actuator`): ``"ideal"`` applies it at once (or through the lag
    ``actuator_tau``); ``"hydraulic"`` after a dead time ``actuator_delay``, through the
    lag, with the pressure's rise and fall limited to ``build_rate`` and ``dump_rate``.

    ## Observation Space
    ``Box(float32, (5,))``, entries clipped to the bounds; names in
    ``env.unwrapped.observation_names``:

    | index | name        | meaning                                             | unit | bounds   |
    |-------|-------------|-----------------------------------------------------|------|----------|
    | 0     | wheel_speed | measured ``r*omega / v_scale``                      | -    | [0, 2]   |
    | 1     | mu_hat      | observer's friction estimate                        | -    | [-3, 3]  |
    | 2     | v_hat       | observer's vehicle speed ``/ v_scale``              | -    | [-1, 2]  |
    | 3     | slip_hat    | estimated slip ``(v_hat - r*omega_m)/v_hat``        | -    | [-1, 1]  |
    | 4     | pressure    | applied pressure ``/ p_max``                        | -    | [0, 1]   |

    Nothing the car could not know is in it: no true speed, friction or theta. For
    ablations, ``observation="truth"`` puts the true ``mu``, ``v/v_scale`` and ``slip`` in
    slots 1 to 3 instead (names ``("wheel_speed", "mu", "v", "slip", "pressure")``), so
    that the cost of estimation in closed loop can be measured.

    With a peak estimator (``peak_estimator``, :mod:`envs.peak_estimator`) the space is
    ``Box(float32, (8,))``: slots 5 to 7 are ``lambda_star_hat`` [0, 1],
    ``mu_max_hat`` [0, 3] and ``lambda_star_std`` [0, 1], the road's peak slip and peak
    friction estimated from slots 1 to 3 and the slip estimate's standard deviation
    (under ``observation="truth"``: the true ``lambda_star``, ``mu_max`` and 0).

    ## Rewards
    ``reward = reward_distance_weight * distance + reward_lock_weight * lock
    + reward_pressure_rate_weight * pressure_rate + reward_energy_weight * energy`` with the
    terms (``info["reward_terms"]``)

    * ``distance = -(metres travelled this step) / (v0^2/(2 g))``: dense; its episode sum
      is minus the stopping distance in units of the ideal mu = 1 stop, so the return is
      highest for the shortest stop;
    * ``lock = -(control_dt if slip > lock_slip else 0)``: seconds spent locked (a locked
      wheel cannot steer); with weight 1 a locked stop costs several times what locking
      could gain in distance;
    * ``pressure_rate = -|change of applied pressure| / p_max`` (weight 0 by default);
    * ``energy = (v_prev^2 - v^2) / v0^2``: the share of the initial kinetic energy removed
      this step (weight 0 by default). A potential-based shaping term: its episode sum is
      ``1 - v_stop^2/v0^2`` for every finished stop, so it leaves the ranking of stops
      unchanged, but it makes each step's reward say how hard the car decelerated
      (about ``2 g v dt (mu - 1)/v0^2`` with distance weight 1), which a discounted
      learner sees at once; the training command uses weight 1.

    ## Starting State
    Free rolling (``omega = v0/r``, bristle state 0, no pressure) at ``v0`` (a number or
    sampled uniformly from a ``(low, high)`` range), road ``theta`` sampled likewise, and
    the surface preset drawn uniformly when ``surface`` lists several. A
    profile of ``theta`` or ``surface`` gives each step the piece at the distance
    travelled at the step's start (piecewise constant, no blending). The
    observer starts at ``omega_hat = omega + omega_hat0_offset`` and
    ``v_hat = r*omega + v_hat0_offset`` (0 and 0: the free-rolling initialisation).

    ## Episode End
    * Termination: the vehicle reaches ``v_stop`` (0.5 m/s; slip is undefined at rest).
    * Truncation: the registered time limit, 6000 steps (30 s at 5 ms), longer than the
      slowest stop in the default range (a locked wheel on theta = 5 from 40 m/s).
    * A ``step`` after termination leaves the car at rest and warns (once per env):
      call ``reset``.

    ## Arguments
    ``gymnasium.make("QuarterCarBraking-v0", render_mode=None, **config)``; every key of
    :func:`envs.config.default_config` may be given, and again per episode in
    ``reset(options={...})`` (for that episode only):

    | key | default | meaning |
    |-----|---------|---------|
    | friction_model | "lugre_pseudo_static" | built-in name or FrictionModel instance |
    | theta | (1.0, 4.0) | number, (low, high), or [(distance_m, theta), ...] profile |
    | surface | None | surface models: preset, [(distance_m, preset), ...] or [presets] |
    | v0 | (25.0, 40.0) | [m/s] number or (low, high) |
    | control_dt, physics_dt | 0.005, 0.0005 | [s] agent period, physics sub-step |
    | v_stop | 0.5 | [m/s] stopping speed |
    | p_max | 8000 | [psi] pressure at action +1 (locks every model for theta >= 0.5) |
    | action_mode | "pressure" | "pressure", "pressure_rate" or "valve" (Action Space) |
    | max_pressure_step | 0.05 | pressure_rate: largest move per period, share of p_max |
    | actuator | "ideal" | brake modulator: "ideal" or "hydraulic" |
    | actuator_tau | None | [s] first-order brake lag (None: ideal 0, hydraulic 1/70) |
    | actuator_delay | None | [s] dead time (hydraulic; None: 0.010) |
    | build_rate, dump_rate | None | [psi/s] rate limits (hydraulic; None: 15000, 30000) |
    | omega_noise | 0.0 | wheel-speed noise std, fraction of abs(omega) |
    | observer | {} | ObserverParams overrides (alpha, K, delta, tau_eq, tau_mu) |
    | v_hat0_offset, omega_hat0_offset | 0.0, 0.0 | observer's initial errors |
    | lock_slip | 0.5 | slip above which the wheel counts as locked |
    | reward_distance_weight, reward_lock_weight | 1.0, 1.0 | weights of those terms |
    | reward_pressure_rate_weight, reward_energy_weight | 0.0, 0.0 | weights of those terms |
    | v_scale | 40.0 | [m/s] speed scale of the observation |
    | observation | "estimates" | "estimates" or "truth" (true mu, v, slip in their slots) |
    | peak_estimator | None | None, "rls", "learned", a registered name or a PeakEstimator |

    The resolved config is ``env.unwrapped.config``. Invalid values raise ``ValueError``
    naming the key, the value and what is allowed; ``action_mode`` cannot change in reset
    options (it sets the action space). The native vector env
    (``gymnasium.make_vec``) takes the same keys, and ``num_threads`` (default 1) to step
    its cars on several of numba's threads (:class:`envs.vector_env.QuarterCarBrakingVectorEnv`).

    ``render_mode``: ``"rgb_array"`` (``render()`` returns a uint8 frame of shape (480,
    640, 3): the wheel, red while locked; time, speed, distance, the road's name and
    theta; bars of slip against ``lock_slip``, of mu against mu_hat and of the pressure;
    a strip chart of the last second of slip, mu and mu_hat; :mod:`envs.render`) or
    ``"human"`` (the same frame in a matplotlib window, updated ``HUMAN_FPS`` = 50 times
    per second of episode and never faster than real time; without a display, a warning
    and ``"rgb_array"`` instead). ``metadata["render_fps"]``
    is ``1/control_dt``: one frame per step, so that a recorder's video of every
    step (``gymnasium.wrappers.RecordVideo``) lasts as long as the episode.

    ## Version History
    * v0: initial version (the ``energy`` reward term, weight 0 by default, the action
      modes, the hydraulic modulator and the ``peak_estimator`` slots were added before
      the first release; their defaults keep the original interface).
    """

    metadata = {"render_modes": ["rgb_array", "human"],
                "render_fps": render_metadata({}, default_config())["render_fps"]}

    def __init__(self, render_mode: str | None = None, **config) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(
                f"render_mode must be one of {self.metadata['render_modes']} or None, "
                f"got {render_mode!r}"
            )
        if render_mode == "human" and display_backend() is None:
            import matplotlib

            gym.logger.warn(
                f"render_mode='human' needs a display, and matplotlib's backend "
                f"{matplotlib.get_backend()!r} cannot show a window: rendering 'rgb_array' "
                f"frames instead (render() returns them)")
            render_mode = "rgb_array"
        self.render_mode = render_mode
        self._base_config = resolve_config(config)
        self.config = self._base_config
        self._batch = BrakingBatch(self.config, 1)
        self.action_space = action_space(self.config["action_mode"])
        self.observation_space = observation_space(self.config)
        self.metadata = render_metadata(self.metadata, self.config)
        self._renderer = None
        if render_mode is not None:
            self._renderer = Renderer(self.config)
        self._terminated = False  # the episode has ended: step() warns once
        self._warned_after_end = False

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        self.config = episode_config(options, self._base_config)
        self._batch.reconfigure(self.config)
        self._batch.reset_car(0, self.np_random)
        if self._renderer is not None:
            self.metadata = render_metadata(self.metadata, self.config)
            self._renderer.reconfigure(self.config)
            self._renderer.record(self._batch.info_values)
            self._steps = 0
        self._terminated = False
        return self._batch.observation(0), self._batch.info(0)

    def step(self, action):
        if self._terminated and not self._warned_after_end:
            gym.logger.warn("step() called after the episode terminated (the car stopped): "
                            "the car stays at rest; call reset() to start a new stop")
            self._warned_after_end = True
        obs, reward, terminated, info = self._batch.step_one(
            action_value(self._batch.action_mode, action)
        )
        self._terminated = terminated
        if self._renderer is not None:
            self._renderer.record(self._batch.info_values)
            self._steps += 1
            if self.render_mode == "human" and (terminated or self._steps % self._every == 0):
                self._renderer.show(self._renderer.frame(), self._every)
        return obs, reward, terminated, False, info

    @property
    def _every(self) -> int:
        """Control periods per window update in ``human`` mode (``HUMAN_FPS``)."""
        return frame_skip(self.metadata["render_fps"], HUMAN_FPS)

    def render(self):
        """The frame of the current state (``rgb_array``: uint8 array (480, 640, 3); the
        class docstring, Arguments), or ``None`` after showing it (``human``)."""
        if self._renderer is None:
            gym.logger.warn("render() called without a render_mode; pass render_mode=...")
            return None
        frame = self._renderer.frame()
        if self.render_mode == "rgb_array":
            return frame
        self._renderer.show(frame, self._every)
        return None

    def render_yuv420(self) -> np.ndarray:
        """The ``rgb_array`` frame as one flat I420 (yuv420p) buffer (Y 480 x 640, then U
        and V 240 x 320): what :class:`envs.render.Mp4Writer` takes with ``yuv=True``,
        sparing ffmpeg the conversion from RGB (``python -m train evaluate --videos``)."""
        if self._renderer is None:
            raise RuntimeError("render_yuv420() needs a render_mode")
        return self._renderer.frame(yuv=True)

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()

    @property
    def observation_names(self) -> tuple[str, ...]:
        """The observation's entry names under the current config's ``observation`` mode."""
        return self._batch.observation_names

    @property
    def simulator(self):
        """The underlying :class:`envs.simulator.Simulator` (one car)."""
        return self._batch.sim
