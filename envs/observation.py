"""The observation modes (config key ``observation``): the names of the entries an agent
sees, by mode and peak estimator. The slots, bounds and read-out of the observation are in
:mod:`envs.control_period` (``OBS_WHEEL`` ... ``OBS_PRESSURE``, ``OBS_LOW``, ``OBS_HIGH``,
``read_state``).
"""

from __future__ import annotations

from .peak_kernel import PEAK_NAMES

OBSERVATION_NAMES = ("wheel_speed", "mu_hat", "v_hat", "slip_hat", "pressure")
# ``observation="truth"`` (an ablation): the true mu, v and slip in the estimates' slots.
TRUTH_OBSERVATION_NAMES = ("wheel_speed", "mu", "v", "slip", "pressure")
OBSERVATION_MODES = {"estimates": OBSERVATION_NAMES, "truth": TRUTH_OBSERVATION_NAMES}
# With a peak estimator (config key ``peak_estimator``) three slots follow: its estimates
# (envs.peak_kernel.PEAK_NAMES), or under ``"truth"`` the true friction potential.
TRUTH_PEAK_NAMES = ("lambda_star", "mu_max", "lambda_star_std")


def observation_names(observation: str, peak_estimator) -> tuple[str, ...]:
    """The names of the observation's entries for the config's ``observation`` mode and
    ``peak_estimator`` (None: the five entries alone)."""
    names = OBSERVATION_MODES[observation]
    if peak_estimator is None:
        return names
    return names + (TRUTH_PEAK_NAMES if observation == "truth" else PEAK_NAMES)
