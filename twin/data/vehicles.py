"""The vehicle catalogue: the Table 4.2 trucks, cars and a light truck, as axle loads.

Table 4.2 gives gross weights and outside axle spreads only. Axle positions and the
split of the weight between axles follow the AASHTO design-truck pattern (steer axle 20 %
of a two-axle truck, 1/9 of the heavier ones; the remaining axles share the rest equally,
spread evenly over the outside spread). Cars: kei car ≈ 3.4 m long (thesis §4.4.2).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from twin.data import thesis_table

#: Standard gravity (m/s²).
G = 9.80665
#: AASHTO: a load truck's length is its outside axle spread plus 3.66 m (12 ft), §4.4.2.
AASHTO_OVERHANG_M = 3.66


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
    return VehicleClass(
        name, gross_t, offsets, (steer,) + (rest,) * (axles - 1), spread_m + AASHTO_OVERHANG_M
    )


#: Thesis Table 4.2 (``table_4_2.csv``: gross weight in tonnes, outside axle spread in m).
TABLE_4_2 = {
    r["name"]: _truck(r["name"], float(r["gross_t"]), int(r["axles"]), float(r["outside_spread_m"]))
    for r in thesis_table("table_4_2")
}
CARS = {
    "kei_car": VehicleClass("kei_car", 0.9, (0.0, 2.4), (0.55, 0.45), 3.4),
    "car": VehicleClass("car", 1.5, (0.0, 2.7), (0.55, 0.45), 4.5),
}
#: A two-axle light truck with the AASHTO H-truck wheelbase of 14 ft (4.27 m): 7.93 m long,
#: the shortest "large vehicle" of §4.4.2's 7.9 m threshold (see docs/errata.md, E12).
LIGHT_TRUCKS = {
    "light_truck": VehicleClass(
        "light_truck", 8.0, (0.0, 4.27), (0.35, 0.65), 4.27 + AASHTO_OVERHANG_M
    ),
}
VEHICLE_CLASSES = {**TABLE_4_2, **CARS, **LIGHT_TRUCKS}
