"""Vehicles as moving axle loads: the Table 4.2 trucks and common cars.

Table 4.2 gives gross weights and outside axle spreads only. Axle positions and the
split of the weight between axles follow the AASHTO design-truck pattern (steer axle 20 %
of a two-axle truck, 1/9 of the heavier ones; the remaining axles share the rest equally,
spread evenly over the outside spread). Cars: kei car ≈ 3.4 m long (thesis §4.4.2).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

G = 9.80665


@dataclass(frozen=True)
class VehicleClass:
    """A vehicle type: axle loads (N) and axle positions behind the front axle (m)."""

    name: str
    gross_t: float
    axle_offsets_m: tuple[float, ...]
    axle_fractions: tuple[float, ...]
    length_m: float

    @property
    def axle_loads_n(self) -> np.ndarray:
        return self.gross_t * 1000 * G * np.asarray(self.axle_fractions)


def _truck(name: str, gross_t: float, axles: int, spread_m: float) -> VehicleClass:
    offsets = tuple(np.linspace(0.0, spread_m, axles))
    steer = 0.2 if axles == 2 else 1 / 9
    rest = (1 - steer) / (axles - 1)
    return VehicleClass(name, gross_t, offsets, (steer,) + (rest,) * (axles - 1), spread_m + 3.66)


#: Thesis Table 4.2 (gross weight in tonnes, outside axle spread in metres).
TABLE_4_2 = {
    c.name: c
    for c in (
        _truck("two_axle_truck", 13.64, 2, 7.85),
        _truck("three_axle_truck", 24.55, 3, 10.67),
        _truck("four_axle_trailer", 29.09, 4, 11.13),
        _truck("five_axle_trailer", 36.36, 5, 20.21),
        _truck("six_axle_trailer", 40.91, 6, 20.37),
        _truck("five_axle_double_trailer", 36.36, 5, 23.26),
        _truck("seven_axle_double_trailer", 54.55, 7, 32.41),
        _truck("eight_axle_double_trailer", 56.36, 8, 27.84),
        _truck("nine_axle_double_trailer", 67.27, 9, 40.03),
        _truck("seven_axle_triple_trailer", 60.00, 7, 33.29),
    )
}
CARS = {
    "kei_car": VehicleClass("kei_car", 0.9, (0.0, 2.4), (0.55, 0.45), 3.4),
    "car": VehicleClass("car", 1.5, (0.0, 2.7), (0.55, 0.45), 4.5),
}
#: A two-axle light truck with the AASHTO H-truck wheelbase of 14 ft (4.27 m): 7.93 m long,
#: the shortest "large vehicle" of §4.4.2's 7.9 m threshold (see docs/errata.md, E12).
LIGHT_TRUCKS = {
    "light_truck": VehicleClass("light_truck", 8.0, (0.0, 4.27), (0.35, 0.65), 4.27 + 3.66),
}
VEHICLE_CLASSES = {**TABLE_4_2, **CARS, **LIGHT_TRUCKS}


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
