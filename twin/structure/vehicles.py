"""Vehicles as moving axle loads: where each axle of a catalogued vehicle is over time.

The catalogue itself (Table 4.2 trucks, cars) is data: :mod:`twin.data.vehicles`.
"""

from __future__ import annotations

import numpy as np

from twin.data.vehicles import VehicleClass


def axle_positions(
    vehicle: VehicleClass,
    times_s: np.ndarray,
    *,
    entry_time_s: float,
    speed_m_s: float,
    start_z_m: float,
    direction: int = 1,
) -> np.ndarray:
    """Position along the bridge axis (world z) of every axle at every time, (T, axles).

    The front axle is at ``start_z_m`` at ``entry_time_s`` and moves at ``speed_m_s`` in
    +z (``direction = 1``) or −z (−1); trailing axles follow at their offsets.
    """
    front = start_z_m + direction * speed_m_s * (np.asarray(times_s) - entry_time_s)
    return front[:, None] - direction * np.asarray(vehicle.axle_offsets_m)[None, :]
