"""The main job's summary, typed: what ``summary.json`` and ``report.html`` show.

The job (:mod:`twin.jobs.main`) fills it; :meth:`RunSummary.to_dict` serialises it at the
edge. Scores and modes keep their own types (:class:`~twin.validate.score.AxisScore`,
:class:`~twin.analysis.identify.IdentifiedMode`).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

from twin.analysis.identify import IdentifiedMode
from twin.validate.score import AxisScore


@dataclass(frozen=True)
class MarkerOptics:
    """Predicted against measured image of one marker.

    ``predicted_diameter_px`` is Eq. (3.5)'s: the full support of the blurred disk (its
    geometric image plus the blur circle). ``binarised_diameter_px`` is what the
    binarisation at θ should see: the blurred disk's profile cut at θ / peak, smaller by
    up to the blur circle's width when θ is a large fraction of the peak.
    """

    id: int
    optical_path_m: float
    predicted_diameter_px: float
    measured_diameter_px: float | None
    sf_vertical_mm_per_px: float
    blur_px: float = float("nan")
    in_depth_of_field: bool = True
    binarised_diameter_px: float | None = None
    peak_dn: float | None = None
    saturated: bool = False
    #: 1σ of the calibrated scaling factor, % ([calibration] budget, docs/calibration.md)
    gain_uncertainty_percent: float | None = None


@dataclass(frozen=True)
class OpticsSummary:
    """The layout's optics checks."""

    depth_of_field_m: tuple[float, float]
    all_in_depth_of_field: bool
    overlapping_rois: list[tuple[int, int]]
    markers: list[MarkerOptics]
    #: Pairs whose images themselves overlap [Eq. (3.6)] (ROIs may overlap without it).
    overlapping_images: list[tuple[int, int]] = field(default_factory=list)
    #: What the tracking windows' check found (the plan's: twin.plan.windows): another
    #: marker's image reaching into a window, a window the sensor's ROI cuts.
    window_problems: list[str] = field(default_factory=list)


@dataclass(frozen=True)
class FEMode:
    """A mode of the scene's FE model."""

    frequency_hz: float
    kind: str


@dataclass
class RunSummary:
    """Everything the main job measured, scored and identified."""

    scene: str
    frames: int
    frame_rate_hz: float
    markers: list[AxisScore]
    modes: list[IdentifiedMode]  # the credible ones: "identified"
    fe_modes: list[FEMode]
    optics: OpticsSummary
    deflection_events: list[dict]
    eq_4_1_fiducial: int | None
    problems: list[str] = field(default_factory=list)
    traffic: dict | None = None
    other_poles: list[IdentifiedMode] = field(default_factory=list)  # not credible, why

    #: The per-marker score fields ``summary.json`` keeps.
    SCORE_FIELDS = (
        "marker",
        "axis",
        "rmse_mm",
        "max_error_mm",
        "bias_mm",
        "noise_mm",
        "rmse_px",
        "frames",
        "flagged",
        "role",
        "reason",
    )
    #: The per-mode fields ``summary.json`` keeps.
    MODE_FIELDS = (
        "frequency_hz",
        "frequency_std_hz",
        "damping_ratio",
        "damping_std",
        "direction",
        "stable_poles",
        "mpc",
        "credible",
        "reason",
        "fe_frequency_hz",
        "fe_kind",
        "mac",
        "shape",
    )

    def worst(self, axis: str | None = None) -> AxisScore | None:
        """The measured marker axis with the largest RMSE (of ``axis`` only, if given)."""
        rows = [m for m in self.markers if m.measured and axis in (None, m.axis)]
        return max(rows, key=lambda m: m.rmse_mm) if rows else None

    def verdict(self) -> str:
        """One line: what the layout measures, its worst marker, what is unmeasured, and
        the credible modes."""
        parts = [f"{self.frames} frames"]
        reach = []
        for axis in ("vertical", "lateral"):
            w = self.worst(axis)
            if w is not None:
                reach.append(f"{axis} displacement to ≤ {_length(w.rmse_mm)} RMSE")
        worst = self.worst()
        if worst is None:
            reason = next((m.reason for m in self.markers if m.reason and not m.measured), "")
            parts.append(f"no displacement measured ({reason})" if reason else "no score")
        else:
            optics = {m.id: m for m in self.optics.markers}.get(worst.marker)
            where = (
                f", {optics.optical_path_m:.1f} m, blur {optics.blur_px:.0f} px"
                if optics is not None
                else ""
            )
            parts.append(", ".join(reach) + f"; worst: marker {worst.marker}, {worst.axis}{where}")
            gains = [m.gain_uncertainty_percent for m in self.optics.markers]
            if gains and all(g is not None for g in gains):
                parts.append(
                    f"calibration gain ±{max(gains):.2f} % (1σ, the scene's calibration budget): "
                    "the accuracy of a calibrated reading beside the noise RMSE"
                )
        unmeasured = [m for m in self.markers if m.role == "measured" and not m.measured]
        if unmeasured and worst is not None:
            parts.append(f"{len(unmeasured)} marker axes unmeasured (see problems)")
        freqs = ", ".join(f"{m.frequency_hz:.2f}" for m in self.modes)
        parts.append(
            f"{len(self.modes)} credible modes"
            + (f" ({freqs} Hz)" if freqs else "")
            + (f", {len(self.other_poles)} other poles" if self.other_poles else "")
        )
        return "; ".join(parts)

    def worst_rmse_mm(self) -> float | None:
        """The largest RMSE over the marker axes that have one (None when none has)."""
        values = [m.rmse_mm for m in self.markers if m.rmse_mm is not None]
        return max(values) if values else None

    def to_dict(self) -> dict:
        """The JSON form of ``summary.json``."""
        out = {
            "scene": self.scene,
            "frames": self.frames,
            "frame_rate_hz": self.frame_rate_hz,
            "markers": [{k: getattr(m, k) for k in self.SCORE_FIELDS} for m in self.markers],
            "modes": [{k: getattr(m, k) for k in self.MODE_FIELDS} for m in self.modes],
            "other_poles": [{k: getattr(m, k) for k in self.MODE_FIELDS} for m in self.other_poles],
            "fe_modes": [asdict(m) for m in self.fe_modes],
            "optics": {
                "depth_of_field_m": list(self.optics.depth_of_field_m),
                "all_in_depth_of_field": self.optics.all_in_depth_of_field,
                "overlapping_rois": [list(p) for p in self.optics.overlapping_rois],
                "overlapping_images": [list(p) for p in self.optics.overlapping_images],
                "markers": [asdict(m) for m in self.optics.markers],
            },
            "deflection_events": self.deflection_events,
            "eq_4_1_fiducial": self.eq_4_1_fiducial,
            "problems": list(self.problems),
        }
        if self.traffic is not None:
            out["traffic"] = self.traffic
        return out


def _length(mm: float) -> str:
    """A length for reading: µm below 0.1 mm, else mm."""
    return f"{mm * 1e3:.1f} µm" if mm < 0.1 else f"{mm:.3f} mm"
