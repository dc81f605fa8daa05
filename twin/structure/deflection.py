"""Deflection of a span under a crossing vehicle and the AASHTO limits of Table 4.1."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from twin.data.vehicles import VehicleClass
from twin.structure.loads import longitudinal_lines, moving_load_modal_force
from twin.structure.model import FEModel
from twin.structure.modes import ModalBasis
from twin.structure.response import modal_response
from twin.structure.vehicles import axle_positions

#: Thesis Table 4.1 (AASHTO): span divided by these numbers.
DEFLECTION_LIMITS = {
    ("steel, aluminium or concrete", "vehicular"): 800,
    ("steel, aluminium or concrete", "compound"): 1000,
    ("steel, aluminium or concrete (cantilever)", "vehicular"): 300,
    ("steel, aluminium or concrete (cantilever)", "compound"): 325,
    ("timber", "compound"): 425,
}


def deflection_limit_m(span_m: float, construction: str, load_type: str) -> float:
    """Allowed deflection span/N of thesis Table 4.1.

    Parameters
    ----------
    span_m : float
        Span length.
    construction : str
        Table 4.1's construction row (e.g. ``"steel, aluminium or concrete"``).
    load_type : str
        Its load column (``"vehicular"`` span/800, ``"compound"`` span/1000, …).

    Returns
    -------
    float
        The limit in metres.
    """
    return span_m / DEFLECTION_LIMITS[(construction, load_type)]


@dataclass(frozen=True)
class Crossing:
    """Result of one vehicle crossing."""

    vehicle: str
    speed_m_s: float
    peak_deflection_m: float
    time_of_peak_s: float


def crossing_deflection(
    model: FEModel,
    basis: ModalBasis,
    vehicle: VehicleClass,
    *,
    speed_m_s: float,
    lane_x_m: float,
    node: int,
    span_start_z_m: float,
    span_m: float,
    rate_hz: float = 200.0,
) -> Crossing:
    """Peak downward deflection at a node while a vehicle crosses the span and leaves.

    Parameters
    ----------
    model, basis : FEModel, ModalBasis
        The structure and its modes.
    vehicle : VehicleClass
        Axle loads and spacings.
    speed_m_s, lane_x_m : float
        Constant speed and lateral wheel line.
    node : int
        Where the deflection is read.
    span_start_z_m, span_m : float
        The span along z.
    rate_hz : float
        Sample rate of the modal solution.

    Returns
    -------
    Crossing
        The record runs from the front axle's entry until 2 s after the last axle has left,
        so the free vibration after the crossing is included.
    """
    travel = (span_m + max(vehicle.axle_offsets_m)) / speed_m_s + 2.0
    t = np.arange(0.0, travel, 1.0 / rate_hz)
    z = axle_positions(vehicle, t, entry_time_s=0.0, speed_m_s=speed_m_s, start_z_m=span_start_z_m)
    lines = longitudinal_lines(model, ("girder", "edge", "lower_"))
    p = moving_load_modal_force(model, basis.shapes, lines, z, vehicle.axle_loads_n, lane_x_m)
    q, _ = modal_response(basis.omega, basis.damping_ratios, p, 1.0 / rate_hz)
    w = q @ basis.shapes[6 * node + 1]
    k = int(np.argmin(w))
    return Crossing(vehicle.name, speed_m_s, float(-w[k]), float(t[k]))
