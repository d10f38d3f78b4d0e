"""Validation helpers shared by every layer. The observer is the project's lowest package
(it imports nothing else of the project), so they live here and the envs import them."""

from __future__ import annotations

import math

import numpy as np


def check_real(owner: str, name: str, value) -> None:
    """Raise naming ``owner.name`` unless ``value`` is a finite real number."""
    if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)):
        raise TypeError(f"{owner}.{name} must be a real number, got {value!r}")
    if not math.isfinite(value):
        raise ValueError(f"{owner}.{name} must be finite, got {value!r}")


def check_positive(owner: str, name: str, value) -> None:
    """Raise naming ``owner.name`` unless ``value`` is a finite number > 0."""
    check_real(owner, name, value)
    if value <= 0:
        raise ValueError(f"{owner}.{name} must be finite and > 0, got {value!r}")


def check_nonnegative(owner: str, name: str, value) -> None:
    """Raise naming ``owner.name`` unless ``value`` is a finite number >= 0."""
    check_real(owner, name, value)
    if value < 0:
        raise ValueError(f"{owner}.{name} must be finite and >= 0, got {value!r}")
