"""Quarter-car ABS braking: plant, friction models and the compiled simulation core."""

from .params import VehicleParams

__all__ = ["VehicleParams"]
