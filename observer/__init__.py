"""The sliding-mode observer of Patel, Edwards and Spurgeon (2007): design parameters,
gains (eq 17) and the discrete update that the compiled core runs at every physics step."""

from .params import OBSERVER_FIELDS, ObserverParams

__all__ = ["OBSERVER_FIELDS", "ObserverParams"]
