"""Can a layout see a stiffness loss? The FE modes of the scene and of the scene with one
member group weakened, at the markers the layout has, beside what an identification
resolves (``twin plan --damage``)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from twin.analysis.mac import mac, pairing_score
from twin.analysis.updating import MAC_STD, MIN_FREQUENCY_STD, Parameter, fe_modes, with_values
from twin.errors import TwinError
from twin.scene.models import Scene

#: A change is called visible at this many standard deviations of an identification
#: (frequency: :data:`~twin.analysis.updating.MIN_FREQUENCY_STD`; shape: 1 − MAC over
#: :data:`~twin.analysis.updating.MAC_STD`).
VISIBLE_SIGMAS = 3.0


@dataclass(frozen=True)
class ModeChange:
    """One mode of the intact model and what the damage does to it at the markers."""

    mode: int
    frequency_hz: float
    damaged_hz: float
    change: float  # relative frequency change
    mac: float  # intact vs damaged shape at the markers' lateral and vertical channels
    visible: bool

    def to_dict(self) -> dict:
        return {
            "mode": self.mode,
            "frequency_hz": self.frequency_hz,
            "damaged_hz": self.damaged_hz,
            "change_percent": 100 * self.change,
            "mac": self.mac,
            "visible": self.visible,
        }


def parse_damage(text: str) -> tuple[str, float]:
    """``GROUP=FACTOR`` (e.g. ``diagonal=0.9``: a 10 % stiffness loss) → (group, factor)."""
    group, sep, value = text.rpartition("=")
    try:
        factor = float(value)
    except ValueError:
        factor = float("nan")
    if not sep or not group.strip() or not 0 < factor < 10:
        raise TwinError(
            f"--damage: {text!r} is not GROUP=FACTOR with 0 < FACTOR (e.g. diagonal=0.9)"
        )
    return group.strip(), factor


def damage_changes(scene: Scene, group: str, factor: float, n_modes: int = 10) -> list[ModeChange]:
    """The first ``n_modes`` modes before and after scaling ``group``'s stiffness by
    ``factor`` (paired by MAC at the markers), each marked visible when its frequency moves
    by ≥ 3 × 0.1 % or its shape by 1 − MAC ≥ 3 × 0.02."""
    channels = [i for i, m in enumerate(scene.markers) if not m.fiducial]
    if not channels:
        raise TwinError("markers: no moving marker to see the damage with")
    p = [Parameter(f"stiffness:{group}", 0.0, 10.0)]
    start = scene.structure.stiffness_factors.get(group, 1.0)
    f0, s0 = fe_modes(scene, n_modes)
    f1, s1 = fe_modes(with_values(scene, p, np.array([start * factor])), n_modes + 5)

    def vec(s: np.ndarray, k: int) -> np.ndarray:
        return s[channels, :2, k].ravel()

    out = []
    for k in range(len(f0)):
        macs = [mac(vec(s0, k), vec(s1, j)) for j in range(len(f1))]
        j = int(np.argmax([pairing_score(m, f1[j], f0[k]) for j, m in enumerate(macs)]))
        change = float(f1[j] / f0[k] - 1)
        visible = (
            abs(change) >= VISIBLE_SIGMAS * MIN_FREQUENCY_STD
            or 1 - macs[j] >= VISIBLE_SIGMAS * MAC_STD
        )
        out.append(ModeChange(k + 1, float(f0[k]), float(f1[j]), change, float(macs[j]), visible))
    return out
