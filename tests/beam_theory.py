"""Closed-form beam theory the structural tests check the FE model against."""

from __future__ import annotations

import numpy as np


def beam_theory_peak_m(truck, span_m: float, ei: float) -> float:
    """Largest mid-span deflection of a simply supported beam as the truck's axles cross
    it slowly: Σ P·a(3L² − 4a²)/(48 EI) over the axles on the span (a ≤ L/2 from the
    nearer support), the worst position on a 4,000-point grid."""
    weight = truck.gross_t * 1e3 * 9.81
    best = 0.0
    for lead in np.linspace(0.0, span_m + max(truck.axle_offsets_m), 4000):
        total = 0.0
        for offset, share in zip(truck.axle_offsets_m, truck.axle_fractions, strict=True):
            a = lead - offset
            if 0 <= a <= span_m:
                b = min(a, span_m - a)
                total += weight * share * b * (3 * span_m**2 - 4 * b**2) / (48 * ei)
        best = max(best, total)
    return best
