"""The roads the agents train on, and the road profiles the evaluation suites share with them.

A training group is one env config: a friction model on one road, speeds ``v0`` in
``TRAINING_V0`` (:func:`training_groups`). The seed models (theta) train on
:data:`THETA_ROADS`: a theta drawn in ``THETA_RANGE`` per episode, dry to icy after 30 m
(:data:`DRY_TO_ICY`), icy to dry after 20 m (:data:`ICY_TO_DRY`), and a drawn theta under
3 % wheel-speed noise with ``mu_hat`` filtered (:data:`NOISE_OBSERVER`). The surface
models train at theta 1 on the roads of :func:`surface_roads`: a preset drawn per episode,
a grippy-to-slippery and a slippery-to-grippy change (the presets of
:data:`SURFACE_CHANGES`), and a drawn preset under the same noise. ``standard_suite``
(:mod:`train.scenarios`) evaluates on the same theta profiles and noise.
"""

from __future__ import annotations

from envs.friction import make_friction_model, surfaces

THETA_RANGE = (1.0, 4.0)  # [-] theta drawn per episode: 1 dry to 4 icy
DRY_TO_ICY = ((0.0, 1.0), (30.0, 4.0))  # ((distance_m, theta), ...): icy after 30 m
ICY_TO_DRY = ((0.0, 4.0), (20.0, 1.0))  # dry after 20 m
OMEGA_NOISE = 0.03  # wheel-speed noise std, a fraction of |omega|
NOISE_OBSERVER = {"tau_mu": 0.05}  # [s] the paper's filtering of mu_hat under 3 % noise
TRAINING_V0 = (20.0, 40.0)  # [m/s] initial speeds drawn in training
THETA_ROADS = {
    "range": {"theta": THETA_RANGE},
    "dry_to_icy": {"theta": list(DRY_TO_ICY)},
    "icy_to_dry": {"theta": list(ICY_TO_DRY)},
    "noise": {"theta": THETA_RANGE, "omega_noise": OMEGA_NOISE,
              "observer": dict(NOISE_OBSERVER)},
}
# Per surface model, the grippy and the slippery preset of its two changes.
SURFACE_CHANGES = {"burckhardt": ("dry_asphalt", "snow"), "magic_formula": ("dry", "snow")}
GRIP_TO_SLIPPERY_M = 25.0  # [m] where the grippy-to-slippery change happens
SLIPPERY_TO_GRIP_M = 15.0  # [m] where the slippery-to-grippy change happens


def surface_roads(model: str, held_out=()) -> dict[str, dict]:
    """The training roads of surface model ``model`` (``SURFACE_CHANGES`` names its two
    presets of the changes; every preset is drawn in the others). Presets in
    ``held_out`` are never trained on: they leave the draws, and a change to or from one
    uses instead the kept preset whose peak friction (20 m/s) is nearest to it."""
    every = [p for p in surfaces(model) if p not in held_out]
    if not every:
        raise ValueError(f"--hold-out-surfaces holds out every preset of {model!r}; keep one "
                         f"of {list(surfaces(model))}")

    def kept(preset: str) -> str:
        if preset not in held_out:
            return preset
        peak = {p: make_friction_model(model, surface=p).peak(20.0, 1.0)[1]
                for p in surfaces(model)}
        return min(every, key=lambda p: abs(peak[p] - peak[preset]))

    grip, slippery = (kept(p) for p in SURFACE_CHANGES[model])
    return {
        "presets": {"theta": 1.0, "surface": every},
        "grip_to_slippery": {"theta": 1.0,
                             "surface": [(0.0, grip), (GRIP_TO_SLIPPERY_M, slippery)]},
        "slippery_to_grip": {"theta": 1.0,
                             "surface": [(0.0, slippery), (SLIPPERY_TO_GRIP_M, grip)]},
        "noise": {"theta": 1.0, "surface": every, "omega_noise": OMEGA_NOISE,
                  "observer": dict(NOISE_OBSERVER)},
    }


def training_groups(models, env_kwargs: dict, held_out=()) -> list[dict]:
    """The env configs trained on (module docstring), friction model by friction model;
    ``env_kwargs`` override them; ``held_out``: surface presets not trained on
    (:func:`surface_roads`), each a preset of one of the surface models in ``models``."""
    presets = {p for m in models if m in SURFACE_CHANGES for p in surfaces(m)}
    unknown = [p for p in held_out if p not in presets]
    if unknown:
        raise ValueError(f"--hold-out-surfaces: {unknown} are not presets of the surface "
                         f"models trained on; valid: {sorted(presets)}")
    groups = []
    for model in models:
        roads = surface_roads(model, held_out) if model in SURFACE_CHANGES else THETA_ROADS
        for road in roads.values():
            groups.append({"friction_model": model, "v0": TRAINING_V0, **road, **env_kwargs})
    return groups
