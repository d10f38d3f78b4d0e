"""The observation modes (config key ``observation``): the names of the five entries an
agent sees, by mode. The slots, bounds and read-out of the observation are in
:mod:`envs.control_period` (``OBS_WHEEL`` ... ``OBS_PRESSURE``, ``OBS_LOW``, ``OBS_HIGH``,
``read_state``).
"""

from __future__ import annotations

OBSERVATION_NAMES = ("wheel_speed", "mu_hat", "v_hat", "slip_hat", "pressure")
# ``observation="truth"`` (an ablation): the true mu, v and slip in the estimates' slots.
TRUTH_OBSERVATION_NAMES = ("wheel_speed", "mu", "v", "slip", "pressure")
OBSERVATION_MODES = {"estimates": OBSERVATION_NAMES, "truth": TRUTH_OBSERVATION_NAMES}
