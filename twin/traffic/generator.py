"""Traffic on a two-lane bridge: Poisson arrivals per direction, vehicle classes, speeds.

The defaults are the thesis's field experiment (§4.4.2): 4.13 vehicles/min eastbound
(left-going in the side view) and 3.25 westbound over 35 minutes, mostly kei cars
(≈ 3.4 m) and cars with occasional trucks, speeds around the 50 km/h limit. Eastbound
drives along +z (the front camera's viewing direction) in the lane far from the
guardrail markers; westbound along −z in the lane next to them.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Annotated, Literal

import numpy as np
from pydantic import ConfigDict, Field
from pydantic.dataclasses import dataclass as pydantic_dataclass

from twin.data.vehicles import VEHICLE_CLASSES
from twin.scene.models import Scene, Vehicle

#: Share of each class in the stream (the thesis: "dominated by small and compact cars
#: with occasional large trucks"; 6 passes longer than 7.9 m are listed in Table 4.3).
DEFAULT_MIX = {
    "kei_car": 0.47,
    "car": 0.38,
    "light_truck": 0.08,
    "two_axle_truck": 0.04,
    "three_axle_truck": 0.025,
    "four_axle_trailer": 0.005,
}


#: Checked like a scene: unknown fields, wrong types and out-of-range values are refused.
_STRICT = ConfigDict(extra="forbid", strict=True)
Positive = Annotated[float, Field(gt=0)]
NonNegative = Annotated[float, Field(ge=0)]


@pydantic_dataclass(frozen=True, config=_STRICT)
class Direction:
    """One direction of travel: its lane and arrival rate."""

    name: str  # "eastbound" or "westbound"
    direction: Literal[1, -1]  # +1 along +z, −1 along −z
    lane_x_m: float
    rate_per_min: NonNegative


@pydantic_dataclass(frozen=True, config=_STRICT)
class TrafficSpec:
    """Parameters of a traffic stream (SI units; speeds in m/s)."""

    duration_s: Positive = 35 * 60.0
    directions: tuple[Direction, ...] = (
        Direction("eastbound", 1, 6.5, 4.13),
        Direction("westbound", -1, 2.3, 3.25),
    )
    mix: dict[str, NonNegative] = field(default_factory=lambda: dict(DEFAULT_MIX))
    speed_mean_m_s: Positive = 45 / 3.6  # drivers "adhered to the 50 km/h limit" (Fig. 4.12b)
    speed_sd_m_s: NonNegative = 4 / 3.6
    speed_min_m_s: Positive = 25 / 3.6
    min_gap_s: NonNegative = 1.5  # time between a vehicle's rear and the next one's front
    pedestrians_per_min: NonNegative = 0.2
    seed: Annotated[int, Field(ge=0)] = 0

    def __post_init__(self) -> None:
        unknown = sorted(set(self.mix) - set(VEHICLE_CLASSES))
        if unknown:
            known = ", ".join(sorted(VEHICLE_CLASSES))
            raise ValueError(f"mix: unknown vehicle classes {unknown} (one of {known})")
        if not sum(self.mix.values()) > 0:
            raise ValueError("mix: the shares must add up to more than 0")


@dataclass(frozen=True)
class Pedestrian:
    """A walker on the sidewalk: seen by the counting camera, never counted."""

    entry_time_s: float
    speed_m_s: float
    direction: int


def generate_traffic(
    spec: TrafficSpec, span_start_z_m: float, span_length_m: float
) -> tuple[list[Vehicle], list[Pedestrian]]:
    """Vehicles (scene models, ready to load the structure) and pedestrians of a stream.

    Arrivals are Poisson per direction; a vehicle that would close within ``min_gap_s`` of
    the one ahead (same lane) is held back to that gap, so no two overlap.

    Parameters
    ----------
    spec : TrafficSpec
        Rates, mix, speeds, seed.
    span_start_z_m, span_length_m : float
        Where the span is along z.

    Returns
    -------
    vehicles : list of Vehicle
        Entry time = when the front axle reaches the span.
    pedestrians : list of Pedestrian
    """
    rng = np.random.default_rng(spec.seed)
    names = list(spec.mix)
    p = np.array([spec.mix[n] for n in names], float)
    p /= p.sum()
    vehicles: list[Vehicle] = []
    for d in spec.directions:
        t = float(rng.exponential(60.0 / d.rate_per_min))
        clear_at = -np.inf  # when the previous vehicle's rear passes the span start
        while t < spec.duration_s:
            cls = VEHICLE_CLASSES[str(rng.choice(names, p=p))]
            v = max(spec.speed_min_m_s, float(rng.normal(spec.speed_mean_m_s, spec.speed_sd_m_s)))
            entry = max(t, clear_at + spec.min_gap_s)
            if entry >= spec.duration_s:
                break
            vehicles.append(
                Vehicle(
                    vehicle_class=cls.name,
                    speed_m_s=v,
                    lane_x_m=d.lane_x_m,
                    entry_time_s=entry,
                    direction=d.direction,
                )
            )
            clear_at = entry + cls.length_m / v
            t = entry + float(rng.exponential(60.0 / d.rate_per_min))
    vehicles.sort(key=lambda v: v.entry_time_s)
    walkers = []
    if spec.pedestrians_per_min > 0:
        t = float(rng.exponential(60.0 / spec.pedestrians_per_min))
        while t < spec.duration_s:
            walkers.append(Pedestrian(t, float(rng.uniform(1.1, 1.6)), int(rng.choice([-1, 1]))))
            t += float(rng.exponential(60.0 / spec.pedestrians_per_min))
    return vehicles, walkers


def vehicle_length_m(v: Vehicle) -> float:
    """Overall length of a vehicle's class (AASHTO: outside axle spread + 3.66 m)."""
    return VEHICLE_CLASSES[v.vehicle_class].length_m


def with_traffic(scene: Scene, spec: TrafficSpec, *, tail_s: float = 15.0):
    """A scene loaded by a generated stream on its span.

    Parameters
    ----------
    scene : Scene
        A scene with a structure.
    spec : TrafficSpec
        The stream.
    tail_s : float
        The record runs this much longer than the arrivals, so the last vehicles leave.

    Returns
    -------
    scene, vehicles, pedestrians
    """
    from twin.scene.models import Load

    st = scene.structure
    vehicles, walkers = generate_traffic(spec, st.origin_m[2], st.length_m)
    load = Load(
        kind="traffic",
        duration_s=spec.duration_s + tail_s,
        vehicles=tuple(vehicles),
        seed=spec.seed,
    )
    return scene.model_copy(update={"load": load}), vehicles, walkers
