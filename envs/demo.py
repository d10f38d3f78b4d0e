"""A braking run per friction model: the package's quick demonstration.

    python -m envs [--v0 40] [--theta 1]
    python -m envs --compile

Each built-in model (the seed paper's three on road ``theta``, the surface models on
their first, dry preset) brakes from free rolling at ``v0`` with two constant
pressures: "firm", the torque of mu = 0.6 (below the dry peaks at speed: the wheel turns
until the peak falls below 0.6 as the car slows), and "full" (the env's ``p_max``, 8000
psi: the wheel locks). Prints stopping distance, stopping time and peak slip.

``--compile`` compiles every built-in model's kernel into numba's disk cache and exits,
so that no env compiles on its first use later (:func:`envs.control_period.compile_ahead`).
"""

from __future__ import annotations

import argparse
import time

from .config import default_config
from .control_period import compile_ahead
from .friction import SEED_MODELS, SURFACE_MODELS, surfaces
from .params import VehicleParams
from .simulator import Simulator

# Every built-in model with the road it brakes on: its surface preset, or None (theta).
ROADS = {**{model: None for model in SEED_MODELS},
         **{model: surfaces(model)[0] for model in SURFACE_MODELS}}


def model_label(model: str) -> str:
    """The table's name of ``model``'s run: the model, with its surface preset if any."""
    return model if ROADS[model] is None else f"{model} ({ROADS[model]})"


def braking_run(model: str, v0: float, theta: float, pressure: float) -> dict:
    """Brake at constant ``pressure`` [psi] to the stop on ``theta`` (a surface model: on
    its preset of ``ROADS``); returns the run's figures."""
    sim = Simulator(model)
    sim.reset(v0=v0, theta=theta, surface=ROADS[model])
    peak_slip = 0.0
    while not sim.stopped[0]:
        sim.step(pressure)
        peak_slip = max(peak_slip, float(sim.slip[0]))
    return {
        "model": model,
        "pressure_psi": pressure,
        "distance_m": float(sim.distance[0]),
        "time_s": float(sim.time[0]),
        "peak_slip": peak_slip,
    }


# The table's columns: header, format of a value, alignment. A column is as wide as its
# header or its widest value (model names; numbers up to NUMBER_WIDTH), and the header
# and the rows are laid out by the same widths and alignments (:func:`table_line`).
COLUMNS = (
    ("model", "{}", "<"),
    ("run", "{}", "<"),
    ("pressure [psi]", "{:.0f}", ">"),
    ("distance [m]", "{:.2f}", ">"),
    ("time [s]", "{:.3f}", ">"),
    ("peak slip", "{:.3f}", ">"),
)
NUMBER_WIDTH = 8
WIDTHS = (
    max(len(COLUMNS[0][0]), *map(len, map(model_label, ROADS))),
    max(len(COLUMNS[1][0]), len("firm"), len("full")),
    *(max(len(header), NUMBER_WIDTH) for header, _, _ in COLUMNS[2:]),
)


def table_line(cells) -> str:
    """One line of the table: ``cells`` (the headers, or a row's values) formatted and
    aligned in the columns of ``COLUMNS``, two spaces apart."""
    text = (c if isinstance(c, str) else fmt.format(c)
            for c, (_, fmt, _) in zip(cells, COLUMNS, strict=True))
    return "  ".join(f"{t:{align}{w}}" for t, w, (_, _, align)
                     in zip(text, WIDTHS, COLUMNS, strict=True)).rstrip()


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description="One braking run per friction model.")
    parser.add_argument("--v0", type=float, default=40.0, help="initial speed [m/s]")
    parser.add_argument("--theta", type=float, default=1.0, help="road: 1 dry, 2.5 wet, 4 icy")
    parser.add_argument("--compile", action="store_true",
                        help="compile every built-in model's kernel into numba's cache, then exit")
    args = parser.parse_args(argv)
    if args.compile:
        t0 = time.perf_counter()
        compile_ahead(ROADS)
        print(f"every built-in kernel is in numba's cache ({time.perf_counter() - t0:.1f} s)")
        return
    vehicle = VehicleParams()
    pressures = {"firm": vehicle.lock_pressure(0.6), "full": default_config()["p_max"]}
    print(f"Braking from {args.v0} m/s on theta = {args.theta} (stop at 0.5 m/s)")
    print(table_line([header for header, _, _ in COLUMNS]))
    t0 = time.perf_counter()
    for model in ROADS:
        for label, p in pressures.items():
            r = braking_run(model, args.v0, args.theta, p)
            print(table_line([model_label(model), label, p, r["distance_m"], r["time_s"],
                              r["peak_slip"]]), flush=True)
    print(f"({time.perf_counter() - t0:.1f} s, compilation included)")
