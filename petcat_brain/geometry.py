"""Floor-plane geometry shared by goals and rewards."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Footprint:
    """An axis-aligned xy box (an entity's footprint on the floor)."""

    center: tuple[float, float]
    half_size: tuple[float, float]


def distance_to_footprint(xy: np.ndarray, box: Footprint) -> float:
    """Distance in the plane from ``xy`` to the box (0 inside it)."""
    d = np.abs(np.asarray(xy, dtype=float)[:2] - np.asarray(box.center)) - np.asarray(
        box.half_size
    )
    return float(np.linalg.norm(np.maximum(d, 0.0)))
